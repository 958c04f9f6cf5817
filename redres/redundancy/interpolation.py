"""Interpolation of values known at some times: piecewise linear and cubic Hermite."""

from __future__ import annotations

import numpy as np


def interpolate(times: np.ndarray, known: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Piecewise-linear interpolation of ``values`` (K, ...) given at ``known`` times, at ``times``."""
    index = np.clip(np.searchsorted(known, times, side="right") - 1, 0, max(len(known) - 2, 0))
    after = np.minimum(index + 1, len(known) - 1)
    span = np.where(after > index, known[after] - known[index], 1.0)
    weight = np.clip((times - known[index]) / span, 0.0, 1.0).reshape((-1,) + (1,) * (values.ndim - 1))
    return (1.0 - weight) * values[index] + weight * values[after]


def hermite_offsets(times: np.ndarray, known: np.ndarray, changes: np.ndarray,
                     slopes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cubic Hermite interpolant at ``times``, as offsets from the known point before each.

    Args:
        changes: From each known point to the next, shape (K - 1, d).
        slopes: Time derivatives at the known points, shape (K, d).

    Returns:
        The index of the known point before each time, and the offsets from it (len(times), d).
    """
    index = np.clip(np.searchsorted(known, times, side="right") - 1, 0, len(known) - 2)
    span = (known[index + 1] - known[index])[:, None]
    s = (times - known[index])[:, None] / span
    return index, ((3 * s**2 - 2 * s**3) * changes[index] + (s**3 - 2 * s**2 + s) * span * slopes[index]
                   + (s**3 - s**2) * span * slopes[index + 1])


def hermite(times: np.ndarray, known: np.ndarray, values: np.ndarray, slopes: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of ``values`` (K, d) with time derivatives ``slopes`` (K, d) at ``times``."""
    index, offsets = hermite_offsets(times, known, np.diff(values, axis=0), slopes)
    return values[index] + offsets
