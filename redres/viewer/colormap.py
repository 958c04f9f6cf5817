"""Colours of the inverse condition number of A: red at a type-II singularity, green far from one."""

from __future__ import annotations

import numpy as np

DEFAULT_SCALE = 0.1
"""1/cond(A) at and above which the platform is green (the 3PRRR's plans stay near 0.04-0.07)."""

_STOPS = np.array([[0.85, 0.10, 0.10], [0.95, 0.80, 0.10], [0.15, 0.70, 0.25]])  # red, yellow, green


def condition_color(inverse_condition: float, scale: float = DEFAULT_SCALE) -> np.ndarray:
    """RGB in [0, 1] of an inverse condition number: red at 0, yellow at scale/2, green from ``scale`` on."""
    s = float(np.clip(inverse_condition / scale, 0.0, 1.0)) * (len(_STOPS) - 1)
    low = min(int(s), len(_STOPS) - 2)
    return _STOPS[low] + (s - low) * (_STOPS[low + 1] - _STOPS[low])
