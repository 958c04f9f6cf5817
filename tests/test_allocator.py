"""keep_freed_memory: freed blocks are reused, not given back and faulted in again."""

from __future__ import annotations

import platform
import subprocess
import sys

import pytest

PROBE = """
import resource, sys
import numpy as np
from redres.allocator import keep_freed_memory
kept = keep_freed_memory() if sys.argv[1] == "keep" else False
def churn():  # three 8 MB arrays written and freed together, like a Newton iteration's temporaries
    arrays = [np.ones(1 << 20) for _ in range(3)]
    del arrays
churn()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(40):
    churn()
print(kept, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _probe(mode: str) -> tuple[bool, int]:
    output = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True, check=True).stdout
    kept, faults = output.split()
    return kept == "True", int(faults)


@pytest.mark.slow
def test_freed_memory_is_reused_without_page_faults() -> None:
    kept, faults = _probe("keep")
    _, default_faults = _probe("default")
    if sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc":
        assert kept
        # 120 arrays of 8 MB: by default glibc gives them back and faults them in again, at least
        # once per 2 MB even where transparent huge pages back them
        assert default_faults > 400
        assert faults < 100
    else:  # another C library: nothing is changed, and it says so
        assert not kept
