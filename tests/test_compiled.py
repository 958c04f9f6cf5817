"""The compiled kernels work where numba can write no cache (they are then compiled per process)."""

from __future__ import annotations

import json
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


TIMING_PROBE = """
import json
import redres
robot = redres.load("3prrr", variant="3PRRR")
first, second = redres.plan(robot), redres.plan(robot)
print(json.dumps([first.meta["compiling"], sum(first.meta["timing"].values()),
                  second.meta["compiling"], sum(second.meta["timing"].values())]))
"""


def test_plan_timing_leaves_numba_compiling_apart() -> None:
    """With no disk cache every process compiles: the first plan's compiling is reported apart from its
    stage times, which are then those of a warm plan (the second, which compiles nothing)."""
    environment = {**os.environ, "NUMBA_CACHE_LOCATOR_CLASSES": "IPythonCacheLocator"}
    result = subprocess.run([sys.executable, "-c", TIMING_PROBE], capture_output=True, text=True, env=environment,
                            timeout=600)
    assert result.returncode == 0, result.stderr
    first_compiling, first_stages, second_compiling, second_stages = json.loads(result.stdout.strip().splitlines()[-1])
    assert first_compiling > 1.0  # the map kernels and the Cholesky (the tree kernels compiled at the load)
    assert second_compiling == 0.0
    assert first_stages < 3.0 * second_stages + 0.5, (first_stages, second_stages)


SPECIALISATION_PROBE = """
import json
import redres
from redres.model import closure_kernels, map_kernels, tree_kernels
from redres.smoothing import band_kernels
from redres.costs import jacobian_isotropy, link_distance
for variant in ("3RRR", "PRRR+2RRR", "2PRRR+RRR", "3PRRR"):
    redres.plan(redres.load("3prrr", variant=variant))
entries = [closure_kernels.newton, closure_kernels.systems, map_kernels.newton_steps, map_kernels.tangent_maps,
           map_kernels.redundancy_derivatives, tree_kernels.frame_states, tree_kernels.jacobian_variation,
           band_kernels.cholesky, band_kernels.solve, jacobian_isotropy._isotropy, link_distance._distance_deviations]
print(json.dumps({kernel.__name__: len(kernel.signatures) for kernel in entries}))
"""


def test_each_kernel_is_compiled_once_for_every_plan() -> None:
    """Planning every bundled variant calls each kernel that Python calls with one set of argument
    types, so the first plan after installing compiles all that later plans need (a non-contiguous
    or Fortran-ordered argument would compile the kernel again, at a later plan). The helpers that
    kernels call are compiled with their callers and may have several specialisations."""
    result = subprocess.run([sys.executable, "-c", SPECIALISATION_PROBE], capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, result.stderr
    kernels = json.loads(result.stdout.strip().splitlines()[-1])
    unused = [name for name, count in kernels.items() if count == 0 and name != "newton_steps"]
    assert not unused, unused  # newton_steps serves the numpy Newton only (other joint types)
    assert {name: count for name, count in kernels.items() if count > 1} == {}
