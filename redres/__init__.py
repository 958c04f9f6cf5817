"""redres: redundancy resolution of kinematically redundant robots, parallel manipulators first."""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {"Plan": ".planning", "RedresError": ".exceptions", "RobotModel": ".model", "Task": ".tasks",
            "bundled_robots": ".model", "load": ".model", "load_task": ".tasks", "plan": ".planning",
            "smooth": ".smoothing"}
"""Public names and the module each comes from: imported on first use, so that ``redres``'s
console entry point can install its Ctrl-C handling before Pinocchio and the compiled kernels load."""

__all__ = sorted(["__version__", *_EXPORTS])


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'redres' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
