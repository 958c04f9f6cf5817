r"""The smoothing QP of each actuator as rows of difference forms (the banded solver's layout).

With ``q_k = (zeta_k - zeta_r(0)) / dt^3`` (``q_0 = q_1 = q_2 = 0`` from the initial rest)
every quantity is a banded linear form of q in its SI units: jerk ``u_k = Δ^3 q_k``,
acceleration ``a_k = dt Δ^2 q_k``, velocity ``v_k = dt^2 Δ q_k``, position ``dt^3 q_k``. The
cost J is a weighted sum of squares of these rows and every limit bounds one row, so the QP
is given by per-row weights, targets and bounds (:class:`RowData`); the interior point
(:mod:`~redres.smoothing.interior_point`), both banded linear-algebra forms
(:mod:`~redres.smoothing.condensed`, :mod:`~redres.smoothing.state_kkt`) and the polish
(:mod:`~redres.smoothing.polish`) read it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from redres._typing import Matrix
from redres.smoothing.problem import SmoothingProblem

FAMILIES = ("jerk", "acceleration", "velocity", "position")
"""The limited quantities. Family f is the (3 - f)-th difference of the positions; its row
r is stage ``k = r + f``; it is unknown ``3 - f`` of a stage's ``[zeta, v, a, u]``."""

DIFFERENCES = np.array([[-1.0, 3.0, -3.0, 1.0], [0.0, 1.0, -2.0, 1.0], [0.0, 0.0, -1.0, 1.0],
                        [0.0, 0.0, 0.0, 1.0]])
"""Coefficients of each family's row r on ``q_r .. q_{r+3}`` (before the dt^f scale)."""


@dataclass(frozen=True)
class RowData:
    """The QP of the actuators ``cols`` in the row layout (family, actuator, row r).

    Attributes:
        limited: The families with a finite bound somewhere (L of them).
        coef_last: Coefficients of row n-1 (which holds q_{n+2}) on its unknowns
            ``q_{n-1} .. q_{n+1}, w``, shape (4, Nr, 4 taps); the other rows use
            ``DIFFERENCES * dt^f``.
        weight: Cost weight of each row's square, shape (4, Nr, n) (jerk rows: a tie-break
            only, see :func:`row_data`); ``target``: the row's target [SI].
        lower, upper: Bounds of the limited families, shape (L, Nr, n) [SI, positions
            relative to zeta_r(0)]; +-inf where a row is unlimited or fixed (initial rest,
            a(n) = 0, past the horizon).
        constant: Cost of the fixed positions zeta_0..2, shape (Nr,).
        scale: Magnitude of each limited family's quantity [SI], shape (L, Nr, 1).
    """

    problem: SmoothingProblem
    cols: np.ndarray
    limited: list[int]
    coef_last: Matrix
    weight: Matrix
    target: Matrix
    lower: Matrix
    upper: Matrix
    constant: np.ndarray
    scale: Matrix


def row_data(problem: SmoothingProblem, cols: np.ndarray, positions: bool = True) -> RowData:
    """Build the row layout of the QP of the actuators ``cols`` (without ``positions``, their
    position limits left out)."""
    n, h, nr = problem.n, problem.dt, cols.size
    z0 = problem.reference[0, cols]
    dev = (problem.reference[:, cols] - z0).T  # (Nr, n+1)
    hard = problem.hard_terminal[cols]
    r = np.arange(n)
    tracked = r + 3 <= n
    weight = np.zeros((4, nr, n))
    target = np.zeros((4, nr, n))
    weight[1] = problem.ca[cols, None]  # a_k for k = r + 1 < n
    weight[1, :, n - 1] = np.where(hard, 0.0, problem.cfa[cols])  # a_n
    if n >= 2:
        weight[2, :, n - 2] = problem.cfv[cols]  # v_n
    weight[3][:, tracked] = problem.cr[cols, None]
    target[3][:, tracked] = dev[:, 3:]
    # Tie-break: where J does not depend on a jerk at all (a(n) free of cost: u_{n-1};
    # c_a = c_fv = 0: one combination of u_{n-2}, u_{n-1}), the optimum is not unique and
    # the KKT matrices are singular; a weight c_r dt^6 (negligible, J is unchanged) picks the
    # smallest such jerk.
    tie = problem.cr[cols] * h ** 6
    weight[0, :, n - 1] = np.where(~hard & (problem.cfa[cols] == 0.0), tie, 0.0)
    if n >= 2:
        weight[0, :, n - 2] = np.where((problem.ca[cols] == 0.0) & (problem.cfv[cols] == 0.0),
                                       tie, 0.0)
    constant = problem.cr[cols] * (dev[:, :3] ** 2).sum(1)
    upper = np.full((4, nr, n), np.inf)
    for f, bound in enumerate((problem.jerk, problem.acceleration, problem.velocity)):
        upper[f][:, r + f <= n] = bound[cols, None]
    lower = -upper
    if positions:
        upper[3][:, tracked] = (problem.position_upper[cols] - z0)[:, None]
        lower[3][:, tracked] = (problem.position_lower[cols] - z0)[:, None]
    upper[1, hard, n - 1] = np.inf  # a(n) = 0 is the pinned w, not a limit
    lower[1, hard, n - 1] = -np.inf
    limited = [f for f in range(4) if np.isfinite(lower[f]).any() or np.isfinite(upper[f]).any()]
    lower, upper = lower[limited], upper[limited]
    coef_last = np.broadcast_to((DIFFERENCES * h ** np.arange(4)[:, None])[:, None, :],
                                (4, nr, 4)).copy()
    end = coef_last[..., 3].copy()  # q_{n+2} = 2 q_{n+1} - q_n + w
    coef_last[..., 2] += 2.0 * end
    coef_last[..., 1] -= end
    coef_last[:, hard, 3] = 0.0
    magnitude = np.maximum(np.where(np.isfinite(lower), np.abs(lower), 0.0),
                           np.where(np.isfinite(upper), np.abs(upper), 0.0)).max(2)
    if 3 in limited:  # position bounds may sit at the start: the motion's span matters too
        j = limited.index(3)
        magnitude[j] = np.maximum(magnitude[j], np.abs(dev).max(1))
    scale = np.where(magnitude > 0, magnitude, 1.0)[:, :, None]
    return RowData(problem, cols, limited, coef_last, weight, target, lower, upper, constant,
                 scale)
