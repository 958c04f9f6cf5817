"""Importing the modules that need the ``epos2`` extra (canopen, python-can), with an error
that says how to install it."""

from __future__ import annotations

import importlib
from types import ModuleType

from ..exceptions import BackendNotFound

EPOS2_DEPENDENCIES = ("canopen", "can")
"""The modules the ``epos2`` extra installs (canopen, python-can)."""


def import_epos2_module(name: str) -> ModuleType:
    """``redres.hardware.<name>``, a module that needs the ``epos2`` extra.

    Raises:
        BackendNotFound: canopen or python-can is not installed (names ``pip install
            'redres[epos2]'``).
    """
    try:
        return importlib.import_module(f"redres.hardware.{name}")
    except ImportError as error:
        if error.name not in EPOS2_DEPENDENCIES:
            raise
        raise BackendNotFound(f"EPOS2 drives need the {error.name!r} package: pip install 'redres[epos2]'") from None
