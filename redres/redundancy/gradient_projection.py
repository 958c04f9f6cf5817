r"""The reference motion of the redundant joints by gradient projection (eqs. 2 and 10).

The redundant joints zeta parameterise the self-motion of the closed chain at a fixed
pose, so the gradient projection of eq. 2 with :math:`\dot q_0 = \nabla H` reads, in
these coordinates, :math:`\dot\zeta = \nabla_\zeta H(\zeta; X(t))` (eq. 10): the
redundant joints climb H while the inverse kinematics keeps the end-effector on its
path.

The flow is stiff (with the paper's weights in SI, H1 alone has rates of 300-2000 1/s,
against the 1000 1/s at which an explicit 2 ms Euler step starts to overshoot), so it is
integrated by backward differentiation (BDF, order up to 4, lower on the first steps):
on a grid of times t_k,

.. math:: R_k = \zeta_k + \sum_{j \ge 1} a_{kj} \zeta_{k-j} - h_k \nabla H(\zeta_k; X_k) = 0,

with the coefficients of the interpolating polynomial's derivative (so :math:`h_k = 1/w_{k0}`;
for order 1, implicit Euler). BDF is stable on the whole negative real axis, where the
eigenvalues of the symmetric Hessian of H lie near a maximum. All equations of a grid are
solved together, by Newton's method on the whole trajectory: the Jacobian is block
lower-banded, :math:`I - h_k G_k` on the diagonal (G: the Hessian of H in zeta, by finite
differences of the exact gradient) and :math:`a_{kj} I` below, one banded LAPACK solve per
iteration; every evaluation (inverse kinematics, H, its gradient) is one batched call over
all steps, its inverse kinematics started from the last iterate's configurations moved to
second order along the self-motion (:func:`_moved`). Between finite-difference refreshes
(where an iteration stops contracting), each step's Hessian follows the iterates by a
symmetric secant (Powell-symmetric-Broyden) update.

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

import functools
import itertools
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np
import scipy.linalg

from ..costs.cost import Cost
from ..costs.point import KinematicPoints
from ..exceptions import ConfigError, PoseUnreachable, RedresError
from ..model.robot_model import RobotModel
from ..tasks import Task

_STRIDES = (64, 16)  # the first time grids, in task steps: each solution starts the next grid
_ORDER = 4  # the largest BDF order
_START_TOLERANCE = 1e-5  # [m or rad] residual left on a grid that only starts the next one
_ESTIMATE_TOLERANCE = 0.1  # ... and, relative to the accuracy, on one whose error estimates decide
_MOST_PIECES = 4  # a step of the grid is split in at most this many (step ratios stay <= 4)
_WINDOW = 64  # steps per window where the finest grid is marched window after window
_SUSPECT = 100.0  # a refined grid with a step's error estimate this many times the accuracy is marched
_HESSIAN_STEP = 1e-6  # [m or rad] finite-difference step of the Hessian
_ITERATIONS = 40  # Newton iterations per grid before giving up
_STALLED = 4  # ... or after this many iterations in a row that barely reduce the residual
_SMALLEST_STEP = 0.05  # the line search's last fraction of a Newton step
_ROUND_OFF_STEP = 1e-10  # [m or rad] steps of the maximisation this small are at H's round-off floor
_ROUND_OFF_GAIN = 1e-12  # ... and so are steps that promise a relative gain of H this small
_CONTRACTION = 0.3  # an iteration that shrinks the residual less than this refreshes the Hessians


class _StepFailed(RedresError):
    """No BDF solution was found on a grid (from the given start)."""


class _Maps(NamedTuple):
    """The inverse kinematics' derivatives at K closed configurations."""

    pose: np.ndarray
    """dq/dX, shape (K, nv, m)."""
    redundant: np.ndarray
    """V = dq/dzeta at fixed pose, shape (K, nv, Nr)."""
    curvature: np.ndarray
    """W = d^2 q/dzeta_i dzeta_j at fixed pose, shape (K, nv, Nr, Nr)."""

    @staticmethod
    def at(robot: RobotModel, q: np.ndarray) -> _Maps:
        """The maps at closed configurations ``q`` (K, nq)."""
        pose, redundant = robot.velocity_maps(q)
        return _Maps(pose, redundant, robot.redundancy_derivatives(q, curvatures=True).curvatures)

    @staticmethod
    def stacked(parts: list[_Maps | None]) -> _Maps | None:
        """The maps of consecutive sets of configurations, None if one is unknown."""
        if any(part is None for part in parts):
            return None
        return _Maps(*(np.concatenate(columns) for columns in zip(*parts)))

    def interpolated(self, times: np.ndarray, known: np.ndarray) -> _Maps:
        """The maps, known at ``known`` times, linearly interpolated at ``times``."""
        return _Maps(*(_interpolate(times, known, part) for part in self))


@dataclass
class _Grid:
    """The BDF solution on the steps ``rows`` of a time grid (after its fixed history)."""

    rows: np.ndarray
    zeta: np.ndarray
    q: np.ndarray
    values: np.ndarray
    gradients: np.ndarray
    hessians: np.ndarray
    iterations: int
    residual: float
    errors: np.ndarray
    """Local error estimate of each step [m or rad], shape (K,)."""
    maps: _Maps | None = None
    """The inverse kinematics' derivatives at the steps' configurations, if known."""


class _Evaluation(NamedTuple):
    """Inverse kinematics and H at K redundant values (see :meth:`_Flow.solve`)."""

    q: np.ndarray
    """Closed configurations (K, nq)."""
    reached: np.ndarray
    """Whether each pose was reached with H finite (K,)."""
    values: np.ndarray
    """H (K,); -inf where not reached."""
    gradients: np.ndarray
    """grad H (K, Nr)."""
    hessians: np.ndarray | None
    """Hessians of H (K, Nr, Nr) if asked for (None if not, or where a step is singular)."""
    maps: _Maps | None
    """The inverse kinematics' derivatives at q, where all K were reached, else None."""


class _Flow:
    """H and its gradient along a set of task poses, evaluated at all of them at once."""

    def __init__(self, robot: RobotModel, cost: Cost, poses: np.ndarray, times: np.ndarray,
                 mode: tuple[int, ...]):
        self.robot, self.cost, self.poses, self.times, self.mode = robot, cost, poses, times, mode
        self.rates = np.gradient(poses, times, axis=0) if len(times) > 1 else np.zeros_like(poses)
        """Task velocities [m/s, rad/s], shape like ``poses``."""

    def solve(self, zeta: np.ndarray, q_guess: np.ndarray, rows: np.ndarray | None = None,
              with_hessians: bool = False) -> _Evaluation:
        """Inverse kinematics and H at redundant values ``zeta`` (K, Nr) of the poses ``rows``.

        Args:
            q_guess: Starts of the inverse kinematics (K, nq), e.g. from :func:`_moved`.
            with_hessians: Also the Hessians, in the same batched cost evaluation.
        """
        rows = np.arange(len(self.poses)) if rows is None else rows
        q, reached = self.robot.solve_inverse_kinematics(self.poses[rows], zeta, q_guess, self.mode)
        values = np.full(len(rows), -np.inf)
        gradients = np.zeros_like(zeta)
        hessians = np.zeros(zeta.shape + zeta.shape[1:]) if with_hessians else None
        maps = None
        if reached.any():
            points = q[reached]
            count = len(points)
            try:
                stacked = np.vstack([points, self._shifted(points)]) if with_hessians else points
                at = KinematicPoints(self.robot, stacked, curved=count)
                all_values, all_gradients = self.cost.evaluate(at)
                values[reached], gradients[reached] = all_values[:count], all_gradients[:count]
                if with_hessians:
                    hessians[reached] = self._differences(all_gradients[:count], all_gradients[count:])
                if reached.all():
                    pose_maps, redundant_maps = self.robot.velocity_maps(stacked)  # as the cost's: cached
                    maps = _Maps(pose_maps[:count], redundant_maps[:count], at.curvatures)
            except np.linalg.LinAlgError:  # a step exactly at a singularity: find it, one step at a time
                hessians = None
                for k in np.flatnonzero(reached):
                    try:
                        value, gradient = self.cost.evaluate(KinematicPoints(self.robot, q[k]))
                        values[k], gradients[k] = value[0], gradient[0]
                    except np.linalg.LinAlgError:
                        continue
        return _Evaluation(q, reached & np.isfinite(values), values, gradients, hessians, maps)

    def hessians(self, q: np.ndarray, gradients: np.ndarray) -> np.ndarray:
        """Hessians of H in zeta (K, Nr, Nr), by forward differences of the exact gradient."""
        _, shifted_gradients = self.cost.evaluate(KinematicPoints(self.robot, self._shifted(q)))
        return self._differences(gradients, shifted_gradients)

    def _shifted(self, q: np.ndarray) -> np.ndarray:
        """The configurations at zeta + eps e_j, q + eps dq/dzeta_j (closed to O(eps^2)), (K * Nr, nq)."""
        tangents = self.robot.velocity_maps(q)[1]  # (K, nv, Nr)
        count, nr = len(q), tangents.shape[2]
        return self.robot.integrate(np.repeat(q, nr, axis=0),
                                    _HESSIAN_STEP * np.swapaxes(tangents, 1, 2).reshape(count * nr, -1))

    @staticmethod
    def _differences(gradients: np.ndarray, shifted_gradients: np.ndarray) -> np.ndarray:
        """Symmetrised forward-difference Hessians from the gradients at q and at :meth:`_shifted`."""
        count, nr = gradients.shape
        hessians = (shifted_gradients.reshape(count, nr, nr) - gradients[:, None, :]) / _HESSIAN_STEP
        return 0.5 * (hessians + np.swapaxes(hessians, 1, 2))

    def fail(self, rows: np.ndarray, reached: np.ndarray, zeta: np.ndarray) -> _StepFailed:
        """The error for the first step not reached (unreachable pose or H = -inf)."""
        first = int(np.flatnonzero(~reached)[0])
        time = float(self.times[rows[first]])
        return _StepFailed(
            f"gradient projection left the admissible set of the cost or the reach at t = {time:.4f} s "
            f"(zeta = {np.array2string(zeta[first], precision=4)}); lower the weights")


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

    def __init__(self, flow: _Flow, zeta: np.ndarray, knots: np.ndarray, q_knots: np.ndarray, slopes: np.ndarray,
                 cost: np.ndarray, iterations: int, residual: float, error: float, maps: _Maps | None = None):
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
        and moved by zeta - self.zeta along the self-motion to second order (:func:`_moved`), with
        dq/dzeta and d^2 q/dzeta^2 interpolated linearly; off by O(|zeta - self.zeta|^3), the
        interpolation error and its product with zeta - self.zeta.
        """
        flow, knots = self._flow, self.knots
        maps = _Maps.at(flow.robot, self.q_knots) if self._maps is None else self._maps
        if len(knots) == len(flow.times):
            base = self.q_knots
        else:
            base = _hermite_configurations(flow, flow.times, knots, self.q_knots, self._slopes, maps)
            maps = maps.interpolated(flow.times, flow.times[knots])
        return _moved(flow.robot, base, np.asarray(zeta) - self.zeta, maps)


def _lagrange_weights(nodes: np.ndarray, at: np.ndarray, derivative: bool, sizes: np.ndarray) -> np.ndarray:
    """Weights w (K, P) with p(at_k) = sum_j w_kj y_kj, or p'(at_k) if ``derivative``, where p is the
    polynomial through the first ``sizes[k]`` points (nodes_kj, y_kj) of row k (w_kj = 0 beyond)."""
    size = nodes.shape[1]
    valid = np.arange(size) < sizes[:, None]  # (K, P)
    others = valid[:, None, :] & ~np.eye(size, dtype=bool)  # [k, j, m]: m != j, m a node of row k
    denominators = np.where(others, nodes[:, :, None] - nodes[:, None, :], 1.0).prod(axis=2)
    gaps = at[:, None] - nodes
    if derivative:
        # d/dt prod_{m != j} (t - t_m) = sum_{l != j} prod_{m != j, l} (t - t_m)
        kept = others[:, :, None, :] & ~np.eye(size, dtype=bool)[None, None]  # [k, j, l, m]: m != j, l
        products = np.where(kept, gaps[:, None, None, :], 1.0).prod(axis=3)
        numerators = np.where(others, products, 0.0).sum(axis=2)
    else:
        numerators = np.where(others, gaps[:, None, :], 1.0).prod(axis=2)
    return np.where(valid, numerators / np.where(valid, denominators, 1.0), 0.0)


def _orders(count: int, history: int) -> np.ndarray:
    """BDF order of each unknown step: ``_ORDER``, lower on the first steps of the task."""
    return np.minimum(_ORDER, history + np.arange(count))


def _bdf_coefficients(times: np.ndarray, history: int) -> tuple[np.ndarray, np.ndarray]:
    """BDF coefficients on the grid ``times`` whose first ``history`` steps are known.

    Returns:
        a (K, _ORDER + 1) with a[:, 0] = 1 (a[k, j]: factor of zeta_{k-j}, zero beyond the
        step's order) and the steps h_k = 1 / w_k0 [s] (K,), for the K unknown steps.
    """
    at = history + np.arange(len(times) - history)
    orders = _orders(len(at), history)
    nodes = times[np.maximum(at[:, None] - np.arange(_ORDER + 1), 0)]
    weights = _lagrange_weights(nodes, times[at], True, orders + 1)
    steps = 1.0 / weights[:, 0]
    return weights * steps[:, None], steps


def _error_estimates(times: np.ndarray, zeta: np.ndarray, history: int) -> np.ndarray:
    """Local error estimates |zeta_k - P_k(t_k)| / (p + 1) of the unknown steps [m or rad], (K,).

    P_k extrapolates the p + 1 steps before k (p: the step's order, lower where fewer precede).
    """
    at = history + np.arange(len(times) - history)
    orders = np.minimum(_orders(len(at), history), at - 1)
    before = np.maximum(at[:, None] - 1 - np.arange(_ORDER + 1), 0)
    weights = _lagrange_weights(times[before], times[at], False, orders + 1)
    predicted = np.einsum("kj,kjr->kr", weights, zeta[before])
    return np.where(orders >= 0, np.abs(zeta[at] - predicted).max(axis=1) / (orders + 1), 0.0)


def _newton_update(hessians: np.ndarray, steps: np.ndarray, coefficients: np.ndarray,
                   residual: np.ndarray) -> np.ndarray | None:
    """The Newton update of the BDF equations, or None where the matrix is singular."""
    try:
        update = _newton_matrix_solve(hessians, steps, coefficients, residual)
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


def _newton_matrix_solve(hessians: np.ndarray, steps: np.ndarray, coefficients: np.ndarray,
                         residual: np.ndarray) -> np.ndarray:
    """Solve the BDF Newton system (block lower-banded) for the update, (K, Nr).

    Row k: (I - h_k G_k) d_k + sum_{j>=1} a_kj d_{k-j} = -R_k (d of known steps: 0); one
    banded LU solve (LAPACK dgbsv).

    Raises:
        numpy.linalg.LinAlgError: The matrix is singular.
    """
    count, nr = residual.shape
    depth = max(int(np.flatnonzero(coefficients.any(axis=0)).max()), 1)
    lower, upper = depth * nr, nr - 1
    diagonal_rows, columns = _diagonal_places(count, nr, lower + upper)
    banded = np.zeros((2 * lower + upper + 1, count * nr), order="F")  # dgbsv's layout: lower spare rows on top
    banded[diagonal_rows, columns] = (np.eye(nr) - steps[:, None, None] * hessians).reshape(-1)
    for j in range(1, min(depth, count - 1) + 1):  # a_kj I, j blocks below the diagonal
        banded[lower + upper + j * nr, : (count - j) * nr] = np.repeat(coefficients[j:, j], nr)
    _, _, update, info = scipy.linalg.lapack.dgbsv(lower, upper, banded, -residual.reshape(-1),
                                                   overwrite_ab=True, overwrite_b=True)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular BDF Newton matrix (dgbsv info {info})")
    return update.reshape(count, nr)


@functools.lru_cache(maxsize=32)
def _diagonal_places(count: int, nr: int, offset: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns, in a LAPACK band with ``offset`` = kl + ku, of the entries (k, a, b) of
    ``count`` diagonal blocks of size ``nr`` (flattened in that order)."""
    a, b = np.meshgrid(np.arange(nr), np.arange(nr), indexing="ij")
    rows = np.broadcast_to(offset + a - b, (count, nr, nr)).reshape(-1)
    columns = (np.arange(count)[:, None, None] * nr + b).reshape(-1)
    return rows, columns


def _moved(robot: RobotModel, q: np.ndarray, delta: np.ndarray, maps: _Maps | None = None) -> np.ndarray:
    """Closed configurations ``q`` (K, nq) moved by ``delta`` (K, Nr) along the self-motion at fixed pose:
    q + V delta + W[delta, delta] / 2 with the ``maps`` at q (off by O(|delta|^3)), else
    q + V delta (O(|delta|^2))."""
    if maps is None:
        step = np.einsum("kvj,kj->kv", robot.velocity_maps(q)[1], delta)
    else:
        step = np.einsum("kvj,kj->kv", maps.redundant + 0.5 * np.einsum("kvij,kj->kvi", maps.curvature, delta), delta)
    return robot.integrate(q, step)


def _solve_bdf(flow: _Flow, rows: np.ndarray, history: np.ndarray, zeta: np.ndarray, q: np.ndarray,
               hessians: np.ndarray | None, tolerance: float, fresh_hessians: bool,
               evaluated: tuple[np.ndarray, np.ndarray] | None = None) -> _Grid:
    """Solve the BDF equations on the poses ``rows`` by Newton; the first ``len(history)`` are known.

    Args:
        history: zeta at the known first rows, shape (m, Nr), m >= 1.
        zeta, q: Starting iterate of the unknown steps, shapes (K, Nr), (K, nq).
        hessians: Hessians to start the iterations with (K, Nr, Nr), or None.
        fresh_hessians: Return Hessians evaluated at the solution (to start a finer grid).
        evaluated: H (K,) and grad H (K, Nr) at the starting iterate when known (q closed there).

    Raises:
        _StepFailed: No convergence, or a step out of reach or of H's admissible set.
    """
    known = len(history)
    times = flow.times[rows]
    coefficients, steps = _bdf_coefficients(times, known)
    unknown = rows[known:]
    count = len(unknown)
    index = np.maximum(known + np.arange(count)[:, None] - np.arange(_ORDER + 1), 0)
    maps = None
    if evaluated is None:
        at = flow.solve(zeta, q, unknown)
        if not at.reached.all():
            raise flow.fail(unknown, at.reached, zeta)
        q, values, gradients, maps = at.q, at.values, at.gradients, at.maps
    else:
        values, gradients = evaluated

    def residual_of(z: np.ndarray, g: np.ndarray) -> np.ndarray:
        return np.einsum("kj,kjr->kr", coefficients, np.vstack([history, z])[index]) - steps[:, None] * g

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
        update = _newton_update(hessians, steps, coefficients, residual)
        if update is None:
            raise _StepFailed(f"the BDF Newton matrix is singular on the grid of {count} steps")
        return update

    while norm > tolerance:
        if iterations == _ITERATIONS or stalled == _STALLED:
            worst = int(np.abs(residual).max(axis=1).argmax())
            raise _StepFailed(
                f"gradient projection found no BDF step at t = {flow.times[unknown[worst]]:.4f} s "
                f"(zeta = {np.array2string(zeta[worst], precision=4)}, residual {norm:.3g} after {iterations} "
                f"iterations on a grid of {count} steps): the flow runs into the border of the cost's "
                "admissible set or of the reach; lower the weights")
        update = _newton_update(hessians, steps, coefficients, residual)
        if update is None:  # singular with the reused Hessians
            update = refreshed_update()
        fraction = 1.0
        while True:
            trial = zeta + fraction * update
            at = flow.solve(trial, _moved(flow.robot, q, fraction * update, maps), unknown)
            reached, gradients_trial = at.reached, at.gradients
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
        zeta, q, values, gradients, maps = trial, at.q, at.values, gradients_trial, at.maps
        residual, norm = residual_of(zeta, gradients), trial_norm
        if contraction > _CONTRACTION and norm > tolerance:
            hessians, fresh = flow.hessians(q, gradients), True
        else:
            fresh = False
    if fresh_hessians and not fresh:
        hessians = flow.hessians(q, gradients)
    errors = _error_estimates(times, np.vstack([history, zeta]), known)
    return _Grid(unknown, zeta, q, values, gradients, hessians, iterations, float(norm), errors, maps)


def maximize_at_pose(robot: RobotModel, cost: Cost, pose: np.ndarray, zeta: np.ndarray, q_guess: np.ndarray,
                     mode: tuple[int, ...], tolerance: float = 1e-10,
                     iterations: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """A local maximum of H over the redundant joints at a fixed pose.

    Damped Newton (Levenberg-Marquardt) on the exact gradient with finite-difference
    Hessians, each step accepted only if H does not decrease, inside the redundant joints'
    limits; it stops at ``tolerance`` on the gradient, or at H's round-off: a step below
    1e-10 (m or rad), or a refused step that promised a relative gain below 1e-12.

    Returns:
        The redundant values and the configuration there.

    Raises:
        RedresError: The start is not admissible (H = -inf).
    """
    flow = _Flow(robot, cost, np.asarray(pose, dtype=float)[None], np.zeros(1), mode)
    return _climb(flow, np.asarray(zeta, dtype=float), np.asarray(q_guess, dtype=float), tolerance, iterations)[:2]


def _climb(flow: _Flow, zeta: np.ndarray, q_guess: np.ndarray, tolerance: float = 1e-10,
           iterations: int = 200, anchor: tuple[np.ndarray, float] | None = None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, _Maps | None]:
    """:func:`maximize_at_pose` on the one pose of ``flow``; also returns H (1,), grad H (1, Nr) and
    the inverse kinematics' maps there.

    With an ``anchor`` (centre c (Nr,), step h [s]) it maximises H(zeta) - |zeta - c|^2 / (2 h)
    instead, whose stationary points are the roots of the one-step BDF equation
    zeta - c - h grad H(zeta) = 0 (c: minus the history terms): a step of the flow as a
    proximal step, which picks the root that the ascent from ``zeta`` reaches where the
    equation has several; ``tolerance`` then bounds that residual."""
    robot = flow.robot
    zeta = zeta[None]
    q, reached, value, gradient, hessian, maps = flow.solve(zeta, q_guess[None], with_hessians=True)
    if not reached[0]:
        raise RedresError(f"the cost is -inf or the pose out of reach at the start zeta = {zeta[0]}")
    centre, step_size = (zeta[0], np.inf) if anchor is None else anchor
    if anchor is not None:
        tolerance /= step_size

    def objective(z: np.ndarray, h_value: np.ndarray, h_gradient: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        offset = z - centre
        return h_value - 0.5 * (offset**2).sum(1) / step_size, h_gradient - offset / step_size

    span = robot.upper[robot.redundant_q] - robot.lower[robot.redundant_q]
    lower, upper = robot.lower[robot.redundant_q] + 1e-6 * span, robot.upper[robot.redundant_q] - 1e-6 * span
    damping = 1.0
    for _ in range(iterations):
        f_value, f_gradient = objective(zeta, value, gradient)
        if np.abs(f_gradient).max() <= tolerance:
            break
        hessian = (flow.hessians(q, gradient) if hessian is None else hessian)[0] - np.eye(zeta.shape[1]) / step_size
        scale = max(np.abs(np.linalg.eigvalsh(hessian)).max(), 1e-12)
        improved = False
        while damping < 1e12:
            shift = max(np.linalg.eigvalsh(hessian).max(), 0.0) + damping * scale
            step = np.linalg.solve(shift * np.eye(len(hessian)) - hessian, f_gradient[0])
            if np.abs(step).max() <= _ROUND_OFF_STEP:
                break
            trial = np.clip(zeta + step, lower, upper)
            at = flow.solve(trial, _moved(robot, q, trial - zeta, maps), with_hessians=True)
            if at.reached[0] and objective(trial, at.values, at.gradients)[0][0] >= f_value[0]:
                improved = True
                break
            if f_gradient[0] @ step <= _ROUND_OFF_GAIN * abs(f_value[0]):  # the gain is below H's round-off
                break
            damping *= 10.0
        if not improved:
            break
        zeta, q, value, gradient, hessian, maps = trial, at.q, at.values, at.gradients, at.hessians, at.maps
        damping = max(damping / 100.0, 1e-12)
    return zeta[0], q[0], value, gradient, maps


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
    index = np.clip(np.searchsorted(known, times, side="right") - 1, 0, max(len(known) - 2, 0))
    after = np.minimum(index + 1, len(known) - 1)
    span = np.where(after > index, known[after] - known[index], 1.0)
    weight = np.clip((times - known[index]) / span, 0.0, 1.0).reshape((-1,) + (1,) * (values.ndim - 1))
    return (1.0 - weight) * values[index] + weight * values[after]


def _hermite_offsets(times: np.ndarray, known: np.ndarray, changes: np.ndarray,
                     slopes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cubic Hermite interpolant at ``times``, as offsets from the known point before each.

    Args:
        changes: From each known point to the next, shape (K - 1, d).
        slopes: Time derivatives at the known points, shape (K, d).

    Returns:
        The index of the known point before each time, and the offsets from it (len(times), d).
    """
    index = np.clip(np.searchsorted(known, times, side="right") - 1, 0, len(known) - 2)
    span = (known[index + 1] - known[index])[:, None]
    s = (times - known[index])[:, None] / span
    return index, ((3 * s**2 - 2 * s**3) * changes[index] + (s**3 - 2 * s**2 + s) * span * slopes[index]
                   + (s**3 - s**2) * span * slopes[index + 1])


def _hermite(times: np.ndarray, known: np.ndarray, values: np.ndarray, slopes: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of ``values`` (K, d) with time derivatives ``slopes`` (K, d) at ``times``."""
    index, offsets = _hermite_offsets(times, known, np.diff(values, axis=0), slopes)
    return values[index] + offsets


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
    if tuple(task.coordinates) != tuple(robot.task_coordinates):
        raise ConfigError(f"task {task.name!r} has coordinates {list(task.coordinates)} but robot "
                          f"{robot.name!r} has {robot.task_coordinates}")
    for name, value in (("tolerance", tolerance), ("accuracy", accuracy)):
        if not value > 0 or not np.isfinite(value):
            raise ConfigError(f"{name} must be finite and > 0, got {value}")
    mode = robot.home_mode
    flow = _Flow(robot, cost, task.poses, task.time, mode)
    zeta0 = robot.redundant(robot.q_home) if zeta_start is None else np.asarray(zeta_start, dtype=float)
    try:
        q0 = robot.inverse_kinematics(task.poses[0], zeta0, q_guess=robot.q_home, mode=mode)
    except PoseUnreachable as error:
        raise PoseUnreachable(f"{error} at t = {task.time[0]:.4f} s", pose=task.poses[0], time=task.time[0]) \
            from None
    if maximize_start:
        zeta0, q0, value0, gradient0, maps0 = _climb(_Flow(robot, cost, task.poses[:1], task.time[:1], mode),
                                                     zeta0, q0)
    else:
        value0, gradient0 = cost.evaluate(KinematicPoints(robot, q0))
        maps0 = None
    start = _Grid(np.zeros(1, dtype=int), zeta0[None], q0[None], value0, gradient0, np.zeros((1, 0, 0)), 0, 0.0,
                  np.zeros(1), _Maps.at(robot, q0[None]) if maps0 is None else maps0)
    n = task.stages
    strides = [stride for stride in _STRIDES if stride < n] or [n]
    solved: _Grid | None = None
    for level in itertools.count(1):
        if strides:
            stride = strides.pop(0)
            rows = np.unique(np.append(np.arange(stride, n + 1, stride), n))
        # a grid that only starts the next is solved loosely; one whose error estimates decide, to
        # well below the accuracy; the last, to the tolerance (below)
        loose = max(tolerance, _START_TOLERANCE if strides else _ESTIMATE_TOLERANCE * accuracy)
        try:
            zeta, q, hessians = _start_on(flow, rows, start, solved)
            solved = _solve_bdf(flow, np.append(0, rows), zeta0[None], zeta, q, hessians, loose,
                                fresh_hessians=bool(strides))  # a finer grid follows: fresh Hessians start it
        except _StepFailed:
            rows = np.arange(1, n + 1)
            solved = _march(flow, np.arange(n + 1), start, solved, tolerance, accuracy)
            strides = []
        lengths = np.diff(np.append(0, rows))
        coarse = (solved.errors > accuracy) & (lengths > 1)  # steps to split
        if progress is not None:
            progress(level, level + len(strides) + int(coarse.any() and not strides))
        if strides:
            continue
        if not coarse.any():
            break
        rows = _split(rows, lengths, coarse, solved.errors / accuracy)
    if len(rows) < n and (solved.errors > _SUSPECT * accuracy).any():
        # one-sample steps far above the accuracy: the flow jumps there, or the coarse grids led to a
        # spurious root of the BDF equations; the march tells them apart (a merely fast flow, a few
        # times the accuracy at the task's step, is left as it is)
        rows = np.arange(1, n + 1)
        solved = _march(flow, np.append(0, rows), start, solved, tolerance, accuracy)
    if solved.residual > tolerance:
        solved = _solve_bdf(flow, np.append(0, rows), zeta0[None], solved.zeta, solved.q, solved.hessians,
                            tolerance, fresh_hessians=False, evaluated=(solved.values, solved.gradients))
    knots, zetas, configurations, slopes = _with_start(start, solved)
    zeta = zetas if len(knots) == n + 1 else _hermite(task.time, task.time[knots], zetas, slopes)
    return ReferenceMotion(flow, zeta, knots, configurations, slopes, np.concatenate([value0, solved.values]),
                           solved.iterations, solved.residual, float(solved.errors.max()),
                           _Maps.stacked([start.maps, solved.maps]))


def _split(rows: np.ndarray, lengths: np.ndarray, coarse: np.ndarray, excess: np.ndarray) -> np.ndarray:
    """The grid ``rows`` with each ``coarse`` step split in the pieces that bring its error (``excess``
    times the accuracy, of order p + 1 in the step) below the accuracy: 2 to _MOST_PIECES of them."""
    orders = _orders(len(rows), 1)
    pieces = np.ceil(1.2 * excess[coarse] ** (1.0 / (orders[coarse] + 1)))
    pieces = np.minimum(np.clip(pieces, 2, _MOST_PIECES), lengths[coarse]).astype(int)
    ends, sizes = rows[coarse], lengths[coarse]
    inner = [end - size + np.round(size * np.arange(1, count) / count).astype(int)
             for end, size, count in zip(ends, sizes, pieces)]
    return np.union1d(rows, np.concatenate(inner))


def _with_start(start: _Grid, solved: _Grid) -> tuple[np.ndarray, ...]:
    """Rows, zeta, q and gradients of a solved grid with its start prepended."""
    return (np.concatenate([start.rows, solved.rows]), np.vstack([start.zeta, solved.zeta]),
            np.vstack([start.q, solved.q]), np.vstack([start.gradients, solved.gradients]))


def _hermite_configurations(flow: _Flow, times: np.ndarray, rows: np.ndarray, q: np.ndarray,
                            gradients: np.ndarray, maps: _Maps | None = None) -> np.ndarray:
    """Configurations at ``times`` by cubic Hermite interpolation between the solved ``rows``, with
    q' = dq/dX X' + dq/dzeta zeta' (zeta' = grad H; the ``maps`` at q if known), in the tangent
    space of the configuration before each time."""
    robot = flow.robot
    pose_maps, redundant_maps = robot.velocity_maps(q) if maps is None else maps[:2]
    velocity = pose_maps @ flow.rates[rows][:, :, None] + redundant_maps @ gradients[:, :, None]
    index, offsets = _hermite_offsets(times, flow.times[rows], robot.difference(q[:-1], q[1:]), velocity[:, :, 0])
    return robot.integrate(q[index], offsets)


def _start_on(flow: _Flow, rows: np.ndarray, start: _Grid, solved: _Grid | None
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
            raise _StepFailed(str(error)) from None
        return zeta, q, None
    known, zetas, configurations, slopes = _with_start(start, solved)
    zeta = _hermite(times, flow.times[known], zetas, slopes)
    q = _hermite_configurations(flow, times, known, configurations, slopes, _Maps.stacked([start.maps, solved.maps]))
    return zeta, q, _interpolate(times, flow.times[solved.rows], solved.hessians)


def _march(flow: _Flow, rows: np.ndarray, start: _Grid, solved: _Grid | None, tolerance: float,
           accuracy: float) -> _Grid:
    """Solve a grid window after window, each after the steps before (halving a window that fails).

    Slower than one Newton over the whole grid, but it follows the flow where a coarser
    grid's solution is no guide (a step of the coarse grid jumped where the flow does not).
    A window starts from the coarser solution if there is one; where that solution's error
    estimates exceed ``accuracy`` it may be a spurious root of the BDF equations that the
    coarse solution led to (their steps are implicit equations with several roots where H is
    not concave), so the window is solved again from zeta held still, and that solution is
    kept. A single step that has no solution from either start (the flow jumps within it,
    e.g. where a local maximum of H vanishes) is taken as a proximal step
    (:func:`_proximal_step`), and the BDF restarts at order 1 after it.

    Args:
        rows: The grid, from the start's row 0.

    Raises:
        RedresError: A single step has no solution (names its time).
    """
    count, nr = len(rows) - 1, start.zeta.shape[1]
    zeta_all, q_all = np.vstack([start.zeta, np.empty((count, nr))]), np.vstack([start.q, np.empty((count, start.q.shape[1]))])
    values, gradients = np.empty(count), np.empty((count, nr))
    hessians, errors = np.empty((count, nr, nr)), np.empty(count)
    guide = None if solved is None else _start_on(flow, rows[1:], start, solved)[0]
    done, size, first = 0, _WINDOW, 0  # first: the first step of the BDF history
    iterations, residual = 0, 0.0
    maps: list[_Maps | None] = []  # per window, in order
    while done < count:
        size = min(size, count - done)
        known = min(_ORDER, done + 1 - first)  # the BDF history: the steps before the window
        window = rows[done + 1 - known: done + size + 1]
        zeta_start, q_start = zeta_all[done], q_all[done]
        part: _Grid | None = None
        for guided in ((True, False) if guide is not None else (False,)):
            # the coarser solution, moved to start where this window starts; else zeta held still
            guess = (guide[done: done + size] - (guide[done - 1] if done else start.zeta[0]) + zeta_start
                     if guided else np.broadcast_to(zeta_start, (size, nr)).copy())
            try:
                q_guess = flow.robot.inverse_kinematics_path(flow.poses[window[known:]], guess, q_start=q_start,
                                                             mode=flow.mode, times=flow.times[window[known:]])
                candidate = _solve_bdf(flow, window, zeta_all[done + 1 - known: done + 1], guess, q_guess, None,
                                       tolerance, fresh_hessians=False)
            except RedresError as error:  # _StepFailed, or the start of the window out of reach
                failure = error
                continue
            if not guided or candidate.errors.max() <= accuracy:
                part = candidate
                break
        if part is None and size > 1:
            size //= 2
            continue
        if part is None:
            part = _proximal_step(flow, window, zeta_all[done + 1 - known: done + 1], q_start, tolerance, failure)
            first = done + 1
        chunk = slice(done, done + size)
        maps.append(part.maps)
        zeta_all[1 + done: 1 + done + size], q_all[1 + done: 1 + done + size] = part.zeta, part.q
        values[chunk], gradients[chunk], hessians[chunk], errors[chunk] = (part.values, part.gradients,
                                                                         part.hessians, part.errors)
        iterations, residual = iterations + part.iterations, max(residual, part.residual)
        done += size
        size = min(2 * size, _WINDOW)
    return _Grid(rows[1:], zeta_all[1:], q_all[1:], values, gradients, hessians, iterations, residual, errors,
                 _Maps.stacked(maps))


def _proximal_step(flow: _Flow, rows: np.ndarray, history: np.ndarray, q: np.ndarray, tolerance: float,
                   failure: RedresError) -> _Grid:
    """The one BDF step to pose ``rows[-1]`` after the known ``history`` (zeta at rows[:-1]), for a
    step whose Newton iterations from the last known zeta find no root: the maximiser of
    H - |zeta - c|^2 / (2 h) that the ascent from there reaches (:func:`_climb` with an anchor),
    polished by Newton on the step's equation. Where the ascent ends on a kink of H instead
    (:meth:`~redres.costs.Cost.kink`), the flow slides along a ridge that BDF cannot follow,
    and the error says so.

    Args:
        q: The configuration at the last known step, the start of the inverse kinematics.
        failure: Why Newton failed, raised if the proximal step fails too.

    Raises:
        RedresError: No root of the step's equation, or a ridge of H (names the time).
    """
    coefficients, steps = _bdf_coefficients(flow.times[rows], len(history))
    centre = -np.einsum("j,jr->r", coefficients[0, 1:len(history) + 1], history[::-1])
    row = rows[-1]
    at_pose = _Flow(flow.robot, flow.cost, flow.poses[row:row + 1], flow.times[row:row + 1], flow.mode)
    try:
        zeta, q_step, _, gradient, _ = _climb(at_pose, history[-1], q, tolerance, anchor=(centre, steps[0]))
    except RedresError:
        raise _single_step_error(flow, row, history[-1], q, failure) from None
    if np.abs(zeta - centre - steps[0] * gradient[0]).max() > tolerance:
        kink = flow.cost.kink(KinematicPoints(flow.robot, q_step[None]))
        if kink:  # the ascent ended on a ridge of H, not at a root
            time = float(flow.times[row])
            raise RedresError(f"gradient projection cannot follow the flow at t = {time:.4f} s: it reaches zeta = "
                              f"{np.array2string(zeta, precision=4)}, where H is not differentiable ({kink}); "
                              "the flow slides along that ridge, which BDF steps cannot follow (lower that cost's "
                              "weight, or change the task)")
    try:
        return _solve_bdf(flow, rows, history, zeta[None], q_step[None], None, tolerance, fresh_hessians=False)
    except RedresError:
        raise _single_step_error(flow, row, history[-1], q, failure) from None
