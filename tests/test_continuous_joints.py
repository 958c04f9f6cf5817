"""A PKM whose passive elbows are URDF 'continuous' joints (Pinocchio's RUBZ, q = (cos, sin), one
velocity): it loads, its home takes angles, and it plans the same actuator inputs as the same
mechanism with bounded revolute elbows, through Pinocchio's kinematics instead of the compiled ones."""

from __future__ import annotations

import numpy as np
import pytest

import redres
from redres.cli import _inspect_data, _print_inspect
from redres.model.description import expand_xacro
from redres.model.loading import bundled_robots
from redres.planning import default_config
from redres.tasks import Task, quintic_segments

from conftest import load_variant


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
    assert not continuous._tree.vectorized  # Pinocchio's kinematics: RUBZ is not a native joint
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
