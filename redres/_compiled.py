"""numba's ``njit``, with its machine code cached on disk where numba finds a writable place,
and a timer of numba's compiling (which happens once per install, on first use)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from numba import njit
from numba.core.event import TimingListener, install_listener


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


@dataclass
class CompileTime:
    """Seconds numba spent compiling kernels (0 where all came from its disk cache)."""

    seconds: float = 0.0


@contextmanager
def compile_timer() -> Iterator[CompileTime]:
    """Measure numba's compiling inside the block; the result's ``seconds`` are set on exit."""
    listener = TimingListener()
    measured = CompileTime()
    with install_listener("numba:compile", listener):
        yield measured
    measured.seconds = listener.duration if listener.done else 0.0
