"""The clearance cost: distances against a computation by hand, its gradient against finite
differences, and a Panda plan that keeps away from an obstacle."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import redres
from redres.costs import COSTS, KinematicPoints
from redres.exceptions import ConfigError
from redres.tasks import load_task

ELBOW_OBSTACLES = [{"shape": "sphere", "radius": 0.05, "position": [-0.25, 0.1, 0.75]},
                   {"shape": "box", "size": [0.1, 0.1, 0.1], "position": [-0.2, -0.2, 0.6], "rpy": [0.1, 0.2, 0.3]}]


@pytest.fixture(scope="module")
def panda():
    return redres.load("panda")


def test_clearance_gradient_matches_finite_differences_near_the_elbow(panda):
    cost = COSTS.get("clearance")(panda, obstacles=ELBOW_OBSTACLES, activation=0.3)
    generator = np.random.default_rng(5)
    for _ in range(4):
        pose, zeta = generator.uniform(-0.03, 0.03, 6), generator.uniform(0.0, 0.3, 1)
        q = panda.inverse_kinematics(pose, zeta, q_guess=panda.q_home)
        value, gradient = cost.evaluate(KinematicPoints(panda, q))
        assert np.isfinite(value[0]) and value[0] < 0  # some pair within the activation distance
        step = 1e-6
        plus = panda.inverse_kinematics(pose, zeta + step, q_guess=q)
        minus = panda.inverse_kinematics(pose, zeta - step, q_guess=q)
        numeric = (cost.evaluate(KinematicPoints(panda, plus))[0][0]
                   - cost.evaluate(KinematicPoints(panda, minus))[0][0]) / (2 * step)
        np.testing.assert_allclose(gradient[0], [numeric], rtol=1e-5, atol=1e-7 * max(1.0, abs(numeric)))


def test_a_finger_box_to_sphere_distance_matches_the_one_by_hand(panda):
    """The Panda's fingers are boxes: the distance from a sphere is |c - clamp(c)| - r in the box's frame."""
    cost = COSTS.get("clearance")(panda, obstacles=[{"shape": "sphere", "radius": 0.02, "position": [0.0, 0.0, 0.0]}])
    data = panda.model.createData()
    generator = np.random.default_rng(2)
    q = panda.q_home
    pin.forwardKinematics(panda.model, data, q)
    objects = cost.geometry.geometryObjects
    fingers = [k for k, pair in enumerate(cost.geometry.collisionPairs) if "finger" in objects[pair.first].name]
    assert fingers
    for k in fingers[:3]:
        item = objects[cost.geometry.collisionPairs[k].first]
        box = data.oMi[item.parentJoint] * item.placement
        half = item.geometry.halfSide
        local_center = half * generator.uniform(-1, 1, 3) + np.array([0.0, 0.0, 0.05])  # above, or beside, the box
        radius = 0.02
        center = box.act(local_center)
        cost.geometry.geometryObjects[len(objects) - 1].placement = pin.SE3(np.eye(3), center)
        by_hand = np.linalg.norm(local_center - np.clip(local_center, -half, half)) - radius
        assert cost.distances(q)[k] == pytest.approx(by_hand, abs=1e-9)


def test_clearance_options_are_checked(panda):
    with pytest.raises(ConfigError, match="needs obstacles"):
        COSTS.get("clearance")(panda)
    with pytest.raises(ConfigError, match=r"obstacles\[0\].*radius"):
        COSTS.get("clearance")(panda, obstacles=[{"shape": "sphere", "radius": -1.0, "position": [0, 0, 0]}])
    with pytest.raises(ConfigError, match=r"obstacles\[0\].*shape"):
        COSTS.get("clearance")(panda, obstacles=[{"shape": "cone"}])
    with pytest.raises(ConfigError, match="activation"):
        COSTS.get("clearance")(panda, obstacles=ELBOW_OBSTACLES, activation=0.0)
    with pytest.raises(ConfigError, match="takes no options"):
        COSTS.get("clearance")(panda, obstacles=ELBOW_OBSTACLES, margin=0.1)


def test_the_panda_reach_plan_keeps_clear_of_an_obstacle_the_zero_self_motion_comes_close_to(panda, tmp_path):
    """The sphere is 4 cm from the upper arm with panda_joint3 held; the plan with clearance keeps over 8 cm."""
    folder = Path(panda.description.source).parent
    task = load_task(folder / "tasks" / "reach.toml")
    obstacle = {"shape": "sphere", "radius": 0.05, "position": [-0.25, -0.1, 0.72]}
    cost = COSTS.get("clearance")(panda, obstacles=[obstacle], activation=0.15)
    held, q = [], panda.q_home
    for pose in task.poses[:1200:50]:  # panda_joint3 held at home: joint 7 leaves its limits after ~2.4 s
        q = panda.inverse_kinematics(pose, np.zeros(1), q_guess=q)
        held.append(cost.distances(q).min())
    config = (folder / "plan.toml").read_text().replace("[smoothing]", (
        'clearance = 0.02\n[cost_options.clearance]\nactivation = 0.15\n'
        'obstacles = [{shape = "sphere", radius = 0.05, position = [-0.25, -0.1, 0.72]}]\n[smoothing]'))
    plan = redres.plan(panda, task, _write(tmp_path / "plan.toml", config))
    planned = [cost.distances(q).min() for q in plan.q[::25]]
    without = [cost.distances(q).min() for q in redres.plan(panda, task).q[::25]]
    assert min(held) < 0.045 and min(without) < 0.05
    assert min(planned) > 0.08
    actuated = plan.q[:, panda.actuated_q]
    assert np.all(actuated >= panda.lower[panda.actuated_q]) and np.all(actuated <= panda.upper[panda.actuated_q])


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path
