"""The ``redres`` console entry point: Ctrl-C ends with one line and status 130 at any moment,
the heavy imports (Pinocchio, SciPy, the compiled kernels) included, since this module imports nothing heavy first."""

from __future__ import annotations

import sys


def main() -> int:
    """Run the command line (:func:`redres.cli.main`); return the exit status."""
    try:
        from .cli import main as run

        return run()
    except KeyboardInterrupt:
        sys.stderr.write("redres: interrupted\n")
        return 130
