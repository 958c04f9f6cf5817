r"""A banded convex QP given by rows, and its primal-dual interior point (Mehrotra).

The QP over x (nx,) is a weighted sum of squares of affine rows under bounds on the rows::

    minimise   sum_i c_i (y_i - t_i)^2     with  y = b + C x
    subject to l_i <= y_i <= u_i           (+-inf: no bound)

Each row i touches at most T unknowns (``cols[i]``, ``vals[i]``), all within ``bandwidth``
of each other, so the Newton matrix ``C^T diag(d) C`` is banded: it is assembled for any
row weights d by one sparse product (:attr:`RowQP.band_map`, built once) and factorised by
LAPACK's banded Cholesky. No Python loop runs over rows or unknowns.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.sparse

from ..exceptions import QPSubproblemFailed

STEP_TO_BOUNDARY = 0.99
STALLED = 6
"""Iterations without a better KKT error after which the interior point stops (round-off:
the barrier weights of active rows grow many decades above the cost's)."""

ACCEPTED = 1e-7
"""Largest KKT error (relative dual residual, scaled primal residual, mean complementarity)
of an answer that counts as converged when the tolerance was not reached."""
"""Fraction of the step to the boundary of s, z >= 0 that the interior point takes."""


@dataclass
class RowQP:
    """The QP's rows (see the module); every array has one entry (or row) per QP row.

    Attributes:
        nx: Number of unknowns. bandwidth: Largest distance between two unknowns of a row.
        cols, vals: Unknowns (R, T) and coefficients (R, T) of each row (padding: coefficient 0).
        offset: b (R,). weight: c (R,) >= 0. target: t (R,). lower, upper: bounds (R,).
    """

    nx: int
    bandwidth: int
    cols: np.ndarray
    vals: np.ndarray
    offset: np.ndarray
    weight: np.ndarray
    target: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    band_map: scipy.sparse.csr_matrix | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.band_map is not None:
            return
        rows, taps = self.cols.shape
        first, second = np.meshgrid(np.arange(taps), np.arange(taps), indexing="ij")
        a, b = self.cols[:, first.ravel()], self.cols[:, second.ravel()]  # (R, T*T)
        keep = a >= b
        if np.any((a - b)[keep] > self.bandwidth):
            raise ValueError("a row touches unknowns farther apart than the bandwidth")
        products = self.vals[:, first.ravel()] * self.vals[:, second.ravel()]
        row = np.broadcast_to(np.arange(rows)[:, None], a.shape)
        self.band_map = scipy.sparse.csr_matrix(
            (products[keep], ((a - b)[keep] * self.nx + b[keep], row[keep])),
            shape=((self.bandwidth + 1) * self.nx, rows))

    def values(self, x: np.ndarray) -> np.ndarray:
        """The rows' values y = b + C x."""
        return self.offset + (self.vals * x[self.cols]).sum(1)

    def adjoint(self, y: np.ndarray) -> np.ndarray:
        """C^T y for row values y (R,)."""
        return np.bincount(self.cols.ravel(), (self.vals * y[:, None]).ravel(), minlength=self.nx)

    def band(self, d: np.ndarray) -> np.ndarray:
        """C^T diag(d) C in LAPACK's lower banded storage, shape (bandwidth + 1, nx)."""
        assert self.band_map is not None  # built at construction
        return (self.band_map @ d).reshape(self.bandwidth + 1, self.nx)

    def cost(self, x: np.ndarray) -> float:
        """The QP's objective at x."""
        return float((self.weight * (self.values(x) - self.target) ** 2).sum())


@dataclass(frozen=True)
class RowQPResult:
    """The interior point's answer.

    Attributes:
        x: The unknowns (the iterate of least KKT error). iterations: Iterations done.
        converged: Its KKT error is below :data:`ACCEPTED`. error: That KKT error.
        violation: Each row's distance outside its bounds at x (R,), scaled by the bound's magnitude.
    """

    x: np.ndarray
    iterations: int
    converged: bool
    violation: np.ndarray
    error: float


def solve_row_qp(qp: RowQP, tolerance: float = 1e-9, max_iterations: int = 80) -> RowQPResult:
    """Minimise the QP by Mehrotra's predictor-corrector from x = 0 (infeasible start).

    The bounded rows are scaled to bounds of order 1 first. It stops when the primal
    residual, the dual residual (relative to the gradient's terms) and the mean
    complementarity are below ``tolerance``; a QP whose bounds cannot hold does not
    converge (``converged`` False, ``violation`` says where).

    Raises:
        QPSubproblemFailed: The Newton matrix is not positive definite (no row weighs an unknown).
    """
    has_l, has_u = np.isfinite(qp.lower), np.isfinite(qp.upper)
    magnitude = np.maximum(np.where(has_l, np.abs(qp.lower - qp.offset), 0.0),
                           np.where(has_u, np.abs(qp.upper - qp.offset), 0.0))
    scale = np.where(has_l | has_u, np.maximum(magnitude, 1e-300), 1.0)
    assert qp.band_map is not None  # built at construction
    q = RowQP(qp.nx, qp.bandwidth, qp.cols, qp.vals / scale[:, None], qp.offset / scale, qp.weight * scale ** 2,
              qp.target / scale, np.where(has_l, qp.lower / scale, 0.0), np.where(has_u, qp.upper / scale, 0.0),
              scipy.sparse.csr_matrix(qp.band_map.multiply(1.0 / scale[None] ** 2)))
    m_l, m_u = has_l.astype(float), has_u.astype(float)
    count = max(m_l.sum() + m_u.sum(), 1.0)
    x = np.zeros(qp.nx)
    y = q.values(x)
    s_l = np.where(has_l, np.maximum(y - q.lower, 1.0), 1.0)
    s_u = np.where(has_u, np.maximum(q.upper - y, 1.0), 1.0)
    z_l, z_u = m_l.copy(), m_u.copy()
    two_c = 2.0 * q.weight
    best, iteration = (np.inf, x, 0), 0
    for iteration in range(1, max_iterations + 1):
        y = q.values(x)
        r_d = q.adjoint(two_c * (y - q.target) - (z_l - z_u))
        sizes = np.abs(two_c * (y - q.target)) + z_l + z_u
        terms = 1.0 + np.bincount(q.cols.ravel(), (np.abs(q.vals) * sizes[:, None]).ravel(), minlength=q.nx)
        r_l = m_l * (y - q.lower - s_l)
        r_u = m_u * (q.upper - y - s_u)
        mu = ((s_l * z_l * m_l).sum() + (s_u * z_u * m_u).sum()) / count
        error = max((np.abs(r_d) / terms).max(initial=0.0), np.abs(r_l).max(initial=0.0),
                    np.abs(r_u).max(initial=0.0), mu)
        if error < best[0]:
            best = (error, x, iteration)
        if error <= tolerance or iteration - best[2] >= STALLED:
            break
        d = two_c + m_l * z_l / s_l + m_u * z_u / s_u
        factor = _factor(q.band(d), iteration)

        direction = _Newton(q, factor, r_d, r_l, r_u, s_l, s_u, z_l, z_u, m_l, m_u).direction
        _, ds_l, ds_u, dz_l, dz_u = direction(-s_l * z_l, -s_u * z_u)
        alpha = _longest((s_l, s_u, z_l, z_u), (ds_l, ds_u, dz_l, dz_u))
        mu_affine = (((s_l + alpha * ds_l) * (z_l + alpha * dz_l) * m_l).sum()
                     + ((s_u + alpha * ds_u) * (z_u + alpha * dz_u) * m_u).sum()) / count
        sigma = min(mu_affine / mu, 1.0) ** 3 if mu > 0 else 0.0
        dx, ds_l, ds_u, dz_l, dz_u = direction(sigma * mu - s_l * z_l - ds_l * dz_l,
                                               sigma * mu - s_u * z_u - ds_u * dz_u)
        alpha = STEP_TO_BOUNDARY * _longest((s_l, s_u, z_l, z_u), (ds_l, ds_u, dz_l, dz_u))
        x = x + alpha * dx
        s_l, s_u = np.where(has_l, s_l + alpha * ds_l, 1.0), np.where(has_u, s_u + alpha * ds_u, 1.0)
        z_l, z_u = np.where(has_l, z_l + alpha * dz_l, 0.0), np.where(has_u, z_u + alpha * dz_u, 0.0)
    error, x, _ = best
    y = q.values(x)
    violation = np.maximum(np.where(has_l, q.lower - y, 0.0), np.where(has_u, y - q.upper, 0.0))
    return RowQPResult(x, iteration, bool(error <= ACCEPTED), np.maximum(violation, 0.0), float(error))


@dataclass(frozen=True)
class _Newton:
    """The Newton equations of one interior-point iteration (factor, residuals, slacks, multipliers)."""

    qp: RowQP
    factor: np.ndarray
    r_d: np.ndarray
    r_l: np.ndarray
    r_u: np.ndarray
    s_l: np.ndarray
    s_u: np.ndarray
    z_l: np.ndarray
    z_u: np.ndarray
    m_l: np.ndarray
    m_u: np.ndarray

    def direction(self, c_l: np.ndarray, c_u: np.ndarray) -> tuple[np.ndarray, ...]:
        """(dx, ds_l, ds_u, dz_l, dz_u) towards the complementarities s z + (z ds + s dz) = s z + c."""
        q, m_l, m_u = self.qp, self.m_l, self.m_u
        rhs = -self.r_d + q.adjoint(m_l * (c_l - self.z_l * self.r_l) / self.s_l
                                    - m_u * (c_u - self.z_u * self.r_u) / self.s_u)
        dx = scipy.linalg.cho_solve_banded((self.factor, True), rhs)
        c_dx = q.values(dx) - q.offset
        ds_l, ds_u = m_l * (c_dx + self.r_l), m_u * (self.r_u - c_dx)
        return (dx, ds_l, ds_u, m_l * (c_l - self.z_l * ds_l) / self.s_l,
                m_u * (c_u - self.z_u * ds_u) / self.s_u)


def _factor(band: np.ndarray, iteration: int) -> np.ndarray:
    """Banded Cholesky factor of the Newton matrix; where round-off makes it indefinite (barrier
    weights many decades above the cost's), its diagonal is raised by 1e-14, then 1e-12 and
    1e-10 of its largest (a slightly damped step, which the iteration corrects).

    Raises:
        QPSubproblemFailed: It stays indefinite.
    """
    for shift in (0.0, 1e-14, 1e-12, 1e-10):
        shifted = band.copy()
        shifted[0] += shift * band[0].max()
        try:
            return scipy.linalg.cholesky_banded(shifted, lower=True)
        except np.linalg.LinAlgError:
            continue
    raise QPSubproblemFailed(f"null-space smoothing: the interior point's Newton matrix is not positive definite "
                             f"at iteration {iteration}")


def _longest(values: tuple[np.ndarray, ...], steps: tuple[np.ndarray, ...]) -> float:
    """Largest step in [0, 1] that keeps every array of ``values`` >= 0 along ``steps``."""
    longest = 1.0
    for value, step in zip(values, steps):
        falling = step < 0
        if falling.any():
            longest = min(longest, float((-value[falling] / step[falling]).min()))
    return longest
