"""The pipeline end to end on the bundled pick-and-place, plan files, and the paper's claim.

Paper, section 4.1-4.2: along the pick-and-place the non-redundant 3RRR meets type-II
singularities twice (det A changes sign twice), the redundant 3PRRR none.
"""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import zipfile

import numpy as np
import pytest

import redres
from redres.exceptions import ConfigError, PlanFileError, PoseUnreachable
from redres.planning import PlanningConfig, default_config, default_task, load_config, plan
from redres.planning.plan_file import Plan
from redres.tasks import Task, load_task, quintic_segments

from bundled import load_variant

_PLANS: dict[str, Plan] = {}


def _plan(variant: str) -> Plan:
    if variant not in _PLANS:
        _PLANS[variant] = plan(load_variant(variant))
    return _PLANS[variant]


def _sign_changes(values: np.ndarray) -> int:
    return int(np.sum(np.diff(np.sign(values)) != 0))


def test_three_rrr_crosses_type_two_singularities_twice():
    result = _plan("3RRR")
    assert _sign_changes(result.det_a) == 2
    assert result.zeta.shape == (1001, 0) and result.jerk.shape == (1000, 0)


def test_three_prrr_crosses_none_and_keeps_its_distance():
    result = _plan("3PRRR")
    assert _sign_changes(result.det_a) == 0
    assert result.type2.min() > 10 * _plan("3RRR").type2.min()


def test_plan_holds_the_task_the_loops_the_limits_and_the_working_mode():
    robot = load_variant("3PRRR")
    result = _plan("3PRRR")
    task = default_task(robot)
    limits = result.meta["limits"]
    assert result.meta["loop_residual"] <= 1e-9
    for k in range(0, len(result.t), 50):
        q = result.q[k]
        np.testing.assert_allclose(robot.pose(q), task.poses[k], atol=1e-9)
        assert np.abs(robot.loop_residual(q)).max() <= 1e-9
        assert robot.working_mode(q) == robot.home_mode
        np.testing.assert_allclose(result.actuated[k], robot.actuated(q), atol=0)
    np.testing.assert_allclose(result.actuated[:, 3:], result.zeta, atol=1e-12)
    assert np.all(np.abs(result.zeta_vel) <= np.array(limits["velocity"]) + 1e-9)
    assert np.all(np.abs(result.zeta_acc) <= np.array(limits["acceleration"]) + 1e-9)
    assert np.all(np.abs(result.jerk) <= np.array(limits["jerk"]) + 1e-9)
    lower, upper = (np.array(b) for b in limits["position"])
    assert np.all(result.zeta >= lower - 1e-12) and np.all(result.zeta <= upper + 1e-12)
    # the smoothed motion obeys the explicit-Euler dynamics of eq. 5
    dt = result.meta["dt"]
    np.testing.assert_allclose(np.diff(result.zeta, axis=0), dt * result.zeta_vel[:-1], atol=1e-12)
    np.testing.assert_allclose(np.diff(result.zeta_vel, axis=0), dt * result.zeta_acc[:-1], atol=1e-12)
    np.testing.assert_allclose(np.diff(result.zeta_acc, axis=0), dt * result.jerk, atol=1e-12)
    np.testing.assert_allclose(result.zeta_acc[-1], 0.0, atol=1e-12)  # c_fa = 1e16: a(n) = 0


def test_plan_file_round_trip_and_keys(tmp_path):
    result = _plan("3PRRR")
    path = result.save(tmp_path / "plan.npz")
    assert [p.name for p in tmp_path.iterdir()] == ["plan.npz"]  # no temporary left behind
    loaded = Plan.load(path)
    for key in ("t", "pose", "zeta_ref", "zeta", "zeta_vel", "zeta_acc", "jerk", "actuated", "q", "type2", "det_a"):
        np.testing.assert_array_equal(getattr(loaded, key), getattr(result, key))
    assert loaded.actuated_names == ["theta_1", "theta_2", "theta_3", "zeta_1", "zeta_2", "zeta_3"]
    assert loaded.pose.shape == (1001, 3) and loaded.jerk.shape == (1000, 3)
    meta = loaded.meta
    assert meta["robot"] == "3prrr" and meta["variant"] == "3PRRR" and meta["dt"] == 0.002
    assert set(meta["weights"]) >= {"c1", "c2", "c3", "cr", "ca", "cfv", "cfa"}
    assert set(meta["limits"]) == {"jerk", "acceleration", "velocity", "position"}
    assert meta["redres_version"] == redres.__version__ and meta["working_mode"]
    with np.load(path, allow_pickle=False) as archive:  # readable without redres
        assert json.loads(str(archive["meta"]))["task"] == "pick_and_place"


def test_plan_file_errors(tmp_path):
    with pytest.raises(PlanFileError, match="no such plan file"):
        Plan.load(tmp_path / "missing.npz")
    truncated = tmp_path / "truncated.npz"
    _plan("3RRR").save(truncated)
    truncated.write_bytes(truncated.read_bytes()[:200])
    with pytest.raises(PlanFileError, match="not a readable"):
        Plan.load(truncated)
    text = tmp_path / "text.npz"
    text.write_text("not a plan")
    with pytest.raises(PlanFileError, match=r"not a readable \.npz plan \(not a zip archive\)"):
        Plan.load(text)
    other = tmp_path / "other.npz"
    np.savez(other, t=np.zeros(3))
    with pytest.raises(PlanFileError, match="missing keys"):
        Plan.load(other)
    with pytest.raises(PlanFileError, match="does not exist"):
        _plan("3RRR").save(tmp_path / "no" / "plan.npz")


def test_save_into_a_folder_that_cannot_be_written(tmp_path, monkeypatch):
    def refused(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    result = _plan("3RRR")
    monkeypatch.setattr(os, "open", refused)  # as root, a read-only folder would still be written
    with pytest.raises(PlanFileError, match=r"cannot write in folder .*Permission denied"):
        result.save(tmp_path / "plan.npz")
    assert list(tmp_path.iterdir()) == []


def test_failed_save_leaves_nothing_behind(tmp_path, monkeypatch):
    result = _plan("3RRR")
    target = tmp_path / "plan.npz"
    result.save(target)
    before = target.read_bytes()

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken)
    with pytest.raises(PlanFileError, match="cannot write the plan: disk full"):
        result.save(target)
    assert target.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["plan.npz"]


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600)])
def test_saved_plan_has_the_permissions_of_a_new_file(tmp_path, umask, mode):
    previous = os.umask(umask)
    try:
        path = _plan("3RRR").save(tmp_path / "plan.npz")
    finally:
        os.umask(previous)
    assert stat.S_IMODE(path.stat().st_mode) == mode


@pytest.mark.parametrize("variant, far", [("3RRR", -0.3), ("3PRRR", -0.6)])
def test_unreachable_task_pose_names_the_time(variant, far):
    robot = load_variant(variant)
    time = np.arange(3) * 0.002
    poses = np.array([[0.0, 0.0, 0.0], [0.0, -0.15, 0.0], [0.0, far, 0.0]])
    with pytest.raises(PoseUnreachable, match=r"t = 0\.00[24]0 s.*out of reach: loop"):
        plan(robot, Task("far", ("x", "y", "rz"), time, poses, 0.002))


@pytest.mark.parametrize("text, message", [
    ("[costs]\nlink_distance = -1.0\n", r"\[costs\] link_distance: expected a number >= 0, found -1"),
    ("[smoothing]\ncr = nan\n", r"\[smoothing\] cr"),
    ("[limits]\njerk = 'fast'\n", r"\[limits\] jerk"),
    ("[limits]\nspeed = 1.0\n", "unknown key 'speed'"),
    ("[colors]\n", "unknown section 'colors'"),
    ("[gradient_projection]\naccuracy = 0.0\n", r"\[gradient_projection\] accuracy: expected a number > 0, found 0"),
    ("[gradient_projection]\ntolerance = nan\n", r"\[gradient_projection\] tolerance"),
    ("[gradient_projection]\nstep = 1e-3\n", "unknown key 'step'"),
])
def test_bad_config(tmp_path, text, message):
    path = tmp_path / "config.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_config(path)


def test_gradient_projection_accuracy_reaches_the_plan(tmp_path):
    """A coarser accuracy gives a reference on fewer knots, which differs from the default's by about it."""
    robot = load_variant("3PRRR")
    path = tmp_path / "config.toml"
    path.write_text("[gradient_projection]\naccuracy = 1e-4\n")
    config = load_config(path)
    assert config.accuracy == 1e-4 and config.tolerance == 1e-9
    task = Task("short", ("x", "y", "rz"), *quintic_segments(np.array([[0.0, 0.0, 0.0], [0.02, -0.01, 0.1]]),
                                                             np.array([0.3]), 0.002), 0.002)
    coarse, fine = plan(robot, task, config), plan(robot, task)
    difference = np.abs(coarse.zeta_ref - fine.zeta_ref).max()
    assert 1e-7 < difference < 3e-4  # [m]: an accuracy of 1e-4 per step, against the default 1e-6
    for result, accuracy in ((coarse, 1e-4), (fine, 1e-6)):  # the plan file says how it was integrated
        meta = result.meta["gradient_projection"]
        assert meta["accuracy"] == accuracy and meta["error"] <= accuracy and meta["residual"] <= 1e-9
    assert coarse.meta["gradient_projection"]["knots"] < fine.meta["gradient_projection"]["knots"]


def test_bundled_config_is_the_default():
    config = default_config(load_variant("3PRRR"))
    assert config.costs == {"jacobian_isotropy": 0.75, "link_distance": 75.0, "stroke_barrier": 0.025}
    assert config.limits["acceleration"] == 0.8
    assert PlanningConfig().costs == config.costs


def test_command_line_plan_writes_plan_and_plots(tmp_path):
    out = tmp_path / "plan.npz"
    result = subprocess.run([sys.executable, "-m", "redres.cli", "plan", "3prrr", "--variant", "3RRR",
                             "--out", str(out), "--plots", str(tmp_path / "plots")],
                            capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"})
    assert result.returncode == 0, result.stderr
    assert "det A changes sign 2 times" in result.stdout
    assert Plan.load(out).meta["variant"] == "3RRR"
    assert {p.name for p in (tmp_path / "plots").iterdir()} == {"actuators.png", "joint_limits.png", "singularity.png"}
    assert zipfile.is_zipfile(out)


def test_command_line_summary_says_when_the_reference_misses_its_accuracy(tmp_path):
    """A task across which the PRRR+2RRR's flow jumps within a 2 ms sample (see
    test_gradient_projection): the plan is made, and the summary says the estimate is above
    the accuracy, and why."""
    task = tmp_path / "jump.toml"
    task.write_text('name = "jump"\ncoordinates = ["x", "y", "rz"]\ndt = 0.002\nprofile = "quintic"\n'
                    'poses = [[-0.02, -0.09, -0.0872664626], [-0.0353, -0.1046, -0.3337], [-0.0462, -0.128, 0.1162]]\n'
                    'durations = [0.4, 0.8]\n')
    result = subprocess.run([sys.executable, "-m", "redres.cli", "plan", "3prrr", "--variant", "PRRR+2RRR",
                             "--task", str(task), "--out", str(tmp_path / "p.npz")], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    line = next(line for line in result.stdout.splitlines() if "local error estimate" in line)
    estimate = float(line.split("local error estimate ")[1].split()[0])
    assert estimate > 1e-3 and "above it" in line  # 1.3e-2 against the 1e-6 asked
    assert Plan.load(tmp_path / "p.npz").meta["gradient_projection"]["error"] == pytest.approx(estimate, rel=0.05)


def test_command_line_plan_bad_task_file(tmp_path):
    task = tmp_path / "task.toml"
    task.write_text('coordinates = ["x", "y", "rz"]\ndt = 0.002\n')
    result = subprocess.run([sys.executable, "-m", "redres.cli", "plan", "3prrr", "--task", str(task),
                             "--out", str(tmp_path / "p.npz")], capture_output=True, text=True)
    assert result.returncode == 2 and "missing field 'poses'" in result.stderr
    assert result.stderr.count("\n") == 1
    assert not (tmp_path / "p.npz").exists()


def test_config_imports_a_module_that_registers_a_cost(tmp_path, monkeypatch):
    (tmp_path / "lab_costs.py").write_text(
        "from redres.costs import COSTS, Cost\n"
        "@COSTS.register('lab_centred')\n"
        "class Centred(Cost):\n"
        "    def evaluate(self, points):\n"
        "        return -(points.redundant**2).sum(axis=1), -2.0 * points.redundant\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    path = tmp_path / "config.toml"
    path.write_text('imports = ["lab_costs"]\n[costs]\nlab_centred = 1.0\n')
    config = load_config(path)
    assert config.costs == {"lab_centred": 1.0}
    from redres.costs import COSTS

    assert "lab_centred" in COSTS
    path.write_text('imports = ["no_such_module_here"]\n')
    with pytest.raises(ConfigError, match="cannot import 'no_such_module_here'"):
        load_config(path)


@pytest.mark.slow
def test_command_line_compare_writes_table_and_plots(tmp_path):
    task = os.path.join(os.path.dirname(__file__), "data", "short_task.toml")
    result = subprocess.run([sys.executable, "-m", "redres.cli", "compare", "3prrr", "--task", task,
                             "--out", str(tmp_path)], capture_output=True, text=True,
                            env={**os.environ, "MPLBACKEND": "Agg"})
    assert result.returncode == 0, result.stderr
    table = (tmp_path / "compare.txt").read_text().splitlines()
    assert [line.split()[0] for line in table[1:]] == ["3RRR", "PRRR+2RRR", "2PRRR+RRR", "3PRRR"]
    assert [int(line.split()[1]) for line in table[1:]] == [0, 1, 2, 3]
    assert {p.name for p in tmp_path.iterdir()} >= {"compare.txt", "path_loci.png", "zeta.png", "theta.png",
                                                    "type2.png"}


def test_plan_takes_the_task_and_the_config_as_files(tmp_path):
    robot = load_variant("3PRRR")
    time, poses = quintic_segments(np.array([[0.0, 0.0, 0.0], [0.01, -0.01, 0.05]]), np.array([0.2]), 0.002)
    task_path = tmp_path / "short.csv"
    lines = [",".join(repr(float(v)) for v in (t, *pose)) for t, pose in zip(time, poses)]
    task_path.write_text("\n".join(["t,x,y,rz", *lines]) + "\n")
    config_path = tmp_path / "config.toml"
    config_path.write_text("[smoothing]\ncr = 1000.0\n")
    from_files = plan(robot, task=str(task_path), config=config_path)
    from_objects = plan(robot, task=load_task(task_path), config=load_config(config_path))
    assert np.array_equal(from_files.actuated, from_objects.actuated)
    assert from_files.meta["weights"]["cr"] == 1000.0 and from_files.meta["task"] == "short"
    with pytest.raises(ConfigError, match="expected a Task"):
        plan(robot, task=3)
