r"""The condensed form of the smoothing QP: the unknowns are the scaled positions q alone.

The unknowns are ``q_3 .. q_{n+1}`` and ``w = a(n) / dt`` (``q_{n+2} = 2 q_{n+1} - q_n +
w``), one-to-one with ``u_0 .. u_{n-1}``; a hard ``a(n) = 0`` pins ``w = 0``. Every row of
:mod:`~redres.smoothing.qp_rows` is a window of four consecutive unknowns (the map G of
:class:`Condensed`), so a Newton matrix ``G^T D G`` is banded SPD with bandwidth 3: one
banded Cholesky factorisation (:mod:`~redres.smoothing.band_kernels`) and a solve per
direction, ~30-50 ns per unknown (:class:`CondensedNewton`).

It is the fast form, and a fragile one: G's rows span dt^0 (jerk) to dt^3 (position), so
``G^T D G`` spans ~``(64 / (c_r dt^6)) max D``; the interior point caps the weights of the
limit rows (:data:`CONDITIONING`, a proximal dual regularisation) to keep it factorable,
and at small dt (0.5 ms on the 3PRRR task) that cap stalls the interior point on long active
arcs. The full-state form (:mod:`~redres.smoothing.state_kkt`) takes over then.
"""

from __future__ import annotations

import numpy as np

from redres._typing import Matrix
from redres.smoothing import band_kernels
from redres.smoothing.qp_rows import DIFFERENCES, RowData

CONDITIONING = 1e14
"""Cap on a limit row's weight in the condensed Newton matrix, relative to the smallest
curvature of the cost (``2 c_r dt^6`` in the condensed unknowns): the Newton matrices stay
within ~1e14 of singular. Much lower caps slow the interior point on long active arcs;
much higher ones (1e16) break the Cholesky factorisation."""

PAIRS = [(l1, l2) for l2 in range(4) for l1 in range(l2 + 1)]
"""The products of two taps of a window, in the band's order."""


class Condensed:
    """Operators of the condensed form: ``G`` maps the unknowns x (Nr, n) to the values
    (4, Nr, n) [SI] of all rows; row r of every family is a window over unknowns r-3 .. r
    (unknowns before 0 are the fixed ``q_0..q_2 = 0``)."""

    def __init__(self, data: RowData):
        self.nr, self.n = data.weight.shape[1:]
        self.base = (DIFFERENCES * data.problem.dt ** np.arange(4)[:, None]).T.copy()  # (tap, f)
        self.last = data.coef_last
        self.pairs = np.stack([self.base[l1] * self.base[l2] for l1, l2 in PAIRS], axis=1)
        self.pairs_last = np.stack([self.last[..., l1] * self.last[..., l2]
                                    for l1, l2 in PAIRS], axis=-1)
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

    def adjoint(self, y: Matrix, magnitude: bool = False) -> Matrix:
        """G^T y for row values y (4, Nr, n); shape (Nr, n). With ``magnitude``, |G|^T y
        (for y >= 0: the size of the terms that G^T sums, the scale of its rounding)."""
        n = self.n
        base, last = (np.abs(self.base), np.abs(self.last)) if magnitude else (self.base, self.last)
        t = (base @ y.reshape(4, -1)).reshape(4, self.nr, n)
        t[:, :, -1] = np.einsum("fil,fi->li", last, y[:, :, -1])
        out = np.zeros((self.nr, n + 3))
        for tap in range(4):
            out[:, tap:tap + n] += t[tap]
        return out[:, 3:]

    def normal_band(self, d: Matrix) -> Matrix:
        """Upper band (4, Nr n) of ``G^T diag(d) G`` (+1 on the pinned diagonal) for row
        weights d (4, Nr, n), the actuators stacked."""
        n = self.n
        p = (self.pairs.T @ d.reshape(4, -1)).reshape(len(PAIRS), self.nr, n)
        p[:, :, -1] = np.einsum("fip,fi->pi", self.pairs_last, d[:, :, -1])
        band = np.zeros((4, self.nr, n + 3))
        for k, (l1, l2) in enumerate(PAIRS):  # entry (r-3+l1, r-3+l2): band row 3+l1-l2
            band[3 + l1 - l2, :, l2:l2 + n] += p[k]
        band = band[:, :, 3:]
        for m in range(1, 4):  # entries whose row would precede the actuator's first unknown
            band[3 - m, :, :m] = 0.0
        band[3][self.pinned] += 1.0
        return np.ascontiguousarray(band.reshape(4, self.nr * n))


class CondensedNewton:
    """Newton directions of the interior point from ``G^T D G`` (banded Cholesky).

    Attributes:
        delta: Proximal dual regularisation per limited row family and actuator (L, Nr, 1):
            a limit row weighs at most ``1 / delta`` (see :data:`CONDITIONING`).
    """

    name = "condensed"

    def __init__(self, data: RowData, op: Condensed):
        self.op = op
        fam = np.array(data.limited, dtype=int)
        curvature = 2.0 * data.problem.cr[data.cols] * data.problem.dt ** 6
        self.delta = ((op.base[:, fam] ** 2).sum(0)[:, None, None]
                      / (CONDITIONING * curvature[None, :, None]))
        self._factor = np.zeros((4, 0))

    def factor(self, d: Matrix) -> int | None:
        """Factorise the Newton matrix for row weights d (4, Nr, n); return None, or the
        actuator (column of the data) whose matrix is not positive definite."""
        self._factor, info = band_kernels.cholesky(self.op.normal_band(d))
        return None if info == 0 else (info - 1) // self.op.n

    def direction(self, g: Matrix) -> Matrix:
        """Row values dy = G dx (4, Nr, n) of the step minimising ``1/2 dy^T D dy + g^T dy``."""
        op = self.op
        step = band_kernels.solve(self._factor, -op.adjoint(g).ravel()).reshape(op.nr, op.n)
        return op.apply(step)
