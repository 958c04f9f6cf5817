"""Keep freed heap memory for the next numpy temporaries (glibc's allocator, Linux).

glibc serves a block above its mmap threshold by a fresh memory map, and gives the top of
the heap back to the system once more than its trim threshold is free there. Either way
the next block lands on fresh pages, and each costs a page fault, the kernel zeroing it, on
first touch. redres's batched kinematics allocate and free arrays of several MB in every
Newton iteration (the Jacobians of 1001 configurations alone are 6 MB), so by default they
keep faulting. Measured on the 3PRRR pick-and-place: 2100-3300 minor page faults and 6-10 ms
of kernel time per plan by default, 1-16 faults and no kernel time with
:func:`keep_freed_memory`, at the same peak memory (143 MB resident).

This changes the allocator of the whole process, so the library never does it by itself:
``redres plan`` and ``redres compare`` call it, and a program of your own may.
"""

from __future__ import annotations

import ctypes
import sys

_M_TRIM_THRESHOLD = -1  # mallopt parameters, from glibc's malloc.h
_M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 32 << 20
"""[bytes] Blocks up to this size come from the heap: glibc's largest dynamic threshold."""
TRIM_THRESHOLD = 128 << 20
"""[bytes] Free memory at the top of the heap kept for reuse, at most."""


def keep_freed_memory() -> bool:
    """Set glibc's thresholds so that freed blocks are reused instead of given back.

    Returns:
        True where glibc took the settings; False elsewhere (nothing changed: another C
        library or operating system).
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    # both: setting either one stops glibc from raising the mmap threshold by itself
    return mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1 and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
