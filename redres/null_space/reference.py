r"""The reference of the null-space form: the paper's eq. 2 integrated along the task.

.. math:: \dot q = J^+ \dot x + (I - J^+ J)\,\nabla H(q)

The self-motion term is integrated by the two-step Adams-Bashforth method on knots :data:`KNOT_STEP` apart; the
task term is the minimum-norm Newton onto the next knot's pose (its first step is
:math:`J^+ \Delta x`, the task error fed back, so the path is held at every knot to
:data:`~redres.null_space.kinematics.TASK_TOLERANCE`). Between knots the configurations are
interpolated by the cubic spline through the knots and projected onto their poses the same
way, all samples at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from ..costs.cost import Cost
from ..exceptions import NotWithinLimits, RedresError
from ..model.robot_model import RobotModel
from ..tasks import Task
from .kinematics import project_onto_task, projected_gradient

KNOT_STEP = 0.02
"""Time between knots of the reference's integration [s] (at least one sample)."""


@dataclass(frozen=True)
class NullSpaceReference:
    """The reference of the null-space form, and the task's path of least joint motion beside it.

    Attributes:
        q: eq. 2's configurations at every sample, shape (n+1, nq), on the task's poses.
        self_motion: (I - J^+ J) grad H at every sample [rad/s], shape (n+1, nv).
        cost: H at every sample (n+1,).
        least_motion: eq. 1's configurations (no self-motion) from the same start, (n+1, nq).
        knots: Number of knots integrated.
    """

    q: np.ndarray
    self_motion: np.ndarray
    cost: np.ndarray
    least_motion: np.ndarray
    knots: int


def null_space_reference(robot: RobotModel, cost: Cost, task: Task,
                         q_start: np.ndarray | None = None) -> NullSpaceReference:
    """Integrate eq. 2 along ``task`` from ``q_start`` (default: home) moved onto its first pose,
    and eq. 1 alone (q' = J^+ x', no self-motion) beside it, both at once.

    Raises:
        PoseUnreachable: A pose out of reach or at a singularity (naming the time and why).
        NotWithinLimits: The first pose's configuration is outside the joints' limits.
        RedresError: The cost is -inf (inadmissible) at a knot (naming the time).
    """
    times, poses = task.time, task.poses
    start = robot.q_home if q_start is None else np.asarray(q_start, dtype=float)
    q, jacobian = project_onto_task(robot, start[None], poses[:1], times[:1])
    _check_start(robot, q[0])
    q, jacobian = np.repeat(q, 2, axis=0), np.repeat(jacobian, 2, axis=0)  # eq. 2's path, eq. 1's path
    every = max(1, int(round(KNOT_STEP / task.dt)))
    knots = np.unique(np.concatenate([np.arange(0, task.stages, every), [task.stages]]))
    at_knots = np.empty((len(knots),) + q.shape)
    at_knots[0] = q
    motion = previous = _self_motion(robot, cost, q, jacobian, times[0])
    for i in range(1, len(knots)):  # Adams-Bashforth 2 on the self-motion, Newton onto the pose
        k, h = knots[i], times[knots[i]] - times[knots[i - 1]]
        q, jacobian = project_onto_task(robot, robot.integrate(q, h * (1.5 * motion - 0.5 * previous)),
                                        poses[[k, k]], times[[k, k]])
        at_knots[i] = q
        previous, motion = motion, _self_motion(robot, cost, q, jacobian, times[k])
    # between knots: the cubic spline through them (one coordinate per joint: check_arm), projected
    guess = at_knots if len(knots) == len(times) else CubicSpline(times[knots], at_knots, axis=0)(times)
    count = len(times)
    path, jacobian = project_onto_task(robot, np.concatenate([guess[:, 0], guess[:, 1]]), np.tile(poses, (2, 1)),
                                       np.tile(times, 2))
    motion, values = projected_gradient(robot, cost, path[:count], jacobian[:count])
    return NullSpaceReference(path[:count], motion, values, path[count:], len(knots))


def _self_motion(robot: RobotModel, cost: Cost, q: np.ndarray, jacobian: np.ndarray, time: float) -> np.ndarray:
    """The self-motions of the two paths at configurations q (2, nq) with their J (2, m, nv),
    shape (2, nv): (I - J^+ J) grad H for eq. 2's (the first), none for eq. 1's.

    Raises:
        RedresError: H is -inf there.
    """
    motion, value = projected_gradient(robot, cost, q[:1], jacobian[:1])
    if not np.isfinite(value[0]) or not np.all(np.isfinite(motion)):
        raise RedresError(f"t = {time:.4f} s: the cost is not finite along the null-space reference "
                          f"(H = {value[0]:.3g}): an inadmissible configuration")
    return np.vstack([motion, np.zeros_like(motion)])


def _check_start(robot: RobotModel, q: np.ndarray) -> None:
    """The start configuration is inside the joints' limits (else a NotWithinLimits naming the joint)."""
    lower, upper = robot.lower[robot.actuated_q], robot.upper[robot.actuated_q]
    values = q[robot.actuated_q]
    outside = (values < lower) | (values > upper)
    if outside.any():
        i = int(np.argmax(outside))
        name = robot.actuated_names[i]
        raise NotWithinLimits(f"t = 0 s: the first pose puts {name} at {values[i]:.6g}, outside its limits "
                              f"[{lower[i]:.6g}, {upper[i]:.6g}]", joint=name, value=float(values[i]),
                              lower=float(lower[i]), upper=float(upper[i]), time=0.0)
