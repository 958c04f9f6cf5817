"""Checks of values at the edges: numbers read from files and arrays given to the library.

Each check raises the redres exception its caller names (``ConfigError`` for a file,
``InputError`` for an argument) with a message that says where, what was expected and
what was found.
"""

from __future__ import annotations

import numbers

import numpy as np

from .exceptions import InputError, RedresError

MAX_SAMPLES = 1_000_000
"""Most samples a task may have (1000 s at 1 ms): a plan of more would not fit in memory
beside its configurations, and would take hours; checked before allocating."""


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def number(value, where: str, error: type[RedresError] = InputError, positive: bool = False,
           non_negative: bool = False) -> float:
    """``value`` as a float, if it is a finite real number (not a string nor a boolean).

    Args:
        where: What the value is, for the message (``"task.toml: dt"``).
        positive: Require > 0. non_negative: Require >= 0.

    Raises:
        error: Not a number, not finite, or out of range.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise error(f"{where}: expected a number, found {type(value).__name__} {_shown(value)}")
    result = float(value)
    if not np.isfinite(result):
        raise error(f"{where}: expected a finite number, found {result}")
    if positive and not result > 0:
        raise error(f"{where}: expected a number > 0, found {result:g}")
    if non_negative and not result >= 0:
        raise error(f"{where}: expected a number >= 0, found {result:g}")
    return result


def number_or_list(value, where: str, error: type[RedresError] = InputError, positive: bool = False,
                   non_negative: bool = False) -> float | list[float]:
    """A number, or a non-empty list of numbers, each checked as by :func:`number`."""
    if isinstance(value, (list, tuple)):
        if not value:
            raise error(f"{where}: expected a number or a non-empty list of numbers, found []")
        return [number(v, f"{where}[{i}]", error, positive, non_negative) for i, v in enumerate(value)]
    return number(value, where, error, positive, non_negative)


def finite_array(value, name: str, shape: tuple[int | None, ...] | None = None,
                 error: type[RedresError] = InputError) -> np.ndarray:
    """``value`` as a float array whose entries are all finite, of ``shape`` (None: any size there).

    Raises:
        error: Not numbers, the wrong shape, or a NaN or inf (naming its index).
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{name}: expected an array of numbers, found {_shown(value)}") from None
    if shape is not None and (array.ndim != len(shape) or
                              any(s is not None and s != a for s, a in zip(shape, array.shape))):
        wanted = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise error(f"{name}: expected shape {wanted}, found {array.shape}")
    if not np.all(np.isfinite(array)):
        index = tuple(int(i) for i in np.argwhere(~np.isfinite(array))[0])
        raise error(f"{name}: expected finite values, found {array[index] if index else array} at index "
                    f"{index if len(index) != 1 else index[0]}")
    return array
