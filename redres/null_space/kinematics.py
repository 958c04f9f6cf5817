r"""The task's differential kinematics of a serial arm in the form of the paper's eq. 2.

The task Jacobian J (task coordinates per joint velocity, the rotation vector's through
Jlog3), an orthonormal basis N of its null space at every sample, oriented continuously
along a path, the costs' gradients projected onto it, (I - J^+ J) grad H = N N^T grad H,
and the minimum-norm Newton that puts configurations back on the task's poses.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ..costs.cost import Cost
from ..costs.point import KinematicPoints
from ..exceptions import ConfigError, PoseUnreachable
from ..model.robot_model import RobotModel

TASK_TOLERANCE = 1e-11
"""Largest task error [m, rad] the projection leaves."""

PROJECTION_ITERATIONS = 30
"""Newton iterations of the projection before a pose counts as out of reach."""

SINGULAR = 1e-7
"""Smallest singular value of J (angular rows times the characteristic length) over its
largest below which the arm is at a kinematic singularity: the path cannot be held."""


def check_arm(robot: RobotModel) -> None:
    """The null-space form is for serial chains: no loops, every joint actuated, one coordinate each.

    Raises:
        ConfigError: Naming the robot and what it has.
    """
    if robot.loops or len(robot.actuated_v) != robot.model.nv or robot.model.nq != robot.model.nv:
        raise ConfigError(f"redundancy parametrisation 'null_space' is for serial arms (no loops, every joint "
                          f"actuated, one coordinate per joint); robot {robot.name!r} has {len(robot.loops)} loops "
                          f"and {len(robot.actuated_v)} actuated of {robot.model.nv} joints: use 'joints'")


def task_jacobian(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Task coordinates (N, m) [m, rad] and J (N, m, nv) at configurations (N, nq)."""
    return robot.equations.task_terms(robot.data.states(q))


def null_bases(jacobian: np.ndarray) -> np.ndarray:
    """Orthonormal bases (N, nv, r) of the null spaces of full-row-rank J (N, m, nv), each
    turned towards the one before it (the rotation closest to it, Procrustes), so that the
    bases vary continuously along a path."""
    m = jacobian.shape[1]
    bases = np.swapaxes(np.linalg.svd(jacobian, full_matrices=True)[2][:, m:], 1, 2)
    if len(bases) < 2 or not bases.shape[2]:
        return bases
    # U_k = polar(N_k^T N_{k-1}) U_{k-1}: the relative turns, then their prefix products by doubling
    left, _, right = np.linalg.svd(np.swapaxes(bases[1:], 1, 2) @ bases[:-1])
    turns = np.concatenate([np.eye(bases.shape[2])[None], left @ right])
    step = 1
    while step < len(turns):
        turns[step:] = turns[step:] @ turns[:-step]
        step *= 2
    return bases @ turns


class NullSpacePoints(KinematicPoints):
    """Configurations seen as functions of coordinates z along orthonormal null-space bases N:
    q(z) = q + N z, so a cost's gradient in z is N^T grad H (its evaluate works unchanged)."""

    def __init__(self, robot: RobotModel, q: np.ndarray, bases: np.ndarray, jacobian: np.ndarray | None = None):
        super().__init__(robot, q)
        self.bases = bases
        if jacobian is not None:
            self.__dict__["jacobian"] = jacobian[:, :, robot.actuated_v]

    @cached_property
    def redundant(self) -> np.ndarray:
        """z = 0 at every configuration, shape (N, r)."""
        return np.zeros((len(self.q), self.bases.shape[2]))

    @cached_property
    def tangents(self) -> np.ndarray:
        """dq/dz = N, shape (N, nv, r)."""
        return self.bases

    @cached_property
    def jacobian(self) -> np.ndarray:
        """J, shape (N, m, actuators)."""
        return task_jacobian(self.robot, self.q)[1][:, :, self.robot.actuated_v]

    @cached_property
    def jacobian_derivatives(self) -> np.ndarray:
        """dJ/dz_j, J's derivative along each basis vector, shape (N, r, m, actuators)."""
        robot = self.robot
        variation = robot.equations.jacobian_variation(robot.data.tree, robot.data.states(self.q),
                                                       np.ascontiguousarray(np.swapaxes(self.bases, 1, 2)))[1]
        return variation[..., robot.actuated_v]


def projected_gradient(robot: RobotModel, cost: Cost, q: np.ndarray,
                       jacobian: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(I - J^+ J) grad H at configurations q (N, nq), shape (N, nv), and H (N,) (-inf: inadmissible).

    Args:
        jacobian: J at q (N, m, nv), if known.
    """
    if jacobian is None:
        jacobian = task_jacobian(robot, q)[1]
    bases = null_bases(jacobian)
    values, gradient = cost.evaluate(NullSpacePoints(robot, q, bases, jacobian))
    return (bases @ gradient[:, :, None])[:, :, 0], values


def project_onto_task(robot: RobotModel, q: np.ndarray, poses: np.ndarray,
                      times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The configurations nearest (to first order) to ``q`` (N, nq) that put the task frame at
    ``poses`` (N, m): Newton steps -J^+ e of least norm. Returns them and J there (N, m, nv).

    Raises:
        PoseUnreachable: A pose not reached, or J singular there, naming the first such time and why.
    """
    q = np.array(q, dtype=float)
    active = np.arange(len(q))
    measure = robot.equations.task
    error = np.zeros((len(q), poses.shape[1]))
    jacobians = np.zeros((len(q), poses.shape[1], robot.model.nv))
    for _ in range(PROJECTION_ITERATIONS):
        values, jacobian = task_jacobian(robot, q[active])
        error[active], jacobians[active] = measure.error(values, poses[active]), jacobian
        settled = np.abs(error[active]).max(1) <= TASK_TOLERANCE
        active, jacobian = active[~settled], jacobian[~settled]
        if not len(active):
            singular = _singular(robot, jacobians)
            if singular.any():
                _refuse_singular(robot, jacobians, singular, times)
            return q, jacobians
        gram = jacobian @ np.swapaxes(jacobian, 1, 2)
        step = -(np.swapaxes(jacobian, 1, 2) @ np.linalg.solve(gram, error[active][:, :, None]))[:, :, 0]
        q[active] = robot.integrate(q[active], step)
    first = int(active[0])
    raise PoseUnreachable(f"t = {times[first]:.4f} s: the task frame stays {np.abs(error[first]).max():.3g} "
                          f"(m, rad) off the pose after {PROJECTION_ITERATIONS} minimum-norm Newton steps: out of "
                          f"reach, or beyond a singularity of the arm", pose=poses[first], time=float(times[first]))


def _singular(robot: RobotModel, jacobian: np.ndarray) -> np.ndarray:
    """Which Jacobians (N, m, nv) are at a kinematic singularity (see :data:`SINGULAR`)."""
    values = np.linalg.svd(robot.equations.task.weights[:, None] * jacobian, compute_uv=False)
    return values[:, -1] <= SINGULAR * values[:, 0]


def _refuse_singular(robot: RobotModel, jacobian: np.ndarray, singular: np.ndarray, times: np.ndarray) -> None:
    first = int(np.argmax(singular))
    values = np.linalg.svd(robot.equations.task.weights[:, None] * jacobian[first], compute_uv=False)
    raise PoseUnreachable(f"t = {times[first]:.4f} s: the arm is at a kinematic singularity (the task Jacobian's "
                          f"smallest singular value is {values[-1]:.3g} of its largest {values[0]:.3g}): the path "
                          f"cannot be held there", time=float(times[first]))
