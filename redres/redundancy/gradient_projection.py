r"""The reference motion of the redundant joints by gradient projection (eqs. 2 and 10).

The redundant joints zeta parameterise the self-motion of the closed chain at a fixed
pose, so the gradient projection of eq. 2 with :math:`\dot q_0 = \nabla H` reads, in
these coordinates, :math:`\dot\zeta = \nabla_\zeta H(\zeta; X(t))` (eq. 10): the
redundant joints climb H while the inverse kinematics keeps the end-effector on its
path.

The flow is stiff (with the paper's weights in SI, H1 alone has rates of 300-2000 1/s,
against the 1000 1/s at which an explicit 2 ms Euler step starts to overshoot), so it is
integrated by backward differentiation, stable on the whole negative real axis, where the
eigenvalues of the symmetric Hessian of H lie near a maximum. The parts, one module each:
:mod:`~redres.redundancy.flow` evaluates the inverse kinematics and H along the task in one
batched call, :mod:`~redres.redundancy.bdf` writes and solves the BDF equations of a time grid,
:mod:`~redres.redundancy.ascent` climbs H at one pose (the start's maximum, proximal steps); this
module chooses the grids and marches where they fail.

The grid is a subset of the task's sample times. It starts coarse (steps of 64, then 16
samples: 128 and 32 ms at 2 ms samples); each step's local error is estimated from the
distance between the solution and the polynomial extrapolation of the steps before
(Milne's device, as in variable-order BDF codes), and the steps above ``accuracy`` are
split until none is. The solution is then interpolated on the task's samples (cubic
Hermite, with :math:`\dot\zeta = \nabla H`); their configurations are closed by the
inverse kinematics when asked for. Where a coarse step cannot follow the flow (it jumps,
or has no solution), or a refined grid's one-sample steps are estimated far above the
accuracy (``_SUSPECT`` times), the task's own grid is marched window by window
(:func:`_march`: it guards against spurious roots of the BDF equations and takes a step
across which the flow jumps as a proximal step).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from functools import cached_property

import numpy as np

from ..costs.cost import Cost
from ..costs.point import KinematicPoints
from ..exceptions import ConfigError, PoseUnreachable, RedresError
from ..model.robot_model import RobotModel
from ..tasks import Task
from .ascent import climb, proximal_step
from .bdf import ORDER, bdf_orders, solve_bdf
from .flow import Flow, Grid, Maps, StepFailed, moved
from .interpolation import hermite, hermite_offsets, interpolate

_STRIDES = (64, 16)  # the first time grids, in task steps: each solution starts the next grid
_START_TOLERANCE = 1e-5  # [m or rad] residual left on a grid that only starts the next one
_ESTIMATE_TOLERANCE = 0.1  # ... and, relative to the accuracy, on one whose error estimates decide
_MOST_PIECES = 4  # a step of the grid is split in at most this many (step ratios stay <= 4)
_WINDOW = 64  # steps per window where the finest grid is marched window after window
_SUSPECT = 100.0  # a refined grid with a step's error estimate this many times the accuracy is marched


class ReferenceMotion:
    """Output of the gradient projection.

    Attributes:
        zeta: Redundant joint values at every task sample [m or rad], shape (n+1, redundancy).
        knots: The task samples of the integration grid, shape (K+1,), from 0 to n.
        q_knots: Closed configurations at the knots, shape (K+1, nq).
        cost: H at the knots, shape (K+1,).
        iterations: Newton iterations on the final grid.
        residual: Largest BDF residual left at the knots, max_k |R_k| [m or rad].
        error: Largest estimate of a step's local error [m or rad].
    """

    def __init__(self, flow: Flow, zeta: np.ndarray, knots: np.ndarray, q_knots: np.ndarray, slopes: np.ndarray,
                 cost: np.ndarray, iterations: int, residual: float, error: float, maps: Maps | None = None):
        self._flow, self._slopes, self._maps = flow, slopes, maps
        self.zeta, self.knots, self.q_knots, self.cost = zeta, knots, q_knots, cost
        self.iterations, self.residual, self.error = iterations, residual, error

    @cached_property
    def q(self) -> np.ndarray:
        """Closed configurations at every task sample, shape (n+1, nq) (inverse kinematics on first use)."""
        flow = self._flow
        if len(self.knots) == len(flow.times):
            return self.q_knots
        q = flow.robot.inverse_kinematics_path(flow.poses, self.zeta, q_start=self.q_knots[0], mode=flow.mode,
                                               times=flow.times, q_guess=self.configuration_guesses(self.zeta))
        q[self.knots] = self.q_knots
        return q

    def configuration_guesses(self, zeta: np.ndarray) -> np.ndarray:
        """Starts for the inverse kinematics at redundant values ``zeta`` (n+1, Nr) of every task sample.

        The knots' configurations, interpolated by cubic Hermite (q' = dq/dX X' + dq/dzeta zeta'),
        and moved by zeta - self.zeta along the self-motion to second order (:func:`moved`), with
        dq/dzeta and d^2 q/dzeta^2 interpolated linearly; off by O(|zeta - self.zeta|^3), the
        interpolation error and its product with zeta - self.zeta.
        """
        flow, knots = self._flow, self.knots
        maps = Maps.at(flow.robot, self.q_knots) if self._maps is None else self._maps
        if len(knots) == len(flow.times):
            base = self.q_knots
        else:
            base = _hermite_configurations(flow, flow.times, knots, self.q_knots, self._slopes, maps)
            maps = maps.interpolated(flow.times, flow.times[knots])
        return moved(flow.robot, base, np.asarray(zeta) - self.zeta, maps)


def gradient_projection(robot: RobotModel, cost: Cost, task: Task, zeta_start: np.ndarray | None = None,
                        maximize_start: bool = True, tolerance: float = 1e-9, accuracy: float = 1e-6,
                        progress: Callable[[int, int], None] | None = None) -> ReferenceMotion:
    """Integrate zeta' = grad H along the task (BDF on a grid refined to ``accuracy``).

    Args:
        robot: The robot; its task coordinates must match the task's.
        cost: H (e.g. :func:`redres.costs.build_cost`).
        task: The end-effector trajectory.
        zeta_start: Start of the redundant joints (default: their home values).
        maximize_start: First climb to a local maximum of H at the first pose (default).
        tolerance: Largest BDF residual left per step [m or rad].
        accuracy: Largest estimated local error per step of the integration grid [m or rad];
            the task's own grid is the finest (its estimates are in ``error`` of the result).
        progress: Called with (grids solved, grids expected) as the time grids are solved.

    Raises:
        ConfigError: The task's coordinates are not the robot's, or a bad tolerance.
        PoseUnreachable: A pose is out of reach (names the time).
        RedresError: The flow leaves the admissible set of H or the reach (names the time).
    """
    task = task.in_order(robot.task_coordinates)
    robot.check_task_coordinates(task.coordinates, task.name)
    for name, value in (("tolerance", tolerance), ("accuracy", accuracy)):
        if not value > 0 or not np.isfinite(value):
            raise ConfigError(f"{name} must be finite and > 0, got {value}")
    mode = robot.home_mode
    flow = Flow(robot, cost, task.poses, task.time, mode)
    zeta0 = robot.redundant(robot.q_home) if zeta_start is None else np.asarray(zeta_start, dtype=float)
    try:
        q0 = robot.inverse_kinematics(task.poses[0], zeta0, q_guess=robot.q_home, mode=mode)
    except PoseUnreachable as error:
        raise PoseUnreachable(f"{error} at t = {task.time[0]:.4f} s", pose=task.poses[0], time=task.time[0]) \
            from None
    if maximize_start:
        zeta0, q0, value0, gradient0, maps0 = climb(Flow(robot, cost, task.poses[:1], task.time[:1], mode),
                                                     zeta0, q0)
    else:
        value0, gradient0 = cost.evaluate(KinematicPoints(robot, q0))
        maps0 = None
    start = Grid(np.zeros(1, dtype=int), zeta0[None], q0[None], value0, gradient0, np.zeros((1, 0, 0)), 0, 0.0,
                  np.zeros(1), Maps.at(robot, q0[None]) if maps0 is None else maps0)
    n = task.stages
    strides = [stride for stride in _STRIDES if stride < n] or [n]
    solved: Grid | None = None
    for level in itertools.count(1):
        if strides:
            stride = strides.pop(0)
            rows = np.unique(np.append(np.arange(stride, n + 1, stride), n))
        # a grid that only starts the next is solved loosely; one whose error estimates decide, to
        # well below the accuracy; the last, to the tolerance (below)
        loose = max(tolerance, _START_TOLERANCE if strides else _ESTIMATE_TOLERANCE * accuracy)
        try:
            zeta, q, hessians = _start_on(flow, rows, start, solved)
            grid = solve_bdf(flow, np.append(0, rows), zeta0[None], zeta, q, hessians, loose,
                             fresh_hessians=bool(strides))  # a finer grid follows: fresh Hessians start it
        except StepFailed:
            rows = np.arange(1, n + 1)
            grid = _march(flow, np.arange(n + 1), start, solved, tolerance, accuracy)
            strides = []
        solved = grid
        lengths = np.diff(np.append(0, rows))
        coarse = (grid.errors > accuracy) & (lengths > 1)  # steps to split
        if progress is not None:
            progress(level, level + len(strides) + int(coarse.any() and not strides))
        if strides:
            continue
        if not coarse.any():
            break
        rows = _split(rows, lengths, coarse, grid.errors / accuracy)
    if len(rows) < n and (grid.errors > _SUSPECT * accuracy).any():
        # one-sample steps far above the accuracy: the flow jumps there, or the coarse grids led to a
        # spurious root of the BDF equations; the march tells them apart (a merely fast flow, a few
        # times the accuracy at the task's step, is left as it is)
        rows = np.arange(1, n + 1)
        grid = _march(flow, np.append(0, rows), start, grid, tolerance, accuracy)
    if grid.residual > tolerance:
        grid = solve_bdf(flow, np.append(0, rows), zeta0[None], grid.zeta, grid.q, grid.hessians,
                         tolerance, fresh_hessians=False, evaluated=(grid.values, grid.gradients))
    knots, zetas, configurations, slopes = _with_start(start, grid)
    zeta = zetas if len(knots) == n + 1 else hermite(task.time, task.time[knots], zetas, slopes)
    return ReferenceMotion(flow, zeta, knots, configurations, slopes, np.concatenate([value0, grid.values]),
                           grid.iterations, grid.residual, float(grid.errors.max()),
                           Maps.stacked([start.maps, grid.maps]))


def _split(rows: np.ndarray, lengths: np.ndarray, coarse: np.ndarray, excess: np.ndarray) -> np.ndarray:
    """The grid ``rows`` with each ``coarse`` step split in the pieces that bring its error (``excess``
    times the accuracy, of order p + 1 in the step) below the accuracy: 2 to _MOST_PIECES of them."""
    orders = bdf_orders(len(rows), 1)
    pieces = np.ceil(1.2 * excess[coarse] ** (1.0 / (orders[coarse] + 1)))
    pieces = np.minimum(np.clip(pieces, 2, _MOST_PIECES), lengths[coarse]).astype(int)
    ends, sizes = rows[coarse], lengths[coarse]
    inner = [end - size + np.round(size * np.arange(1, count) / count).astype(int)
             for end, size, count in zip(ends, sizes, pieces)]
    return np.union1d(rows, np.concatenate(inner))


def _with_start(start: Grid, solved: Grid) -> tuple[np.ndarray, ...]:
    """Rows, zeta, q and gradients of a solved grid with its start prepended."""
    return (np.concatenate([start.rows, solved.rows]), np.vstack([start.zeta, solved.zeta]),
            np.vstack([start.q, solved.q]), np.vstack([start.gradients, solved.gradients]))


def _hermite_configurations(flow: Flow, times: np.ndarray, rows: np.ndarray, q: np.ndarray,
                            gradients: np.ndarray, maps: Maps | None = None) -> np.ndarray:
    """Configurations at ``times`` by cubic Hermite interpolation between the solved ``rows``, with
    q' = dq/dX X' + dq/dzeta zeta' (zeta' = grad H; the ``maps`` at q if known), in the tangent
    space of the configuration before each time."""
    robot = flow.robot
    pose_maps, redundant_maps = robot.velocity_maps(q) if maps is None else maps[:2]
    velocity = pose_maps @ flow.rates[rows][:, :, None] + redundant_maps @ gradients[:, :, None]
    index, offsets = hermite_offsets(times, flow.times[rows], robot.difference(q[:-1], q[1:]), velocity[:, :, 0])
    return robot.integrate(q[index], offsets)


def _start_on(flow: Flow, rows: np.ndarray, start: Grid, solved: Grid | None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A starting iterate on the steps ``rows``: a coarser solution interpolated, else zeta of the start
    all along (q moved from the start's along the task to first order).

    The interpolation is cubic Hermite with the flow's own derivatives: zeta' = grad H and
    q' = dq/dX X' + dq/dzeta zeta'.

    Args:
        start: The fixed start (one step: zeta, q, gradient).
        solved: The finest grid solved so far, or None.

    Returns:
        zeta (K, Nr), q (K, nq) and Hessians (K, Nr, Nr) or None.
    """
    times = flow.times[rows]
    if solved is None:  # q from the start's, moved by dq/dX (X - X_0)
        zeta = np.broadcast_to(start.zeta[0], (len(rows), start.zeta.shape[1])).copy()
        pose_map = flow.robot.velocity_maps(start.q[0])[0]
        guess = flow.robot.integrate(np.broadcast_to(start.q[0], (len(rows), start.q.shape[1])),
                                     (flow.poses[rows] - flow.poses[0]) @ pose_map.T)
        try:
            q = flow.robot.inverse_kinematics_path(flow.poses[rows], zeta, q_start=start.q[0], mode=flow.mode,
                                                   times=times, q_guess=guess)
        except RedresError as error:
            raise StepFailed(str(error)) from None
        return zeta, q, None
    known, zetas, configurations, slopes = _with_start(start, solved)
    zeta = hermite(times, flow.times[known], zetas, slopes)
    q = _hermite_configurations(flow, times, known, configurations, slopes, Maps.stacked([start.maps, solved.maps]))
    return zeta, q, interpolate(times, flow.times[solved.rows], solved.hessians)


def _march(flow: Flow, rows: np.ndarray, start: Grid, solved: Grid | None, tolerance: float,
           accuracy: float) -> Grid:
    """Solve a grid window after window, each after the steps before (halving a window that fails).

    Slower than one Newton over the whole grid, but it follows the flow where a coarser
    grid's solution is no guide (a step of the coarse grid jumped where the flow does not).
    A window starts from the coarser solution if there is one; where that solution's error
    estimates exceed ``accuracy`` it may be a spurious root of the BDF equations that the
    coarse solution led to (their steps are implicit equations with several roots where H is
    not concave), so the window is solved again from zeta held still, and that solution is
    kept. A single step that has no solution from either start (the flow jumps within it,
    e.g. where a local maximum of H vanishes) is taken as a proximal step
    (:func:`proximal_step`), and the BDF restarts at order 1 after it.

    Args:
        rows: The grid, from the start's row 0.

    Raises:
        RedresError: A single step has no solution (names its time).
    """
    count, nr = len(rows) - 1, start.zeta.shape[1]
    zeta_all = np.vstack([start.zeta, np.empty((count, nr))])
    q_all = np.vstack([start.q, np.empty((count, start.q.shape[1]))])
    values, gradients = np.empty(count), np.empty((count, nr))
    hessians, errors = np.empty((count, nr, nr)), np.empty(count)
    guide = None if solved is None else _start_on(flow, rows[1:], start, solved)[0]
    done, size, first = 0, _WINDOW, 0  # first: the first step of the BDF history
    iterations, residual = 0, 0.0
    maps: list[Maps | None] = []  # per window, in order
    while done < count:
        size = min(size, count - done)
        known = min(ORDER, done + 1 - first)  # the BDF history: the steps before the window
        window = rows[done + 1 - known: done + size + 1]
        zeta_start, q_start = zeta_all[done], q_all[done]
        part: Grid | None = None
        for guided in ((True, False) if guide is not None else (False,)):
            # the coarser solution, moved to start where this window starts; else zeta held still
            guess = (guide[done: done + size] - (guide[done - 1] if done else start.zeta[0]) + zeta_start
                     if guided and guide is not None else np.broadcast_to(zeta_start, (size, nr)).copy())
            try:
                q_guess = flow.robot.inverse_kinematics_path(flow.poses[window[known:]], guess, q_start=q_start,
                                                             mode=flow.mode, times=flow.times[window[known:]])
                candidate = solve_bdf(flow, window, zeta_all[done + 1 - known: done + 1], guess, q_guess, None,
                                       tolerance, fresh_hessians=False)
            except RedresError as error:  # StepFailed, or the start of the window out of reach
                failure = error
                continue
            if not guided or candidate.errors.max() <= accuracy:
                part = candidate
                break
        if part is None and size > 1:
            size //= 2
            continue
        if part is None:
            part = proximal_step(flow, window, zeta_all[done + 1 - known: done + 1], q_start, tolerance, failure)
            first = done + 1
        chunk = slice(done, done + size)
        maps.append(part.maps)
        zeta_all[1 + done: 1 + done + size], q_all[1 + done: 1 + done + size] = part.zeta, part.q
        values[chunk], gradients[chunk], hessians[chunk], errors[chunk] = (part.values, part.gradients,
                                                                         part.hessians, part.errors)
        iterations, residual = iterations + part.iterations, max(residual, part.residual)
        done += size
        size = min(2 * size, _WINDOW)
    return Grid(rows[1:], zeta_all[1:], q_all[1:], values, gradients, hessians, iterations, residual, errors,
                 Maps.stacked(maps))
