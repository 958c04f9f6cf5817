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
Hessians, interpolated, start the next finer grid. Between finite-difference refreshes
(where an iteration stops contracting), each step's Hessian follows the iterates by a
symmetric secant (Powell-symmetric-Broyden) update. Where a coarse step cannot follow
the flow (it jumps, or has no solution), the task's grid is marched window by window.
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

_STRIDES = (16, 1)  # time grids, in task steps, from coarse to fine
_WINDOW = 64  # steps per window where the finest grid is marched window after window
_HESSIAN_STEP = 1e-6  # [m or rad] finite-difference step of the Hessian
_ITERATIONS = 40  # Newton iterations per grid before giving up
_STALLED = 4  # ... or after this many iterations in a row that barely reduce the residual
_SMALLEST_STEP = 0.05  # the line search's last fraction of a Newton step
_ROUND_OFF_STEP = 1e-10  # [m or rad] steps of the maximisation this small are at H's round-off floor
_CONTRACTION = 0.3  # an iteration that shrinks the residual less than this refreshes the Hessians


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


class _StepFailed(RedresError):
    """No implicit-Euler solution was found on a grid (from the given start)."""


@dataclass
class _Grid:
    """The implicit-Euler solution on the steps ``rows[1:]`` of a time grid (rows[0]: its fixed start)."""

    rows: np.ndarray
    zeta: np.ndarray
    q: np.ndarray
    values: np.ndarray
    gradients: np.ndarray
    hessians: np.ndarray
    iterations: int
    residual: float


class _Flow:
    """H and its gradient along a set of task poses, evaluated at all of them at once."""

    def __init__(self, robot: RobotModel, cost: Cost, poses: np.ndarray, times: np.ndarray,
                 mode: tuple[int, ...]):
        self.robot, self.cost, self.poses, self.times, self.mode = robot, cost, poses, times, mode
        self.rates = np.gradient(poses, times, axis=0) if len(times) > 1 else np.zeros_like(poses)
        """Task velocities [m/s, rad/s], shape like ``poses``."""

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

    def fail(self, rows: np.ndarray, reached: np.ndarray, zeta: np.ndarray) -> _StepFailed:
        """The error for the first step not reached (unreachable pose or H = -inf)."""
        first = int(np.flatnonzero(~reached)[0])
        time = float(self.times[rows[first]])
        return _StepFailed(
            f"gradient projection left the admissible set of the cost or the reach at t = {time:.4f} s "
            f"(zeta = {np.array2string(zeta[first], precision=4)}); lower the weights")


def _newton_update(hessians: np.ndarray, steps: np.ndarray, residual: np.ndarray) -> np.ndarray | None:
    """The Newton update of the implicit-Euler equations, or None where the matrix is singular."""
    try:
        update = _newton_matrix_solve(hessians, steps, residual)
    except (np.linalg.LinAlgError, ValueError):
        return None
    return update if np.all(np.isfinite(update)) else None


def _secant_update(hessians: np.ndarray, step: np.ndarray, change: np.ndarray) -> np.ndarray:
    """Powell-symmetric-Broyden update of each step's Hessian from a step and its gradient change."""
    norm = np.einsum("kj,kj->k", step, step)
    ok = norm > 0
    norm = np.where(ok, norm, 1.0)[:, None, None]
    miss = change - np.einsum("kij,kj->ki", hessians, step)
    outer = miss[:, :, None] * step[:, None, :]
    along = np.einsum("ki,ki->k", miss, step)[:, None, None] * step[:, :, None] * step[:, None, :] / norm
    update = (outer + np.swapaxes(outer, 1, 2) - along) / norm
    return hessians + np.where(ok[:, None, None], update, 0.0)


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
                    hessians: np.ndarray | None, tolerance: float, fresh_hessians: bool) -> _Grid:
    """Solve the implicit-Euler equations on the poses ``rows`` by Newton (rows[0]: the fixed start).

    Args:
        zeta, q: Starting iterate of steps rows[1:], shapes (K, Nr), (K, nq).
        hessians: Hessians to start the iterations with (K, Nr, Nr), or None.
        fresh_hessians: Return Hessians evaluated at the solution (to start a finer grid).

    Raises:
        _StepFailed: No convergence, or a step out of reach or of H's admissible set.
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
    iterations, stalled = 0, 0

    def refreshed_update() -> np.ndarray:
        """The update with Hessians evaluated anew at the current iterate."""
        nonlocal hessians, fresh
        hessians, fresh = flow.hessians(q, gradients), True
        update = _newton_update(hessians, steps, residual)
        if update is None:
            raise _StepFailed(f"the implicit-Euler Newton matrix is singular on the grid of {len(rows)} steps")
        return update

    while norm > tolerance:
        if iterations == _ITERATIONS or stalled == _STALLED:
            worst = int(np.abs(residual).max(axis=1).argmax())
            raise _StepFailed(
                f"gradient projection found no implicit-Euler step at t = {flow.times[unknown[worst]]:.4f} s "
                f"(zeta = {np.array2string(zeta[worst], precision=4)}, residual {norm:.3g} after {iterations} "
                f"iterations on a grid of {len(rows)} steps): the flow runs into the border of the cost's "
                "admissible set or of the reach; lower the weights")
        update = _newton_update(hessians, steps, residual)
        if update is None:  # singular with the reused Hessians
            update = refreshed_update()
        tangents = flow.robot.velocity_maps(q)[1]
        fraction = 1.0
        while True:
            trial = zeta + fraction * update
            guess = flow.robot.integrate(q, np.einsum("kvj,kj->kv", tangents, fraction * update))
            q_trial, reached, values_trial, gradients_trial = flow.solve(trial, guess, unknown)
            trial_norm = np.abs(residual_of(trial, gradients_trial)).max() if reached.all() else np.inf
            if trial_norm < norm or fraction < _SMALLEST_STEP:
                break
            if not fresh:  # the reused Hessians may be what fails: refresh them first
                update = refreshed_update()
                continue
            fraction *= 0.5
        if not reached.all():
            raise flow.fail(unknown, reached, trial)
        iterations += 1
        contraction = trial_norm / norm
        stalled = stalled + 1 if contraction > 0.9 else 0
        hessians = _secant_update(hessians, trial - zeta, gradients_trial - gradients)
        zeta, q, values, gradients = trial, q_trial, values_trial, gradients_trial
        residual, norm = residual_of(zeta, gradients), trial_norm
        if contraction > _CONTRACTION and norm > tolerance:
            hessians, fresh = flow.hessians(q, gradients), True
        else:
            fresh = False
    if fresh_hessians and not fresh:
        hessians = flow.hessians(q, gradients)
    return _Grid(rows, zeta, q, values, gradients, hessians, iterations, float(norm))


def maximize_at_pose(robot: RobotModel, cost: Cost, pose: np.ndarray, zeta: np.ndarray, q_guess: np.ndarray,
                     mode: tuple[int, ...], tolerance: float = 1e-10,
                     iterations: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """A local maximum of H over the redundant joints at a fixed pose.

    Damped Newton (Levenberg-Marquardt) on the exact gradient with finite-difference
    Hessians, each step accepted only if H does not decrease, inside the redundant joints'
    limits; it stops at ``tolerance`` on the gradient or when a step is below 1e-10 (m or
    rad), where the finite-difference Hessian meets H's round-off.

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
            if np.abs(step).max() <= _ROUND_OFF_STEP:
                break
            trial = np.clip(zeta + step, lower, upper)
            guess = robot.integrate(q, (robot.velocity_maps(q)[1] @ (trial - zeta)[:, :, None])[:, :, 0])
            q_trial, reached, value_trial, gradient_trial = flow.solve(trial, guess)
            if reached[0] and value_trial[0] >= value[0]:
                improved = True
                break
            damping *= 10.0
        if not improved:
            break
        zeta, q, value, gradient = trial, q_trial, value_trial, gradient_trial
        damping = max(damping / 100.0, 1e-12)
    return zeta[0], q[0]


def _single_step_error(flow: _Flow, row: int, zeta: np.ndarray, q: np.ndarray, failure: RedresError) -> RedresError:
    """The error for a single step that has no solution: the pose out of reach at the last zeta
    (naming the time, the pose and the loop that stays open), else why the step failed."""
    try:
        flow.robot.inverse_kinematics(flow.poses[row], zeta, q_guess=q, mode=flow.mode)
    except PoseUnreachable as error:
        time = float(flow.times[row])
        return PoseUnreachable(f"t = {time:.4f} s: {error} (with the redundant joints at "
                               f"{np.array2string(zeta, precision=4)}, where the gradient projection got)",
                               pose=flow.poses[row], time=time)
    except RedresError as error:
        return error
    return failure if isinstance(failure, PoseUnreachable) else RedresError(str(failure))


def _interpolate(times: np.ndarray, known: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Piecewise-linear interpolation of ``values`` (K, ...) given at ``known`` times, at ``times``."""
    flat = values.reshape(len(values), -1)
    return np.column_stack([np.interp(times, known, column) for column in flat.T]).reshape(
        (len(times),) + values.shape[1:])


def _hermite(times: np.ndarray, known: np.ndarray, values: np.ndarray, slopes: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of ``values`` (K, d) with time derivatives ``slopes`` (K, d) at ``times``."""
    index = np.clip(np.searchsorted(known, times, side="right") - 1, 0, len(known) - 2)
    span = (known[index + 1] - known[index])[:, None]
    s = (times - known[index])[:, None] / span
    return ((2 * s**3 - 3 * s**2 + 1) * values[index] + (s**3 - 2 * s**2 + s) * span * slopes[index]
            + (3 * s**2 - 2 * s**3) * values[index + 1] + (s**3 - s**2) * span * slopes[index + 1])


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
    value0, gradient0 = cost.evaluate(KinematicPoints(robot, q0))
    start = _Grid(np.zeros(1, dtype=int), zeta0[None], q0[None], value0, gradient0, np.zeros((1, 0, 0)), 0, 0.0)
    n = task.stages
    grids = [np.unique(np.append(np.arange(0, n + 1, stride), n)) for stride in _STRIDES if stride < n] + \
        [np.arange(n + 1)]
    grids = [g for i, g in enumerate(grids) if i == len(grids) - 1 or len(g) < len(grids[i + 1])]
    solved: _Grid | None = None  # the finest grid solved so far
    failed = False
    for level, rows in enumerate(grids):
        finest = level == len(grids) - 1
        if finest and failed:  # a coarse step jumped where the flow does not: march the task's grid
            solved = _march(flow, rows, start, solved, tolerance)
        else:
            try:
                zeta, q, hessians = _start_on(flow, rows, start, solved)
                solved = _implicit_euler(flow, rows, zeta0, zeta, q, hessians, tolerance, fresh_hessians=not finest)
            except _StepFailed:
                failed = True
                if finest:
                    solved = _march(flow, rows, start, solved, tolerance)
        if progress is not None:
            progress(level + 1, len(grids))
    return ReferenceMotion(zeta=np.vstack([zeta0, solved.zeta]), q=np.vstack([q0, solved.q]),
                           cost=np.concatenate([value0, solved.values]), iterations=solved.iterations,
                           residual=solved.residual)


def _start_on(flow: _Flow, rows: np.ndarray, start: _Grid, solved: _Grid | None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A starting iterate on the steps rows[1:]: the coarser solution interpolated, else the start all along.

    The interpolation is cubic Hermite with the flow's own derivatives: zeta' = grad H and
    q' = dq/dX X' + dq/dzeta zeta'.

    Args:
        start: The fixed start (one step: zeta, q, gradient).
        solved: The finest grid solved so far, or None.

    Returns:
        zeta (K, Nr), q (K, nq) and Hessians (K, Nr, Nr) or None.
    """
    robot, times = flow.robot, flow.times[rows[1:]]
    if solved is None:
        zeta = np.broadcast_to(start.zeta[0], (len(rows) - 1, start.zeta.shape[1])).copy()
        try:
            q = robot.inverse_kinematics_path(flow.poses[rows[1:]], zeta, q_start=start.q[0], mode=flow.mode,
                                              times=times)
        except RedresError as error:
            raise _StepFailed(str(error)) from None
        return zeta, q, None
    known_times = flow.times[solved.rows]
    zetas, slopes = np.vstack([start.zeta, solved.zeta]), np.vstack([start.gradients, solved.gradients])
    zeta = _hermite(times, known_times, zetas, slopes)
    configurations = np.vstack([start.q, solved.q])
    if robot.model.nq == robot.model.nv:
        pose_maps, redundant_maps = robot.velocity_maps(configurations)
        velocity = pose_maps @ flow.rates[solved.rows][:, :, None] + redundant_maps @ slopes[:, :, None]
        q = _hermite(times, known_times, configurations, velocity[:, :, 0])
    else:
        q = configurations[np.searchsorted(solved.rows, rows[1:])]
    return zeta, q, _interpolate(times, known_times[1:], solved.hessians)


def _march(flow: _Flow, rows: np.ndarray, start: _Grid, solved: _Grid | None, tolerance: float) -> _Grid:
    """Solve a grid window after window, each from the end of the one before (halving a window that fails).

    Slower than one Newton over the whole grid, but it follows the flow where a coarser
    grid's solution is no guide (a step of the coarse grid jumped where the flow does not).

    Raises:
        RedresError: A single step has no solution (names its time).
    """
    count, zeta0, q0 = len(rows) - 1, start.zeta[0], start.q[0]
    zeta_all, q_all = np.empty((count, len(zeta0))), np.empty((count, len(q0)))
    values, gradients = np.empty(count), np.empty((count, len(zeta0)))
    hessians = np.empty((count, len(zeta0), len(zeta0)))
    guide = None if solved is None else _start_on(flow, rows, start, solved)[0]
    done, size, zeta_start, q_start = 0, _WINDOW, zeta0, q0
    iterations, residual = 0, 0.0
    while done < count:
        size = min(size, count - done)
        window = rows[done: done + size + 1]
        for guided in ((True, False) if guide is not None else (False,)):
            # the coarser solution, moved to start where this window starts; else zeta held still
            guess = (guide[done: done + size] - (guide[done - 1] if done else zeta0) + zeta_start if guided
                     else np.broadcast_to(zeta_start, (size, len(zeta0))).copy())
            try:
                q_guess = flow.robot.inverse_kinematics_path(flow.poses[window[1:]], guess, q_start=q_start,
                                                             mode=flow.mode, times=flow.times[window[1:]])
                part = _implicit_euler(flow, window, zeta_start, guess, q_guess, None, tolerance,
                                       fresh_hessians=False)
                break
            except RedresError as error:  # _StepFailed, or the start of the window out of reach
                failure = error
        else:
            if size == 1:
                raise _single_step_error(flow, window[1], zeta_start, q_start, failure) from None
            size //= 2
            continue
        chunk = slice(done, done + size)
        zeta_all[chunk], q_all[chunk], values[chunk] = part.zeta, part.q, part.values
        gradients[chunk], hessians[chunk] = part.gradients, part.hessians
        iterations, residual = iterations + part.iterations, max(residual, part.residual)
        done, zeta_start, q_start = done + size, part.zeta[-1], part.q[-1]
        size = min(2 * size, _WINDOW)
    return _Grid(rows, zeta_all, q_all, values, gradients, hessians, iterations, residual)
