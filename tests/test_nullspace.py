"""The null-space form of the paper's eq. 2 for serial arms (``parametrisation = "null_space"``).

Independent references: Pinocchio's forward kinematics of the arm's own URDF (read apart from
redres, tests/test_arms.py), the joints' rates by finite differences written here, and the
limits read from the URDF by Pinocchio.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from test_arms import _pinocchio_arm, _poses_by_pinocchio

import redres
from redres.planning.pipeline import default_config, default_task


def _null_space_config(robot):
    return replace(default_config(robot), parametrisation="null_space")


def _rates_resting_before_and_after(q: np.ndarray, dt: float) -> list[np.ndarray]:
    """Velocity, acceleration and jerk of every joint, the arm at rest before t = 0 and after the end."""
    padded = np.vstack([q[:1], q[:1], q, q[-1:], q[-1:]])
    return [np.diff(padded, order, axis=0) / dt ** order for order in (1, 2, 3)]


@pytest.mark.parametrize("name", ["panda", "xarm7"])
def test_the_null_space_plan_follows_the_path_by_pinocchio_and_holds_every_joints_limits(name):
    robot = redres.load(name)
    config = _null_space_config(robot)
    plan = redres.plan(robot, config=config)
    task = default_task(robot)
    actuated = plan.q[:, robot.actuated_q]
    np.testing.assert_allclose(_poses_by_pinocchio(name, robot, actuated[::20]), task.poses[::20], atol=1e-6)
    model, _ = _pinocchio_arm(name)
    index = [model.joints[model.getJointId(joint)].idx_q for joint in robot.actuated_names]
    lower, upper = model.lowerPositionLimit[index], model.upperPositionLimit[index]
    assert np.all(actuated >= lower) and np.all(actuated <= upper)
    velocity, acceleration, jerk = _rates_resting_before_and_after(actuated, task.dt)
    slack = 1 + 1e-6
    assert np.all(np.abs(velocity) <= model.velocityLimit[index] * slack)
    assert np.abs(acceleration).max() <= config.limits["acceleration"] * slack
    assert np.abs(jerk).max() <= config.limits["jerk"] * slack
    assert plan.meta["parametrisation"] == "null_space"
    np.testing.assert_array_equal(plan.zeta, plan.q[:, robot.redundant_q])
