"""The compiled kernels work where numba can write no cache (they are then compiled per process)."""

from __future__ import annotations

import os
import subprocess
import sys

PROBE = """
import numpy as np
from scipy.linalg import lapack
from redres.smoothing import band_kernels
band = np.array([[0.0, 1.0, 1.0], [4.0, 4.0, 4.0]])
factor, info = band_kernels.cholesky(band)
assert info == 0 and np.allclose(factor, lapack.dpbtrf(band)[0])
print(type(band_kernels.cholesky._cache).__name__)
"""


def test_kernels_compile_without_a_writable_cache() -> None:
    # only numba's IPython locator, which serves no file: no place for a cache at all
    environment = {**os.environ, "NUMBA_CACHE_LOCATOR_CLASSES": "IPythonCacheLocator"}
    result = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=environment,
                            timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "NullCache"
