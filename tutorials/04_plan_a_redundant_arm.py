"""Plan the Panda's reach task, with its redundancy used and without it.

The hand moves 10 cm and rolls 2.5 rad in 3 s (redres/robots/panda/tasks/reach.toml). With
the redundant joint panda_joint3 held at home the wrist joint panda_joint7 would pass its
upper limit; the plan's self-motion keeps every joint inside. Printed for both: the
joint-limit margin (the smallest distance of any joint to its limits along the path [rad])
and the smallest Yoshikawa manipulability sqrt(det(J J^T)) of the hand's 6x7 Jacobian
(Pinocchio's, world-aligned, rows in m/s and rad/s).

Run: python tutorials/04_plan_a_redundant_arm.py
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import redres
from redres.exceptions import NotWithinLimits
from redres.tasks import load_task


def limit_margin(robot: redres.RobotModel, q: np.ndarray) -> float:
    """Smallest distance [rad] of any actuated joint to its limits over configurations ``q`` (N, nq)."""
    values = q[:, robot.actuated_q]
    return float(np.minimum(values - robot.lower[robot.actuated_q], robot.upper[robot.actuated_q] - values).min())


def smallest_manipulability(robot: redres.RobotModel, q: np.ndarray, frame: str) -> float:
    """Smallest sqrt(det(J J^T)) over configurations ``q`` (N, nq), J the frame's 6x7 Jacobian."""
    data, frame_id = robot.model.createData(), robot.model.getFrameId(frame)
    columns = robot.actuated_v
    values = []
    for configuration in q:
        jacobian = pin.computeFrameJacobian(robot.model, data, configuration, frame_id,
                                            pin.LOCAL_WORLD_ALIGNED)[:, columns]
        values.append(np.sqrt(np.linalg.det(jacobian @ jacobian.T)))
    return float(min(values))


def main() -> None:
    robot = redres.load("panda")
    assert robot.description.source is not None  # a bundled robot's arm.toml
    task = load_task(robot.description.source.parent / "tasks" / "reach.toml")
    frame = "panda_hand_tcp"

    plan = redres.plan(robot)  # the default task and robots/panda/plan.toml
    print(f"with self-motion: panda_joint3 from {plan.zeta[0, 0]:.3f} to {plan.zeta[-1, 0]:.3f} rad")
    print(f"with self-motion: joint-limit margin {limit_margin(robot, plan.q):.4f} rad, "
          f"smallest manipulability {smallest_manipulability(robot, plan.q, frame):.4f}")

    held = np.zeros((len(task.poses), 1))  # panda_joint3 held at its home value
    try:
        robot.inverse_kinematics_path(task.poses, held, q_start=robot.q_home, times=task.time)
    except NotWithinLimits as error:
        print(f"without self-motion: refused at t = {error.time:.3f} s: {error.joint} would reach "
              f"{error.value:.4f} rad, past its limit {error.upper:.4f} rad")
        assert error.time is not None
        before = task.time < error.time  # the part of the path the arm can still follow
        q = robot.inverse_kinematics_path(task.poses[before], held[before], q_start=robot.q_home)
        print(f"without self-motion, up to t = {error.time:.3f} s: joint-limit margin "
              f"{limit_margin(robot, q):.4f} rad, smallest manipulability "
              f"{smallest_manipulability(robot, q, frame):.4f}")
    else:
        print("without self-motion: the path is followed inside the limits")


if __name__ == "__main__":
    main()
