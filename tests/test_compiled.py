"""The kernels are extension modules built at install: nothing is compiled when redres runs, and
they take arrays as numpy hands them (read-only, any memory order) with the same results."""

from __future__ import annotations

import importlib
import importlib.machinery
import subprocess
import sys

import numpy as np
import pinocchio as pin

from redres.model import tree_kernels
from redres.model.tree_kinematics import TreeKinematics

from bundled import load_variant

KERNELS = ("redres.model.tree_kernels", "redres.model.closure_kernels", "redres.model.map_kernels",
           "redres.smoothing.band_kernels", "redres.costs.cost_kernels")


def test_the_kernels_are_compiled_extension_modules() -> None:
    suffixes = tuple(importlib.machinery.EXTENSION_SUFFIXES)
    for name in KERNELS:
        assert importlib.import_module(name).__file__.endswith(suffixes), name


PLAN_PROBE = """
import sys
import redres
plan = redres.plan(redres.load("3prrr", variant="3PRRR"))
print(sorted(name for name in sys.modules if name.split(".")[0] in ("numba", "llvmlite")), "compiling" in plan.meta)
"""


def test_planning_loads_no_run_time_compiler() -> None:
    result = subprocess.run([sys.executable, "-c", PLAN_PROBE], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["[]", "False"]


def test_the_command_line_prints_no_compile_note(tmp_path) -> None:
    result = subprocess.run([sys.executable, "-m", "redres.cli", "plan", "3prrr", "--variant", "3RRR",
                             "--out", str(tmp_path / "plan.npz")], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "wrote" in result.stdout and "compil" not in (result.stdout + result.stderr).lower()


def test_read_only_and_fortran_ordered_arguments_give_pinocchios_placements() -> None:
    model = load_variant("3PRRR").model
    tree = TreeKinematics(model, range(model.nframes))
    q = np.asfortranarray(np.array([pin.randomConfiguration(model) for _ in range(4)]))
    q.setflags(write=False)
    arguments = [np.array(a) for a in tree.state_arguments]
    for a in arguments:
        a.setflags(write=False)
    positions, rotations = tree_kernels.frame_states(q, *arguments, model.nframes * 6 * model.nv)[:2]
    data = model.createData()
    for n in range(len(q)):
        pin.framesForwardKinematics(model, data, q[n])
        for frame in range(model.nframes):
            np.testing.assert_allclose(positions[n, frame], data.oMf[frame].translation, atol=1e-12)
            np.testing.assert_allclose(rotations[n, frame], data.oMf[frame].rotation, atol=1e-12)
