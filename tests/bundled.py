"""The bundled 3PRRR's variants for the tests, each loaded once per test session."""

from __future__ import annotations

import functools

import redres

VARIANTS = {"3RRR": (), "PRRR+2RRR": (0,), "2PRRR+RRR": (0, 1), "3PRRR": (0, 1, 2)}
"""3PRRR variants and the 0-based legs whose carriage is active."""


@functools.cache
def load_variant(variant: str) -> redres.RobotModel:
    """The bundled 3PRRR in ``variant``, loaded once (shared: do not modify it)."""
    return redres.load("3prrr", variant=variant)
