r"""The full-state KKT system of the smoothing QP: banded, symmetric indefinite, LU-solved.

Per actuator and stage k = 0..n the unknowns are ``[zeta_k - zeta_r(0), v_k, a_k, u_k,
lz_{k+1}, lv_{k+1}, la_{k+1}]``, the last three the multipliers of the Euler dynamics
``x_{k+1} = A x_k + B u_k`` (at k = n, u and the multipliers are dummies). Rows: stationarity
of the Lagrangian in the first four, the dynamics in the last three; bandwidths 4, rows
equilibrated (largest entry 1), LU with partial pivoting (compiled: :mod:`~redres.smoothing.band_kernels`). Every row of
:mod:`~redres.smoothing.qp_rows` is one unknown here (row r of family f is unknown ``3 - f``
of stage ``r + f``), so the cost and the limits' barrier weights sit on the diagonal, each
quantity in its own units: the system stays well conditioned whatever dt and however large
the weights, at 7 unknowns per stage (~4x the condensed form's time per factorisation).

Two uses: :class:`StateNewton`, the interior point's Newton directions where the condensed
form fails; :meth:`StateKKT.solve`, the polish's exact solve with the active limits fixed.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from redres._typing import Matrix
from redres.exceptions import QPSubproblemFailed
from redres.smoothing import band_kernels
from redres.smoothing.qp_rows import RowData

_KL = _KU = 4  # bandwidths
_BLOCK = 7  # unknowns per stage


class StateKKT:
    """The full-state KKT system of the actuators ``data.cols``, stacked (see the module).

    Attributes:
        index: Flat unknown of each row of the limited families (L, Nr, n) (rows past the
            horizon point at stage n; they are never limited).
    """

    def __init__(self, data: RowData):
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
        self.rhs = rhs.ravel()
        fixed = np.zeros((nr, n + 1, _BLOCK), dtype=bool)
        fixed[:, 0, :3] = True  # initial rest at zeta_r(0)
        fixed[:, n, 3:] = True  # dummies
        fixed[p.hard_terminal[cols], n, 2] = True  # a(n) = 0
        self.hard = p.hard_terminal[cols]
        self.always = np.flatnonzero(fixed)
        family = np.arange(4)[:, None, None]
        stage = np.arange(n) + family
        self.valid = np.broadcast_to(stage <= n, (4, nr, n))
        rows = (np.arange(nr)[:, None] * (n + 1) + np.minimum(stage, n)) * _BLOCK + 3 - family
        self.rows = rows  # (4, Nr, n): every family
        self.index = rows[data.limited]

    def factorise(self, coef: Matrix, fixed: np.ndarray) -> tuple[Matrix, np.ndarray, Matrix]:
        """LU of the matrix of entries ``coef`` (9, size), the rows ``fixed`` replaced by
        identity rows.

        Returns:
            The LU factors and pivots and the row scale (the solve's right-hand side is to be
            multiplied by it).

        Raises:
            QPSubproblemFailed: The matrix is singular (dependent fixed rows).
        """
        size = coef.shape[1]
        # Rows equilibrated (largest entry 1): the entries span 2 c_fa (up to 2e8) and the
        # barrier weights to dt^2, and unscaled LU factors lose rank on such rows.
        largest = functools.reduce(np.maximum, np.abs(coef))
        row_scale = 1.0 / np.where(largest > 0, largest, 1.0)  # zero rows: always fixed
        work = np.zeros((2 * _KL + _KU + 1, size + 8), order="F")  # LAPACK's layout; 4 spare columns a side
        for o in range(-4, 5):  # A[i, i+o] sits at band[KL + KU - o, i + o]
            work[_KL + _KU - o, 4 + o:4 + o + size] = coef[o + 4] * row_scale
            work[_KL + _KU - o, fixed + o + 4] = 0.0
        work[_KL + _KU, fixed + 4] = 1.0
        lu, piv, info = band_kernels.lu_factor(work[:, 4:-4], _KL, _KU)
        if info != 0:
            i, rest = divmod(info - 1, (self.n + 1) * _BLOCK)
            raise QPSubproblemFailed(f"{self.names[i]}: singular full-state KKT matrix of the "
                                     f"banded QP at stage {rest // _BLOCK} (dependent active "
                                     "limits)", stage=rest // _BLOCK)
        return lu, piv, row_scale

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
        lu, piv, row_scale = self.factorise(self.coef, rows)
        rhs = self.rhs * row_scale
        rhs[self.always] = 0.0
        rhs[fixed] = np.where(active[on] > 0, upper[on], lower[on])
        sol = band_kernels.lu_solve(lu, piv, _KL, _KU, rhs)
        window = sliding_window_view(np.pad(sol, 4), 9)[fixed]
        mult = np.zeros(active.shape)
        mult[on] = self.rhs[fixed] - (self.coef[:, fixed].T * window).sum(-1)
        return sol, mult

    def jerks(self, sol: np.ndarray) -> Matrix:
        """The jerks (Nr, n) of a solution of :meth:`solve`."""
        return sol.reshape(self.nr, self.n + 1, _BLOCK)[:, :-1, 3]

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


class StateNewton:
    """Newton directions of the interior point from the full-state KKT system: the row
    weights D on the diagonal of the rows' unknowns, the dynamics as equalities."""

    name = "full-state"

    def __init__(self, data: RowData, kkt: StateKKT | None = None):
        self.kkt = kkt if kkt is not None else StateKKT(data)
        self.delta = np.zeros((len(data.limited), data.cols.size, 1))
        self._lu: tuple[Matrix, np.ndarray, Matrix] | None = None

    def factor(self, d: Matrix) -> int | None:
        """Factorise the Newton matrix for row weights d (4, Nr, n).

        Raises:
            QPSubproblemFailed: The matrix is singular (it is not, for a convex problem).
        """
        kkt = self.kkt
        coef = kkt.coef.copy()
        coef[4, kkt.rows[kkt.valid]] = d[kkt.valid]
        self._lu = kkt.factorise(coef, kkt.always)
        return None

    def direction(self, g: Matrix) -> Matrix:
        """Row values dy (4, Nr, n) of the step minimising ``1/2 dy^T D dy + g^T dy`` under
        the dynamics (0 on the rows past the horizon)."""
        kkt = self.kkt
        assert self._lu is not None, "factor() first"
        lu, piv, row_scale = self._lu
        rhs = np.zeros(kkt.coef.shape[1])
        rhs[kkt.rows[kkt.valid]] = -g[kkt.valid]
        rhs *= row_scale
        rhs[kkt.always] = 0.0
        sol = band_kernels.lu_solve(lu, piv, _KL, _KU, rhs)
        dy = np.zeros(g.shape)
        dy[kkt.valid] = sol[kkt.rows[kkt.valid]]
        return dy
