r"""The reference motion of the redundant joints by gradient projection (eqs. 2 and 10).

The redundant joints zeta parameterise the self-motion of the closed chain at a fixed
pose, so the gradient projection of eq. 2 with :math:`\dot q_0 = \nabla H` reads, in
these coordinates, :math:`\dot\zeta = \nabla_\zeta H(\zeta; X(t))` (eq. 10): the
redundant joints climb H while the inverse kinematics keeps the end-effector on its
path.

The flow is stiff (with the paper's weights in SI, H1 alone has rates of 300-2000 1/s,
against the 1000 1/s at which an explicit 2 ms Euler step starts to overshoot), so it is
integrated by implicit Euler, which is stable at any step and keeps the exact lag of a
stiff component behind a moving maximum:

.. math:: R_k = \zeta_k - \zeta_{k-1} - h_k \nabla H(\zeta_k; X_k) = 0, \quad k = 1 \dots n.

All n equations are solved together, by Newton's method on the whole trajectory: the
Jacobian is block lower-bidiagonal, :math:`I - h_k G_k` on the diagonal (G: the Hessian
of H in zeta, by finite differences of the exact gradient) and :math:`-I` below, one
banded LAPACK solve per iteration; every evaluation (inverse kinematics, H, its gradient)
is one batched call over all steps. A coarse time grid is solved first; its solution and
Hessians, interpolated, start the next finer grid, whose iterations then reuse those
Hessians (a chord method) until they stop contracting.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..costs.cost import Cost
from ..costs.point import KinematicPoints
from ..exceptions import ConfigError, PoseUnreachable, RedresError
from ..model.robot_model import RobotModel
from ..tasks import Task

_STRIDES = (32, 8, 1)  # time grids, in task steps, from coarse to fine
_HESSIAN_STEP = 1e-6  # [m or rad] finite-difference step of the Hessian
_ITERATIONS = 40  # Newton iterations per grid before giving up
_CONTRACTION = 0.3  # a chord iteration that shrinks the residual less than this refreshes the Hessians


@dataclass(frozen=True)
class ReferenceMotion:
    """Output of the gradient projection.

    Attributes:
        zeta: Redundant joint values along the task [m or rad], shape (n+1, redundancy).
        q: Configurations, shape (n+1, nq).
        cost: H along the task, shape (n+1,).
        iterations: Newton iterations on the task's own grid.
        residual: Largest implicit-Euler residual left, max_k |R_k| [m or rad].
    """

    zeta: np.ndarray
    q: np.ndarray
    cost: np.ndarray
    iterations: int
    residual: float


class _Flow:
    """H and its gradient along a set of task poses, evaluated at all of them at once."""

    def __init__(self, robot: RobotModel, cost: Cost, poses: np.ndarray, times: np.ndarray,
                 mode: tuple[int, ...]):
        self.robot, self.cost, self.poses, self.times, self.mode = robot, cost, poses, times, mode

    def solve(self, zeta: np.ndarray, q_guess: np.ndarray, rows: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Inverse kinematics and H at redundant values ``zeta`` (K, Nr) of the poses ``rows``.

        Returns:
            q (K, nq), whether each pose was reached with H finite (K,), H (K,), grad H (K, Nr).
        """
        rows = np.arange(len(self.poses)) if rows is None else rows
        q, reached = self.robot.solve_inverse_kinematics(self.poses[rows], zeta, q_guess, self.mode)
        values = np.full(len(rows), -np.inf)
        gradients = np.zeros_like(zeta)
        if reached.any():
            try:
                values[reached], gradients[reached] = self.cost.evaluate(KinematicPoints(self.robot, q[reached]))
            except np.linalg.LinAlgError:  # a step exactly at a singularity: find it, one step at a time
                for k in np.flatnonzero(reached):
                    try:
                        value, gradient = self.cost.evaluate(KinematicPoints(self.robot, q[k]))
                        values[k], gradients[k] = value[0], gradient[0]
                    except np.linalg.LinAlgError:
                        continue
        return q, reached & np.isfinite(values), values, gradients

    def hessians(self, q: np.ndarray, gradients: np.ndarray) -> np.ndarray:
        """Hessians of H in zeta (K, Nr, Nr), by forward differences of the exact gradient.

        The configuration at zeta + eps e_j is q + eps dq/dzeta_j (closed to O(eps^2)).
        """
        count, nr = gradients.shape
        tangents = self.robot.velocity_maps(q)[1]  # (K, nv, Nr)
        shifted = self.robot.integrate(np.repeat(q, nr, axis=0),
                                        _HESSIAN_STEP * np.swapaxes(tangents, 1, 2).reshape(count * nr, -1))
        _, shifted_gradients = self.cost.evaluate(KinematicPoints(self.robot, shifted))
        hessians = (shifted_gradients.reshape(count, nr, nr) - gradients[:, None, :]) / _HESSIAN_STEP
        return 0.5 * (hessians + np.swapaxes(hessians, 1, 2))

    def fail(self, rows: np.ndarray, reached: np.ndarray, zeta: np.ndarray) -> RedresError:
        """The error for the first step not reached (unreachable pose or H = -inf)."""
        first = int(np.flatnonzero(~reached)[0])
        time = float(self.times[rows[first]])
        return RedresError(
            f"gradient projection left the admissible set of the cost or the reach at t = {time:.4f} s "
            f"(zeta = {np.array2string(zeta[first], precision=4)}); lower the weights")


def _newton_matrix_solve(hessians: np.ndarray, steps: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """Solve the implicit-Euler Newton system (block lower-bidiagonal) for the update, (K, Nr).

    Row k: (I - h_k G_k) d_k - d_{k-1} = -R_k, with d_0 = 0; one banded LAPACK solve.
    """
    count, nr = residual.shape
    size = count * nr
    upper, lower = nr - 1, nr
    banded = np.zeros((upper + lower + 1, size))
    diagonal = np.eye(nr) - steps[:, None, None] * hessians
    a, b = np.meshgrid(np.arange(nr), np.arange(nr), indexing="ij")  # diagonal block entries (a, b)
    columns = (np.arange(count)[:, None, None] * nr + b).reshape(-1)
    banded[(upper + a - b)[None].repeat(count, 0).reshape(-1), columns] = diagonal.reshape(-1)
    banded[upper + nr, : size - nr] = -1.0  # -I below the diagonal blocks
    return scipy.linalg.solve_banded((lower, upper), banded, -residual.reshape(-1)).reshape(count, nr)


def _implicit_euler(flow: _Flow, rows: np.ndarray, zeta_start: np.ndarray, zeta: np.ndarray, q: np.ndarray,
                    hessians: np.ndarray | None, tolerance: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool, int, float]:
    """Solve the implicit-Euler equations on the poses ``rows`` (rows[0]: the fixed start).

    Args:
        zeta, q: Starting iterate of steps rows[1:], shapes (K, Nr), (K, nq).
        hessians: Hessians to start the chord iterations with (K, Nr, Nr), or None.

    Returns:
        zeta, q, H, grad H, Hessians, whether they are at the returned q, iterations, residual max-norm.
    """
    steps = np.diff(flow.times[rows])
    unknown = rows[1:]
    q, reached, values, gradients = flow.solve(zeta, q, unknown)
    if not reached.all():
        raise flow.fail(unknown, reached, zeta)

    def residual_of(z: np.ndarray, g: np.ndarray) -> np.ndarray:
        return z - np.vstack([zeta_start, z[:-1]]) - steps[:, None] * g

    residual = residual_of(zeta, gradients)
    fresh = hessians is None
    if fresh:
        hessians = flow.hessians(q, gradients)
    norm = np.abs(residual).max()
    iterations = 0
    while norm > tolerance:
        if iterations == _ITERATIONS:
            raise RedresError(f"gradient projection did not converge on the grid of {len(rows)} steps "
                              f"(implicit-Euler residual {norm:.3g} after {_ITERATIONS} iterations)")
        update = _newton_matrix_solve(hessians, steps, residual)
        tangents = flow.robot.velocity_maps(q)[1]
        fraction = 1.0
        while True:
            trial = zeta + fraction * update
            guess = flow.robot.integrate(q, np.einsum("kvj,kj->kv", tangents, fraction * update))
            q_trial, reached, values_trial, gradients_trial = flow.solve(trial, guess, unknown)
            trial_norm = np.abs(residual_of(trial, gradients_trial)).max() if reached.all() else np.inf
            if trial_norm < norm or fraction < 1e-3:
                break
            if not fresh:  # the reused Hessians may be what fails: refresh them first
                hessians, fresh = flow.hessians(q, gradients), True
                update = _newton_matrix_solve(hessians, steps, residual)
                continue
            fraction *= 0.5
        if not reached.all():
            raise flow.fail(unknown, reached, trial)
        iterations += 1
        contraction = trial_norm / norm
        zeta, q, values, gradients = trial, q_trial, values_trial, gradients_trial
        residual, norm = residual_of(zeta, gradients), trial_norm
        if contraction > _CONTRACTION and norm > tolerance:
            hessians, fresh = flow.hessians(q, gradients), True
        else:
            fresh = False
    return zeta, q, values, gradients, hessians, fresh, iterations, norm


def maximize_at_pose(robot: RobotModel, cost: Cost, pose: np.ndarray, zeta: np.ndarray, q_guess: np.ndarray,
                     mode: tuple[int, ...], tolerance: float = 1e-10,
                     iterations: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """A local maximum of H over the redundant joints at a fixed pose.

    Damped Newton (Levenberg-Marquardt) on the exact gradient with finite-difference
    Hessians, each step accepted only if H does not decrease, inside the redundant joints'
    limits; it stops at ``tolerance`` on the gradient or when the steps reach round-off.

    Returns:
        The redundant values and the configuration there.

    Raises:
        RedresError: The start is not admissible (H = -inf).
    """
    flow = _Flow(robot, cost, np.asarray(pose, dtype=float)[None], np.zeros(1), mode)
    zeta = np.asarray(zeta, dtype=float)[None]
    q, reached, value, gradient = flow.solve(zeta, np.asarray(q_guess, dtype=float)[None])
    if not reached[0]:
        raise RedresError(f"the cost is -inf or the pose out of reach at the start zeta = {zeta[0]}")
    span = robot.upper[robot.redundant_q] - robot.lower[robot.redundant_q]
    lower, upper = robot.lower[robot.redundant_q] + 1e-6 * span, robot.upper[robot.redundant_q] - 1e-6 * span
    damping = 1.0
    for _ in range(iterations):
        if np.abs(gradient).max() <= tolerance:
            break
        hessian = flow.hessians(q, gradient)[0]
        scale = max(np.abs(np.linalg.eigvalsh(hessian)).max(), 1e-12)
        improved = False
        while damping < 1e12:
            shift = max(np.linalg.eigvalsh(hessian).max(), 0.0) + damping * scale
            step = np.linalg.solve(shift * np.eye(len(hessian)) - hessian, gradient[0])
            trial = np.clip(zeta + step, lower, upper)
            q_trial, reached, value_trial, gradient_trial = flow.solve(trial, q)
            if reached[0] and value_trial[0] >= value[0]:
                improved = True
                break
            damping *= 10.0
        if not improved or np.abs(trial - zeta).max() <= 1e-13:  # at the round-off floor of H
            break
        zeta, q, value, gradient = trial, q_trial, value_trial, gradient_trial
        damping = max(damping / 100.0, 1e-12)
    return zeta[0], q[0]


def _interpolate(times: np.ndarray, known: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Piecewise-linear interpolation of ``values`` (K, ...) given at ``known`` times, at ``times``."""
    flat = values.reshape(len(values), -1)
    return np.column_stack([np.interp(times, known, column) for column in flat.T]).reshape(
        (len(times),) + values.shape[1:])


def gradient_projection(robot: RobotModel, cost: Cost, task: Task, zeta_start: np.ndarray | None = None,
                        maximize_start: bool = True, tolerance: float = 1e-9,
                        progress: Callable[[int, int], None] | None = None) -> ReferenceMotion:
    """Integrate zeta' = grad H along the task (implicit Euler on the task's grid).

    Args:
        robot: The robot; its task coordinates must match the task's.
        cost: H (e.g. :func:`redres.costs.build_cost`).
        task: The end-effector trajectory.
        zeta_start: Start of the redundant joints (default: their home values).
        maximize_start: First climb to a local maximum of H at the first pose (default).
        tolerance: Largest implicit-Euler residual left [m or rad].
        progress: Called with (grid, grids) as the time grids are solved.

    Raises:
        ConfigError: The task's coordinates are not the robot's, or a bad tolerance.
        PoseUnreachable: A pose is out of reach (names the time).
        RedresError: The flow leaves the admissible set of H or the reach (names the time).
    """
    if tuple(task.coordinates) != tuple(robot.task_coordinates):
        raise ConfigError(f"task {task.name!r} has coordinates {list(task.coordinates)} but robot "
                          f"{robot.name!r} has {robot.task_coordinates}")
    if not tolerance > 0 or not np.isfinite(tolerance):
        raise ConfigError(f"tolerance must be finite and > 0, got {tolerance}")
    mode = robot.home_mode
    flow = _Flow(robot, cost, task.poses, task.time, mode)
    zeta0 = robot.redundant(robot.q_home) if zeta_start is None else np.asarray(zeta_start, dtype=float)
    try:
        q0 = robot.inverse_kinematics(task.poses[0], zeta0, q_guess=robot.q_home, mode=mode)
    except PoseUnreachable as error:
        raise PoseUnreachable(f"{error} at t = {task.time[0]:.4f} s", pose=task.poses[0], time=task.time[0]) \
            from None
    if maximize_start:
        zeta0, q0 = maximize_at_pose(robot, cost, task.poses[0], zeta0, q0, mode)
    n = task.stages
    grids = [np.unique(np.append(np.arange(0, n + 1, stride), n)) for stride in _STRIDES if stride < n] + \
        [np.arange(n + 1)]
    grids = [g for i, g in enumerate(grids) if i == len(grids) - 1 or len(g) < len(grids[i + 1])]
    rows = grids[0]
    q = robot.inverse_kinematics_path(task.poses[rows[1:]], np.broadcast_to(zeta0, (len(rows) - 1, len(zeta0))),
                                      q_start=q0, mode=mode, times=task.time[rows[1:]])
    zeta = np.broadcast_to(zeta0, (len(rows) - 1, len(zeta0))).copy()
    hessians = None
    for level, rows in enumerate(grids):
        if level:
            known = grids[level - 1]
            times, known_times = task.time[rows[1:]], task.time[known]
            zeta = _interpolate(times, known_times, np.vstack([zeta0, zeta]))
            q = _interpolate(times, known_times, np.vstack([q0, q])) if robot.model.nq == robot.model.nv else \
                np.vstack([q0, q])[np.searchsorted(known, rows[1:])]
            hessians = _interpolate(times, known_times[1:], hessians)
        zeta, q, values, gradients, hessians, fresh, iterations, residual = _implicit_euler(
            flow, rows, zeta0, zeta, q, hessians, tolerance)
        if level + 1 < len(grids) and not fresh:  # cheap on this grid, and they start the next one
            hessians = flow.hessians(q, gradients)
        if progress is not None:
            progress(level + 1, len(grids))
    value0 = cost.evaluate(KinematicPoints(robot, q0))[0]
    return ReferenceMotion(zeta=np.vstack([zeta0, zeta]), q=np.vstack([q0, q]), cost=np.concatenate([value0, values]),
                           iterations=iterations, residual=float(residual))
