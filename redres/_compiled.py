"""numba's ``njit``, with its machine code cached on disk where numba finds a writable place."""

from __future__ import annotations

from collections.abc import Callable

from numba import njit


def compiled(function: Callable) -> Callable:
    """``function`` compiled by numba on its first call.

    The machine code is cached beside the module, else in the user's cache directory; where
    neither is writable (numba: "no locator available"), each process compiles it again.
    """
    try:
        return njit(cache=True)(function)
    except RuntimeError as error:
        if "no locator available" not in str(error):
            raise
        return njit(function)
