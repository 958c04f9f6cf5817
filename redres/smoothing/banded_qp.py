r"""Exact whole-horizon solution of the smoothing problem with O(n) banded linear algebra.

Per actuator the problem (eqs. 3-9, every limit hard, a hard ``a(n) = 0`` an equality) is
one convex QP over the horizon. It is solved in two phases, each a few banded
factorisations with numpy vectorised over the horizon (no Python loop over stages); the
actuators are independent and their blocks are stacked into one band:

1. **Interior point** (Mehrotra predictor-corrector, infeasible start) on the condensed
   form. With ``q_k = (zeta_k - zeta_r(0)) / dt^3`` (``q_0 = q_1 = q_2 = 0`` from the
   initial rest) every quantity is a banded linear form of q, in its SI units: jerk
   ``u_k = Δ^3 q_k``, acceleration ``a_k = dt Δ^2 q_k``, velocity ``v_k = dt^2 Δ q_k``,
   position ``dt^3 q_k``. The unknowns are ``q_3 .. q_{n+1}`` and ``w = a(n) / dt``
   (``q_{n+2} = 2 q_{n+1} - q_n + w``), one-to-one with ``u_0 .. u_{n-1}``; a hard
   ``a(n) = 0`` pins ``w = 0``. The cost is a sum of squares of these forms, so each Newton
   matrix is banded SPD with bandwidth 3: one banded Cholesky factorisation and two solves
   per iteration (:mod:`~redres.smoothing.band_kernels`).
   It ends at a relative duality gap and residuals of ``tolerance`` with a stable proposal
   of the active set (see :func:`_interior_point`); ~10-20 iterations.
2. **Exact polish** on the full-state KKT system (per stage ``zeta, v, a, u`` and the three
   multipliers of the Euler dynamics; banded, symmetric indefinite, bandwidths 4, rows
   equilibrated). There every limit bounds one unknown, so the active ones are fixed
   values; LU with partial pivoting (``dgbtrf``) solves it. The solution is then checked:
   inactive limits hold and active limits' multipliers have the right sign. That is the
   KKT certificate of the convex QP: the plan is the global optimum up to rounding, not up
   to an interior-point tolerance. Where the check fails, limits are released or added one
   at a time per family and actuator and the solve repeated (primal-dual active-set
   steps); usually the first solve certifies.

Why two forms: the condensed Newton matrix is small (n unknowns per actuator, 30-50 ns per
unknown to factorise) but forms ``G^T D G``; when active slacks vanish, D spans ~1e20 and the
Schur complements after an active arc become differences of huge numbers (the
factorisation fails). The interior point therefore caps the weights. The full-state system
keeps every limit on the diagonal and its unknowns in their own units, which makes the
exact solve well conditioned, at 7 unknowns per stage. The acceleration limit is the plain
one, as in :mod:`~redres.smoothing.horizon_qp` (the DDP's reachability tube is implied by
the jerk limit and ``a(n) = 0``).

Degenerate optima: where J does not depend on some jerk (``c_fa = 0`` soft, or
``c_a = c_fv = 0``) a negligible tie-break picks the smallest one (see :func:`_data`);
dependent active limits of bang-bang chains are thinned (see
:meth:`_StateKKT.independent`). Not resolved: chains that fix the velocity at both ends
(e.g. a bang-bang from rest that reaches a velocity limit exactly) and dependencies
through positions; the polish then fails, and the interior point's last iterate (optimal
to its tolerance, every limit held) is the plan, with ``unpolished`` saying why (round
numbers can do it: jerk 30, velocity 0.3, dt 4 ms, or the 3PRRR's 16 m/s^3, 0.8 m/s^2 and
0.2 m/s, where a carriage reaches 0.2 m/s after 0.05 + 0.2 + 0.05 s exactly).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.linalg import lapack

from redres._typing import Matrix
from redres.exceptions import QPSubproblemFailed
from redres.smoothing import band_kernels
from redres.smoothing.problem import SmoothingProblem, Trajectory

FAMILIES = ("jerk", "acceleration", "velocity", "position")
"""The limited quantities. Family f is the (3 - f)-th difference of the positions; its row
r is stage ``k = r + f``; it is unknown ``3 - f`` of a stage's ``[zeta, v, a, u]``."""

CONDITIONING = 1e14
"""Cap on a limit row's weight in the interior-point Newton matrix, relative to the
smallest curvature of the cost (``2 c_r dt^6`` in the condensed unknowns): the Newton
matrices stay within ~1e14 of singular. Much lower caps slow the interior point on long
active arcs; much higher ones (1e16) break the Cholesky factorisation."""

FLOOR = 1e-6
"""Floor of a family's largest multiplier in the active-set proposal of the interior point,
relative to ``J / scale`` (the multiplier whose limit, moved by its scale, changes J by J):
a family with no active row proposes none."""

SIGN_TOLERANCE = 1e-6
"""Multipliers of active limits may have the wrong sign by this much, relative to the
largest of their family and actuator, in the polish's KKT certificate: weakly active limits
carry multipliers of rounding size (costates sum terms like ``2 c_fa a(n)``), and such a
multiplier, freed, would lower J at second order only. A wrong active set has wrong-signed
multipliers of ordinary size."""

STEP_TO_BOUNDARY = 0.995
"""Fraction of the step to the boundary of ``s, z >= 0`` that the interior point takes."""

_DIFFERENCES = np.array([[-1.0, 3.0, -3.0, 1.0], [0.0, 1.0, -2.0, 1.0], [0.0, 0.0, -1.0, 1.0],
                         [0.0, 0.0, 0.0, 1.0]])
"""Coefficients of each family's row r on ``q_r .. q_{r+3}`` (before the dt^f scale)."""
_PAIRS = [(l1, l2) for l2 in range(4) for l1 in range(l2 + 1)]
_KL = _KU = 4  # bandwidths of the full-state KKT matrix
_BLOCK = 7  # unknowns per stage of the full-state KKT matrix
_TINY = 1e-300


@dataclass(frozen=True)
class BandedQPSolution:
    """What :func:`solve_banded_qp` found.

    Attributes:
        jerk: The optimal jerks u [m/s^3], shape (n, Nr).
        trajectory: The motion integrated from them by
            :meth:`~redres.smoothing.problem.SmoothingProblem.integrate`.
        cost: J of that motion.
        active: Per name of :data:`FAMILIES`, the side of its limit each row rests on at
            the optimum (+1 upper, -1 lower, 0 free), int8 of shape (n, Nr); row r is stage
            ``r + f`` of family f.
        iterations: Interior-point iterations (the actuators iterate together).
        polish_solves: Full-state KKT solves of the polish (1 when the interior point
            proposed the optimal active set; 0 when it failed).
        unpolished: Why the exact polish failed, if it did (then ``jerk`` is the interior
            point's last iterate, optimal to its tolerance, not exact); "" otherwise.
    """

    jerk: Matrix
    trajectory: Trajectory
    cost: float
    active: dict[str, np.ndarray]
    iterations: int
    polish_solves: int
    unpolished: str = ""

    @property
    def holds_state_limit(self) -> bool:
        """True if a velocity or position limit is active at the optimum."""
        return bool(np.any(self.active["velocity"]) or np.any(self.active["position"]))


@dataclass(frozen=True)
class _Data:
    """The QP of the actuators ``cols`` in the row layout (family, actuator, row r).

    Attributes:
        limited: The families with a finite bound somewhere (L of them).
        coef_last: Coefficients of row n-1 (which holds q_{n+2}) on its unknowns
            ``q_{n-1} .. q_{n+1}, w``, shape (4, Nr, 4 taps); the other rows use
            ``_DIFFERENCES * dt^f``.
        weight: Cost weight of each row's square, shape (4, Nr, n) (jerk rows: a tie-break
            only, see :func:`_data`); ``target``: the row's target [SI].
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


def _data(problem: SmoothingProblem, cols: np.ndarray, positions: bool = True) -> _Data:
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
    coef_last = np.broadcast_to((_DIFFERENCES * h ** np.arange(4)[:, None])[:, None, :],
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
    return _Data(problem, cols, limited, coef_last, weight, target, lower, upper, constant,
                 scale)


class _Condensed:
    """Operators of the condensed form: ``G`` maps the unknowns x (Nr, n) to the values
    (4, Nr, n) [SI] of all rows; row r of every family is a window over unknowns r-3 .. r
    (unknowns before 0 are the fixed ``q_0..q_2 = 0``)."""

    def __init__(self, data: _Data):
        self.nr, self.n = data.weight.shape[1:]
        self.base = (_DIFFERENCES * data.problem.dt ** np.arange(4)[:, None]).T.copy()  # (tap, f)
        self.last = data.coef_last
        self.pairs = np.stack([self.base[l1] * self.base[l2] for l1, l2 in _PAIRS], axis=1)
        self.pairs_last = np.stack([self.last[..., l1] * self.last[..., l2]
                                    for l1, l2 in _PAIRS], axis=-1)
        self.pinned = np.zeros((self.nr, self.n), dtype=bool)
        self.pinned[data.problem.hard_terminal[data.cols], -1] = True

    def apply(self, x: Matrix) -> Matrix:
        """Row values G x, shape (4, Nr, n)."""
        n = self.n
        xp = np.concatenate([np.zeros((self.nr, 3)), x], axis=1)
        taps = np.stack([xp[:, tap:tap + n] for tap in range(4)])
        y = (self.base.T @ taps.reshape(4, -1)).reshape(4, self.nr, n)
        y[:, :, -1] = np.einsum("fil,il->fi", self.last, xp[:, -4:])
        return y

    def adjoint(self, y: Matrix) -> Matrix:
        """G^T y for row values y (4, Nr, n); shape (Nr, n)."""
        n = self.n
        t = (self.base @ y.reshape(4, -1)).reshape(4, self.nr, n)
        t[:, :, -1] = np.einsum("fil,fi->li", self.last, y[:, :, -1])
        out = np.zeros((self.nr, n + 3))
        for tap in range(4):
            out[:, tap:tap + n] += t[tap]
        return out[:, 3:]

    def normal_band(self, d: Matrix) -> Matrix:
        """Upper band (4, Nr n) of ``G^T diag(d) G`` (+1 on the pinned diagonal) for row
        weights d (4, Nr, n), the actuators stacked."""
        n = self.n
        p = (self.pairs.T @ d.reshape(4, -1)).reshape(len(_PAIRS), self.nr, n)
        p[:, :, -1] = np.einsum("fip,fi->pi", self.pairs_last, d[:, :, -1])
        band = np.zeros((4, self.nr, n + 3))
        for k, (l1, l2) in enumerate(_PAIRS):  # entry (r-3+l1, r-3+l2): band row 3+l1-l2
            band[3 + l1 - l2, :, l2:l2 + n] += p[k]
        band = band[:, :, 3:]
        for m in range(1, 4):  # entries whose row would precede the actuator's first unknown
            band[3 - m, :, :m] = 0.0
        band[3][self.pinned] += 1.0
        return np.ascontiguousarray(band.reshape(4, self.nr * n))


def _interior_point(data: _Data, tolerance: float, max_iterations: int
                    ) -> tuple[np.ndarray, Matrix, int, Matrix]:
    """Mehrotra predictor-corrector on the condensed form, all actuators at once.

    Both sides of each limited row are one-sided constraints ``sign (G x - bound) = s >= 0``
    (sign +1 for the lower side, -1 for the upper) with multipliers ``z >= 0``; unlimited
    sides are masked out. The Newton systems carry a proximal dual regularisation delta
    (the slack equations get ``+ delta dz``), so a row's weight in the Newton matrix is
    ``z / (s + delta z) <= 1 / delta`` instead of ``z / s`` (see :data:`CONDITIONING`;
    should a factorisation still fail, that actuator's cap is lowered 100-fold and the step
    redone). The term vanishes with dz: the fixed point is the exact KKT point.

    A side is proposed active where its multiplier, relative to the largest of its family
    and actuator (at least :data:`FLOOR` ``J / scale``), exceeds its slack relative to the
    family's scale (multipliers grow from ~0 at the entry of an active arc; inactive
    slacks are O(scale)). An actuator is done
    when its relative gap and residuals are below ``tolerance`` and that proposal did not
    change over the last iteration.

    Returns:
        The proposed active set (L, Nr, n) int8, the rows' multipliers (both sides summed),
        the iterations done and the last iterate's jerks (Nr, n), optimal to ``tolerance``.

    Raises:
        QPSubproblemFailed: A Newton matrix stayed singular, or no convergence.
    """
    op = _Condensed(data)
    nr, n = op.nr, op.n
    fam = np.array(data.limited, dtype=int)
    names = [data.problem.names[i] for i in data.cols]
    sign = np.array([1.0, -1.0])[:, None, None, None]
    bounds = np.stack([data.lower, data.upper])  # (2, L, Nr, n)
    has = np.isfinite(bounds)
    mask = has.astype(float)
    bounds = np.where(has, bounds, 0.0)
    count = np.maximum(mask.sum((0, 1, 3)), 1.0)
    curvature = 2.0 * data.problem.cr[data.cols] * data.problem.dt ** 6
    delta = ((op.base[:, fam] ** 2).sum(0)[:, None, None]
             / (CONDITIONING * curvature[None, :, None]))  # (L, Nr, 1)
    two_w = 2.0 * data.weight
    y = np.zeros((4, nr, n))
    s = np.where(has, np.maximum(-sign * bounds, 1e-2 * data.scale), 1.0)
    cost = (data.weight * data.target ** 2).sum((0, 2)) + data.constant
    z = np.where(has, (cost / count)[:, None] / s, 1.0)
    dual_scale = np.maximum(np.abs(op.adjoint(two_w * data.target)).max(1), _TINY)
    done = np.zeros(nr, dtype=bool)
    on = np.zeros(has.shape, dtype=bool)
    for it in range(1, max_iterations + 1):
        res = y - data.target
        grad = two_w * res
        r_p = mask * (sign * (y[fam] - bounds) - s)
        grad[fam] -= (sign * mask * z).sum(0)
        gap = (mask * s * z).sum((0, 1, 3))
        cost = (data.weight * res ** 2).sum((0, 2)) + data.constant
        largest = np.maximum((mask * z).max((0, 3), keepdims=True, initial=0.0),
                             FLOOR * cost[:, None] / data.scale)
        on, previous = has & (z / largest > s / data.scale), on
        done |= ((gap <= tolerance * np.maximum(cost, _TINY))
                 & ((np.abs(r_p) / data.scale).max((0, 1, 3), initial=0.0) <= tolerance)
                 & (np.abs(op.adjoint(grad)).max(1) <= tolerance * dual_scale)
                 & ~(on != previous).any((0, 1, 3)))
        if done.all():
            break
        for _ in range(3):
            weight = mask * z / (s + delta * z)
            d = two_w.copy()
            d[fam] += weight.sum(0)
            factor, info = band_kernels.cholesky(op.normal_band(d))
            if info == 0:
                break
            delta[:, (info - 1) // n] *= 100.0
        else:
            i, stage = divmod(info - 1, n)
            raise QPSubproblemFailed(f"{names[i]}: banded QP Newton matrix singular at "
                                     f"interior-point iteration {it}, stage {stage}", stage=stage)

        def direction(extra: Matrix | float) -> tuple[Matrix, Matrix, Matrix]:
            """Newton step (dy, ds, dz) of the row values (y = G x), slacks and multipliers towards
            the complementarity ``s z = -extra``."""
            shifted = r_p + s + extra / z
            g = grad.copy()
            g[fam] += (sign * weight * shifted).sum(0)
            step = band_kernels.solve(factor, -op.adjoint(g).ravel()).reshape(nr, n)
            d_y = op.apply(step)
            d_z = -weight * (sign * d_y[fam] + shifted)
            return d_y, -mask * (s + (extra + s * d_z) / z), d_z

        def longest(d_s: Matrix, d_z: Matrix) -> np.ndarray:
            """Largest step in [0, 1] per actuator that keeps s, z >= 0."""
            with np.errstate(over="ignore"):
                ratio = np.minimum(s / np.maximum(-d_s, _TINY), z / np.maximum(-d_z, _TINY))
            return np.minimum(ratio.min((0, 1, 3), initial=1.0), 1.0)

        _, ds, dz = direction(0.0)
        a = longest(ds, dz)[:, None]
        gap_aff = (mask * (s + a * ds) * (z + a * dz)).sum((0, 1, 3))
        target_gap = np.minimum(gap_aff / np.maximum(gap, _TINY), 1.0) ** 3 * gap / count
        dy, ds, dz = direction(mask * (ds * dz - target_gap[:, None]))
        a = np.where(done, 0.0, STEP_TO_BOUNDARY * longest(ds, dz))[:, None]
        y += a * dy
        s += a * ds
        z += a * dz
    else:
        raise QPSubproblemFailed(f"{names[int(np.argmin(done))]}: banded QP interior point did "
                                 f"not converge in {max_iterations} iterations")
    active = np.zeros(data.lower.shape, dtype=np.int8)
    active[on[1]] = 1
    active[on[0]] = -1
    return active, (mask * z).sum(0), it, y[0]


class _StateKKT:
    """The full-state KKT system of the actuators ``cols``, stacked.

    Per actuator and stage k = 0..n the unknowns are ``[zeta_k - zeta_r(0), v_k, a_k, u_k,
    lz_{k+1}, lv_{k+1}, la_{k+1}]``, the last three the multipliers of
    ``x_{k+1} = A x_k + B u_k`` (at k = n, u and the multipliers are dummies). Rows:
    stationarity of the Lagrangian in the first four, the dynamics in the last three.
    """

    def __init__(self, data: _Data):
        p, cols = data.problem, data.cols
        n, h, nr = p.n, p.dt, cols.size
        self.n, self.nr, self.fam = n, nr, data.limited
        self.names = [p.names[i] for i in cols]
        c = np.zeros((9, nr, n + 1, _BLOCK))  # c[o + 4]: the entries at column offset o
        rhs = np.zeros((nr, n + 1, _BLOCK))
        for f in range(4):  # the cost rows of the condensed form, on their own unknowns
            stage = np.arange(n) + f
            valid = stage <= n
            c[4, :, stage[valid], 3 - f] = 2.0 * data.weight[f][:, valid].T
            rhs[:, stage[valid], 3 - f] = 2.0 * (data.weight[f] * data.target[f])[:, valid]
        c[8, :, :n, 0] = 1.0  # stationarity: the multipliers of the next stage's dynamics
        c[7, :, :n, 1:4] = h
        c[8, :, :n, 1:3] = 1.0
        c[1, :, 1:, 0:3] = -1.0  # ... and of this stage's
        c[0, :, :n, 4:7] = 1.0  # dynamics: x_{k+1} - A x_k - B u_k = 0, negated
        c[1, :, :n, 4:7] = h
        c[7, :, :n, 4:7] = -1.0
        self.coef = c.reshape(9, -1)
        size = self.coef.shape[1]
        # Rows equilibrated (largest entry 1): the entries span 2 c_fa (up to 2e8) to dt^2,
        # and unscaled LU factors lose rank on such rows.
        largest = functools.reduce(np.maximum, np.abs(self.coef))
        self.row_scale = 1.0 / np.where(largest > 0, largest, 1.0)  # zero rows: always fixed
        self.band = np.zeros((2 * _KL + _KU + 1, size + 8), order="F")  # LAPACK's layout; 4 spare columns a side
        for o in range(-4, 5):  # A[i, i+o] sits at band[KL + KU - o, i + o]
            self.band[_KL + _KU - o, 4 + o:4 + o + size] = self.coef[o + 4] * self.row_scale
        self.rhs = rhs.ravel()
        fixed = np.zeros((nr, n + 1, _BLOCK), dtype=bool)
        fixed[:, 0, :3] = True  # initial rest at zeta_r(0)
        fixed[:, n, 3:] = True  # dummies
        fixed[p.hard_terminal[cols], n, 2] = True  # a(n) = 0
        self.hard = p.hard_terminal[cols]
        self.always = np.flatnonzero(fixed)
        f = np.array(self.fam, dtype=int)[:, None, None]
        stage = np.minimum(np.arange(n) + f, n)
        self.index = (np.arange(nr)[:, None] * (n + 1) + stage) * _BLOCK + 3 - f  # (L, Nr, n)

    def solve(self, active: np.ndarray, strength: Matrix, lower: Matrix, upper: Matrix
              ) -> tuple[np.ndarray, Matrix]:
        """Solve with the limits in ``active`` fixed at their side, less the dependent
        ones (see :meth:`independent`, ranked by ``strength``).

        Returns:
            The unknowns (flat) and the bound multipliers of the fixed limited rows
            (L, Nr, n; 0 elsewhere): minus the residual of their stationarity row, > 0
            pushing down (upper side).

        Raises:
            QPSubproblemFailed: The KKT matrix is singular (dependent active limits).
        """
        on = self.independent(active, strength) != 0
        fixed = self.index[on]
        rows = np.concatenate([self.always, fixed])
        rhs = self.rhs * self.row_scale
        rhs[self.always] = 0.0
        rhs[fixed] = np.where(active[on] > 0, upper[on], lower[on])
        work = self.band.copy(order="F")
        for o in range(-4, 5):
            work[_KL + _KU - o, rows + o + 4] = 0.0
        work[_KL + _KU, rows + 4] = 1.0
        lu, piv, info = lapack.dgbtrf(work[:, 4:-4], _KL, _KU, overwrite_ab=True)
        if info != 0:
            i, rest = divmod(info - 1, (self.n + 1) * _BLOCK)
            raise QPSubproblemFailed(f"{self.names[i]}: singular full-state KKT matrix of the "
                                     f"banded QP at stage {rest // _BLOCK} (dependent active "
                                     "limits)", stage=rest // _BLOCK)
        sol = lapack.dgbtrs(lu, _KL, _KU, rhs, piv)[0]
        window = sliding_window_view(np.pad(sol, 4), 9)[fixed]
        mult = np.zeros(active.shape)
        mult[on] = self.rhs[fixed] - (self.coef[:, fixed].T * window).sum(-1)
        return sol, mult

    def independent(self, active: np.ndarray, strength: Matrix) -> np.ndarray:
        """The active set without the jerk bounds implied by the others.

        An acceleration is fixed by the initial rest (a_0), a hard a(n) = 0, an active
        acceleration limit, or a velocity plateau (two fixed consecutive velocities; the
        initial rest fixes v_1). Between two fixed accelerations, ``a_j = a_i + dt (u_i +
        ... + u_{j-1})``: if all those jerks are on their bounds too, the constraints are
        dependent and the KKT matrix singular (e.g. a bang-bang plan that ends exactly at
        a(n) = 0, as tight jerk limits give). The multipliers are then a one-parameter
        family; releasing the jerk with the weakest interior-point multiplier (``strength``)
        picks an end of its valid range and leaves that jerk determined by the chain, on its
        bound. Not resolved: a chain that also fixes the velocity at both ends (a bang-bang
        from rest that reaches a velocity limit exactly, as round numbers can give); its
        valid multipliers need two adjacent jerks released, which leaves the matrix singular
        to rounding, and the solve reports it.
        """
        if 0 not in self.fam:
            return active
        jerk, n = self.fam.index(0), self.n
        fixed_v = np.zeros((self.nr, n + 1), dtype=bool)
        fixed_v[:, 1] = True
        if 2 in self.fam:
            fixed_v[:, 2:] = active[self.fam.index(2)][:, :n - 1] != 0
        fixed_a = np.zeros_like(fixed_v)
        fixed_a[:, :-1] = fixed_v[:, :-1] & fixed_v[:, 1:]
        if 1 in self.fam:
            fixed_a[:, 1:] |= active[self.fam.index(1)] != 0
        fixed_a[:, 0] = True
        fixed_a[:, n] |= self.hard
        out = active.copy()
        for i in range(self.nr):
            chain = np.cumsum(fixed_a[i, :n]) - 1  # chain of each jerk
            free = np.bincount(chain, weights=active[jerk, i] == 0, minlength=chain[-1] + 1)
            closed = np.append(np.ones(free.size - 1, dtype=bool), fixed_a[i, n])
            for c in np.flatnonzero(closed & (free == 0)):
                members = np.flatnonzero(chain == c)
                out[jerk, i, members[np.argmin(strength[jerk, i, members])]] = 0
        return out


def _polish(data: _Data, active: np.ndarray, strength: Matrix, tolerance: float,
            max_solves: int) -> tuple[Matrix, np.ndarray, int]:
    """Solve the full-state KKT system for the active set and repair the set until the KKT
    certificate holds: inactive limits within ``tolerance`` (relative to the family's
    scale), active multipliers of the right sign (see :data:`SIGN_TOLERANCE`). A repair
    releases the most wrong-signed limit and adds the most violated one, per family and
    actuator (releasing all of them at once overshoots near-degenerate arcs and cycles).

    Returns:
        The jerks (Nr, n), the certified active set, the number of solves.

    Raises:
        QPSubproblemFailed: No certificate within ``max_solves`` solves, or a singular solve.
    """
    kkt = _StateKKT(data)
    has_lo, has_hi = np.isfinite(data.lower), np.isfinite(data.upper)
    slack = tolerance * data.scale
    failing = np.zeros(kkt.nr, dtype=bool)
    for solve in range(1, max_solves + 1):
        sol, mult = kkt.solve(active, strength, data.lower, data.upper)
        value = sol[kkt.index]
        big = np.abs(np.where(active != 0, mult, 0.0)).max(2, keepdims=True)
        wrong = (((active > 0) & (mult < -SIGN_TOLERANCE * big))
                 | ((active < 0) & (mult > SIGN_TOLERANCE * big)))
        over = (active == 0) & has_hi & (value > data.upper + slack)
        under = (active == 0) & has_lo & (value < data.lower - slack)
        failing = (wrong | over | under).any((0, 2))
        if not failing.any():
            return sol.reshape(kkt.nr, kkt.n + 1, _BLOCK)[:, :-1, 3], active, solve
        active = active.copy()  # one repair of each kind per family and actuator
        active[_worst(wrong, np.abs(mult) / np.maximum(big, _TINY))] = 0
        excess = np.maximum(value - data.upper, data.lower - value) / data.scale
        active[_worst(over, excess)] = 1
        active[_worst(under, excess)] = -1
    raise QPSubproblemFailed(f"{kkt.names[int(np.argmax(failing))]}: banded QP active set not "
                             f"certified after {max_solves} full-state KKT solves")


def _worst(flag: np.ndarray, size: Matrix) -> np.ndarray:
    """Mask of the row with the largest ``size`` among the flagged rows of each family and
    actuator (shape (L, Nr, n))."""
    pick = np.argmax(np.where(flag, size, -np.inf), axis=2)
    out = np.zeros(flag.shape, dtype=bool)
    np.put_along_axis(out, pick[..., None], True, axis=2)
    return out & flag


def solve_banded_qp(problem: SmoothingProblem, tolerance: float = 1e-9,
                    max_iterations: int = 200, max_polish: int = 20) -> BandedQPSolution:
    """Minimise J under all limits (jerk, acceleration, velocity, position) and a hard
    a(n) = 0, exactly, in O(n) per actuator.

    The position limits are left out first: where the optimum without them holds them, it is
    the optimum with them (the problem is convex), found with a family of rows fewer. The
    redundancy references come from a barrier that keeps the joints inside their strokes, so
    position limits rarely bind; where they do, the problem is solved again with them.

    Args:
        problem: The smoothing problem.
        tolerance: Relative duality gap and residuals that end the interior point; relative
            tolerance on the limits in the KKT certificate of the polish.
        max_iterations: Bound on interior-point iterations.
        max_polish: Bound on full-state KKT solves of the polish.

    Returns:
        The solution; its trajectory is re-integrated from the jerks.

    Raises:
        QPSubproblemFailed: A factorisation failed or a phase did not converge (the message
            names the actuator and the iteration or stage).
    """
    relaxed = _solve(problem, tolerance, max_iterations, max_polish, positions=False)
    lower, upper = problem.position_lower, problem.position_upper
    slack = tolerance * np.maximum(np.where(np.isfinite(lower), np.abs(lower), 0.0),
                                   np.where(np.isfinite(upper), np.abs(upper), 0.0))
    position = relaxed.trajectory.position
    if np.all((position >= lower - slack) & (position <= upper + slack)):
        return relaxed
    return _solve(problem, tolerance, max_iterations, max_polish, positions=True)


def _solve(problem: SmoothingProblem, tolerance: float, max_iterations: int, max_polish: int,
           positions: bool) -> BandedQPSolution:
    """:func:`solve_banded_qp`, with or without the position limits."""
    n, nr = problem.n, problem.nr
    jerk = np.zeros((n, nr))
    active = {f: np.zeros((n, nr), dtype=np.int8) for f in FAMILIES}
    data = _data(problem, np.arange(nr), positions)
    # Zero jerk is the only plan under a zero-width limit (it rests on it), and optimal for a
    # reference at rest.
    pinching = data.upper - data.lower <= 0
    for j, f in enumerate(data.limited):
        active[FAMILIES[f]][pinching[j].T] = 1
    at_rest = (data.weight * data.target ** 2).sum((0, 2)) + data.constant == 0.0
    cols = np.flatnonzero(~(pinching.any((0, 2)) | at_rest))
    iterations = solves = 0
    unpolished = ""
    if cols.size:
        data = data if cols.size == nr else _data(problem, cols, positions)
        guess, strength, iterations, interior = _interior_point(data, tolerance, max_iterations)
        try:
            u, certified, solves = _polish(data, guess, strength, tolerance, max_polish)
        except QPSubproblemFailed as error:  # dependent active limits: keep the interior point's plan
            u, certified, solves, unpolished = interior, guess, 0, str(error)
        jerk[:, cols] = u.T
        for j, f in enumerate(data.limited):
            active[FAMILIES[f]][:, cols] = certified[j].T
    traj = problem.integrate(jerk)
    return BandedQPSolution(jerk, traj, problem.cost(traj), active, iterations, solves, unpolished)
