r"""The BDF equations of the gradient flow on a time grid, and their solution by Newton.

On a grid of times t_k,

.. math:: R_k = \zeta_k + \sum_{j \ge 1} a_{kj} \zeta_{k-j} - h_k \nabla H(\zeta_k; X_k) = 0,

with the coefficients of the interpolating polynomial's derivative (so :math:`h_k = 1/w_{k0}`;
for order 1, implicit Euler), order up to :data:`ORDER`, lower on the first steps. All equations of
a grid are solved together by Newton's method: the Jacobian is block lower-banded,
:math:`I - h_k G_k` on the diagonal (G: the Hessian of H in zeta) and :math:`a_{kj} I` below, one
banded LU solve per iteration (compiled); between finite-difference refreshes of the Hessians (where an
iteration stops contracting) each step's Hessian follows the iterates by a symmetric secant
(Powell-symmetric-Broyden) update. Each step's local error is estimated from the distance between
the solution and the polynomial extrapolation of the steps before (Milne's device).
"""

from __future__ import annotations

import functools

import numpy as np

from ..smoothing import band_kernels
from .flow import Flow, Grid, StepFailed, moved

ORDER = 4  # the largest BDF order
_ITERATIONS = 40  # Newton iterations per grid before giving up
_STALLED = 4  # ... or after this many iterations in a row that barely reduce the residual
_SMALLEST_STEP = 0.05  # the line search's last fraction of a Newton step
_CONTRACTION = 0.3  # an iteration that shrinks the residual less than this refreshes the Hessians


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


def bdf_orders(count: int, history: int) -> np.ndarray:
    """BDF order of each unknown step: ``ORDER``, lower on the first steps of the task."""
    return np.minimum(ORDER, history + np.arange(count))


def bdf_coefficients(times: np.ndarray, history: int) -> tuple[np.ndarray, np.ndarray]:
    """BDF coefficients on the grid ``times`` whose first ``history`` steps are known.

    Returns:
        a (K, ORDER + 1) with a[:, 0] = 1 (a[k, j]: factor of zeta_{k-j}, zero beyond the
        step's order) and the steps h_k = 1 / w_k0 [s] (K,), for the K unknown steps.
    """
    at = history + np.arange(len(times) - history)
    orders = bdf_orders(len(at), history)
    nodes = times[np.maximum(at[:, None] - np.arange(ORDER + 1), 0)]
    weights = _lagrange_weights(nodes, times[at], True, orders + 1)
    steps = 1.0 / weights[:, 0]
    return weights * steps[:, None], steps


def _error_estimates(times: np.ndarray, zeta: np.ndarray, history: int) -> np.ndarray:
    """Local error estimates |zeta_k - P_k(t_k)| / (p + 1) of the unknown steps [m or rad], (K,).

    P_k extrapolates the p + 1 steps before k (p: the step's order, lower where fewer precede).
    """
    at = history + np.arange(len(times) - history)
    orders = np.minimum(bdf_orders(len(at), history), at - 1)
    before = np.maximum(at[:, None] - 1 - np.arange(ORDER + 1), 0)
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


def secant_update(hessians: np.ndarray, step: np.ndarray, change: np.ndarray) -> np.ndarray:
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
    banded LU solve (:mod:`~redres.smoothing.band_kernels`, as LAPACK's dgbsv).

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
    factors, pivots, info = band_kernels.lu_factor(banded, lower, upper)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular BDF Newton matrix (zero pivot at row {info})")
    update = band_kernels.lu_solve(factors, pivots, lower, upper, -residual.reshape(-1))
    return update.reshape(count, nr)


@functools.lru_cache(maxsize=32)
def _diagonal_places(count: int, nr: int, offset: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns, in a LAPACK band with ``offset`` = kl + ku, of the entries (k, a, b) of
    ``count`` diagonal blocks of size ``nr`` (flattened in that order)."""
    a, b = np.meshgrid(np.arange(nr), np.arange(nr), indexing="ij")
    rows = np.broadcast_to(offset + a - b, (count, nr, nr)).reshape(-1)
    columns = (np.arange(count)[:, None, None] * nr + b).reshape(-1)
    return rows, columns


def solve_bdf(flow: Flow, rows: np.ndarray, history: np.ndarray, zeta: np.ndarray, q: np.ndarray,
               start_hessians: np.ndarray | None, tolerance: float, fresh_hessians: bool,
               evaluated: tuple[np.ndarray, np.ndarray] | None = None) -> Grid:
    """Solve the BDF equations on the poses ``rows`` by Newton; the first ``len(history)`` are known.

    Args:
        history: zeta at the known first rows, shape (m, Nr), m >= 1.
        zeta, q: Starting iterate of the unknown steps, shapes (K, Nr), (K, nq).
        start_hessians: Hessians to start the iterations with (K, Nr, Nr), or None (evaluated then).
        fresh_hessians: Return Hessians evaluated at the solution (to start a finer grid).
        evaluated: H (K,) and grad H (K, Nr) at the starting iterate when known (q closed there).

    Raises:
        StepFailed: No convergence, or a step out of reach or of H's admissible set.
    """
    known = len(history)
    times = flow.times[rows]
    coefficients, steps = bdf_coefficients(times, known)
    unknown = rows[known:]
    count = len(unknown)
    index = np.maximum(known + np.arange(count)[:, None] - np.arange(ORDER + 1), 0)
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
    fresh = start_hessians is None
    hessians = flow.hessians(q, gradients) if start_hessians is None else start_hessians
    norm = np.abs(residual).max()
    iterations, stalled = 0, 0

    def refreshed_update() -> np.ndarray:
        """The update with Hessians evaluated anew at the current iterate."""
        nonlocal hessians, fresh
        hessians, fresh = flow.hessians(q, gradients), True
        update = _newton_update(hessians, steps, coefficients, residual)
        if update is None:
            raise StepFailed(f"the BDF Newton matrix is singular on the grid of {count} steps")
        return update

    while norm > tolerance:
        if iterations == _ITERATIONS or stalled == _STALLED:
            worst = int(np.abs(residual).max(axis=1).argmax())
            raise StepFailed(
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
            at = flow.solve(trial, moved(flow.robot, q, fraction * update, maps), unknown)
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
        hessians = secant_update(hessians, trial - zeta, gradients_trial - gradients)
        zeta, q, values, gradients, maps = trial, at.q, at.values, gradients_trial, at.maps
        residual, norm = residual_of(zeta, gradients), trial_norm
        if contraction > _CONTRACTION and norm > tolerance:
            hessians, fresh = flow.hessians(q, gradients), True
        else:
            fresh = False
    if fresh_hessians and not fresh:
        hessians = flow.hessians(q, gradients)
    errors = _error_estimates(times, np.vstack([history, zeta]), known)
    return Grid(unknown, zeta, q, values, gradients, hessians, iterations, float(norm), errors, maps)
