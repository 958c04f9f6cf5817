"""A PKM whose passive elbows are URDF 'continuous' joints (Pinocchio's RUBZ, q = (cos, sin), one
velocity): it loads, its home takes angles, its configurations move as Pinocchio moves them, its
compiled inverse kinematics agrees with the numpy Newton on Pinocchio's kinematics, and it plans
the same actuator inputs as the same mechanism with bounded revolute elbows."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import redres
from redres.cli import _inspect_data, _print_inspect
from redres.model.description import expand_xacro
from redres.model import newton
from redres.model.loading import bundled_robots
from redres.planning import default_config, default_task
from redres.tasks import Task, quintic_segments

from bundled import load_variant


@pytest.fixture(scope="module")
def continuous(tmp_path_factory) -> redres.RobotModel:
    text = expand_xacro(bundled_robots()["3prrr"], {"variant": "3PRRR"})
    elbows = [f'<joint name="beta_{i}" type="revolute">' for i in (1, 2, 3)]
    assert all(text.count(elbow) == 1 for elbow in elbows)
    for elbow in elbows:
        text = text.replace(elbow, elbow.replace("revolute", "continuous"))
    path = tmp_path_factory.mktemp("continuous") / "3prrr_continuous.urdf"
    path.write_text(text)
    return redres.load(path)


def test_loads_with_angles_for_its_home(continuous, capsys) -> None:
    bounded = load_variant("3PRRR")
    assert continuous.model.nq == bounded.model.nq + 3 and continuous.model.nv == bounded.model.nv
    assert continuous.data.tree.vectorized  # the compiled kinematics
    np.testing.assert_allclose(continuous.actuated(continuous.q_home), bounded.actuated(bounded.q_home), atol=1e-12)
    np.testing.assert_allclose(continuous.pose(continuous.q_home), bounded.pose(bounded.q_home), atol=1e-12)
    assert continuous.home_mode == bounded.home_mode
    elbow = next(j for j in _inspect_data(continuous)["joints"] if j["name"] == "beta_1")
    assert elbow["type"] == "JointModelRUBZ" and elbow["lower"] is None and elbow["upper"] is None
    _print_inspect(_inspect_data(continuous))
    line = next(line for line in capsys.readouterr().out.splitlines() if line.split()[0] == "beta_1")
    assert line.split()[3:] == ["-", "-", f"{elbow['velocity']:.4g}"]


def test_plans_what_the_bounded_mechanism_plans(continuous) -> None:
    waypoints = np.array([[0.0, 0.0, 0.0], [0.03, -0.02, 0.15]])
    task = Task("short", ("x", "y", "rz"), *quintic_segments(waypoints, np.array([0.2]), 0.002), 0.002)
    config = default_config(load_variant("3PRRR"))  # the bundled robot's limits (the copy has no plan.toml)
    bounded, unbounded = redres.plan(load_variant("3PRRR"), task, config), redres.plan(continuous, task, config)
    assert unbounded.actuated_names == bounded.actuated_names
    np.testing.assert_allclose(unbounded.zeta_ref, bounded.zeta_ref, atol=1e-9)
    np.testing.assert_allclose(unbounded.actuated, bounded.actuated, atol=1e-9)
    assert unbounded.meta["smoothing"]["active_fraction"] > 0.1  # the limits bind: they are the same
    assert unbounded.meta["loop_residual"] < 1e-9


def test_configurations_move_as_pinocchio_moves_them(continuous) -> None:
    """integrate and its inverse, difference, against Pinocchio's (angles of any size: they wrap)."""
    rng = np.random.default_rng(13)
    q = np.array([pin.integrate(continuous.model, continuous.q_home, rng.standard_normal(continuous.model.nv))
                  for _ in range(5)])
    velocity = 2.0 * rng.standard_normal((5, continuous.model.nv))
    expected = [pin.integrate(continuous.model, a, b) for a, b in zip(q, velocity)]
    np.testing.assert_allclose(continuous.integrate(q, velocity), expected, rtol=0, atol=1e-14)
    target = np.array(expected)
    expected_difference = [pin.difference(continuous.model, a, b) for a, b in zip(q, target)]
    np.testing.assert_allclose(continuous.difference(q, target), expected_difference, rtol=0, atol=1e-13)


def test_compiled_newton_matches_the_numpy_newton_on_pinocchio(continuous, monkeypatch) -> None:
    task = default_task(load_variant("3PRRR"))
    rows = np.arange(0, len(task.poses), 50)
    rng = np.random.default_rng(14)
    guess = np.array([pin.integrate(continuous.model, continuous.q_home, 0.05 * rng.standard_normal(continuous.model.nv))
                      for _ in rows])
    solve = lambda: newton.solve(continuous.data, guess, continuous.layout.unknown_v, task.poses[rows])  # noqa: E731
    q, converged, matrices, _ = solve()
    with monkeypatch.context() as patch:
        patch.setattr(continuous.data.tree, "_vectorized", False)  # frames from Pinocchio, Newton in numpy
        patch.setattr(continuous.data, "cache", None)
        q_ref, converged_ref, matrices_ref, _ = solve()
    continuous.data.cache = None
    assert converged.all() and converged_ref.all()
    np.testing.assert_allclose(q, q_ref, atol=1e-10)
    np.testing.assert_allclose(matrices, matrices_ref, atol=1e-9)
    elbows = [continuous.model.joints[continuous.model.getJointId(f"beta_{i}")].idx_q for i in (1, 2, 3)]
    np.testing.assert_allclose(np.hypot(q[:, elbows], q[:, np.add(elbows, 1)]), 1.0, atol=1e-14)  # still (cos, sin)
