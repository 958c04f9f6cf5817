"""``redres compare panda``: the arm in form (a), in form (b) and without self-motion, one table.

The figures are recomputed here from plans of the public API, by Pinocchio's kinematics of the
arm's own URDF (tests/test_arms.py) and finite differences written here.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from test_arms import _pinocchio_arm, _poses_by_pinocchio

import redres
from redres.cli import main
from redres.exceptions import NotWithinLimits
from redres.planning.pipeline import default_config, default_task


def _figures_by_pinocchio(robot, q: np.ndarray, dt: float) -> dict[str, float]:
    model, frame = _pinocchio_arm("panda")
    data = model.createData()
    columns = [model.joints[model.getJointId(joint)].idx_q for joint in robot.actuated_names]
    joints = q[:, robot.actuated_q]
    lower, upper = model.lowerPositionLimit[columns], model.upperPositionLimit[columns]
    smallest = np.inf
    for values in joints:
        full = pin.neutral(model)
        full[columns] = values
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        jacobian = pin.computeFrameJacobian(model, data, full, frame, world)[:, columns]
        smallest = min(smallest, np.sqrt(np.linalg.det(jacobian @ jacobian.T)))
    return {"margin": np.minimum(joints - lower, upper - joints).min(), "manipulability": smallest,
            "velocity": np.abs(np.diff(joints, axis=0)).max() / dt,
            "acceleration": np.abs(np.diff(joints, 2, axis=0)).max() / dt ** 2,
            "jerk": np.abs(np.diff(joints, 3, axis=0)).max() / dt ** 3}


@pytest.mark.slow
def test_compare_an_arm_tabulates_both_forms_and_the_refusal_without_self_motion(tmp_path, capsys):
    assert main(["compare", "panda", "--out", str(tmp_path / "compare")]) == 0
    printed = capsys.readouterr().out
    assert (tmp_path / "compare" / "compare.txt").read_text().splitlines() == printed.splitlines()[:4]
    rows = {line[:22].strip(): line[22:].split() for line in printed.splitlines()[1:4]}
    robot = redres.load("panda")
    task = default_task(robot)
    for title, form in (("form (a): joints", "joints"), ("form (b): null space", "null_space")):
        plan = redres.plan(robot, config=replace(default_config(robot), parametrisation=form))
        expected = _figures_by_pinocchio(robot, plan.q, task.dt)
        position, rotation, margin, manipulability, velocity, acceleration, jerk = map(float, rows[title][:7])
        assert position < 1e-9 and rotation < 1e-9
        np.testing.assert_allclose(_poses_by_pinocchio("panda", robot, plan.q[::100][:, robot.actuated_q]),
                                   task.poses[::100], atol=1e-9)
        np.testing.assert_allclose([margin, manipulability, velocity, acceleration],
                                   [expected[k] for k in ("margin", "manipulability", "velocity", "acceleration")],
                                   rtol=5e-4, atol=5e-5)
        assert jerk == pytest.approx(expected["jerk"], rel=5e-4)
    # without self-motion the inverse kinematics refuses the path: the row names its time and joint
    held = np.broadcast_to(robot.redundant(robot.q_home), (len(task.poses), 1))
    with pytest.raises(NotWithinLimits) as refusal:
        robot.inverse_kinematics_path(task.poses, np.ascontiguousarray(held), q_start=robot.q_home, times=task.time)
    assert refusal.value.joint == "panda_joint7"
    assert " ".join(rows["no self-motion"]).startswith(f"refused at t = {refusal.value.time:.3f} s, panda_joint7:")
