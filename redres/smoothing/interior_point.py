r"""Mehrotra predictor-corrector interior point for the smoothing QP, all actuators at once.

The iterate is the rows' values y (4, Nr, n) of :mod:`~redres.smoothing.qp_rows` (always a
motion of the dynamics: every step is), the slacks s and multipliers z of both sides of each
limited row: ``sign (y - bound) = s >= 0`` (sign +1 for the lower side, -1 for the upper),
``z >= 0``; unlimited sides are masked out. Each Newton step minimises a weighted sum of
squares of the rows' changes over the motions of the dynamics: a :class:`NewtonSystem`
does that linear algebra, either in the condensed form
(:class:`~redres.smoothing.condensed.CondensedNewton`, fast, fragile at small dt) or the
full-state form (:class:`~redres.smoothing.state_kkt.StateNewton`, robust); the iteration is
the same. Convergence is measured independently of the form: the reduced gradient is
``G^T grad`` of :class:`~redres.smoothing.condensed.Condensed` (a banded product).

A form may carry a proximal dual regularisation delta (the slack equations get ``+ delta
dz``), so a row's weight in the Newton matrix is ``z / (s + delta z) <= 1 / delta`` instead
of ``z / s``; should a factorisation fail, that actuator's delta is raised 100-fold and the
step redone. The term vanishes with dz: the fixed point is the exact KKT point.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from redres._typing import Matrix
from redres.exceptions import QPSubproblemFailed
from redres.smoothing.condensed import Condensed
from redres.smoothing.qp_rows import RowData

FLOOR = 1e-6
"""Floor of a family's largest multiplier in the active-set proposal of the interior point,
relative to ``J / scale`` (the multiplier whose limit, moved by its scale, changes J by J):
a family with no active row proposes none."""

STEP_TO_BOUNDARY = 0.995
"""Fraction of the step to the boundary of ``s, z >= 0`` that the interior point takes."""

SHORT_STEP = 0.6
"""A step below this fraction of the Newton step counts as short (see ``stall``)."""

EXHAUSTED = 1e-4
"""An actuator whose relative gap fell below this times the tolerance is done even if its
active-set proposal still changes (degenerate sides whose s and z both vanish flip; going on
only loses precision)."""

_TINY = 1e-300
_SIGN = np.array([1.0, -1.0])[:, None, None, None]  # lower side, upper side


class NewtonSystem(Protocol):
    """The linear algebra of one Newton step (see the module)."""

    name: str
    delta: Matrix  # (L, Nr, 1) proximal dual regularisation

    def factor(self, d: Matrix) -> int | None:
        """Factorise for row weights d (4, Nr, n); None, or an actuator whose matrix failed."""

    def direction(self, g: Matrix) -> Matrix:
        """Row changes dy (4, Nr, n) minimising ``1/2 dy^T D dy + g^T dy`` over motions."""


@dataclass(frozen=True)
class InteriorPointResult:
    """What :func:`interior_point` found.

    Attributes:
        active: Proposed active set (L, Nr, n) int8: +1 upper, -1 lower, 0 free.
        strength: The rows' multipliers, both sides summed (L, Nr, n).
        iterations: Iterations done.
        jerk: The last iterate's jerks (Nr, n) [m/s^3], optimal to the tolerance (unless
            ``failure``).
        failure: Why it stopped short of the tolerance (no convergence within the
            iterations, or a stall; the message names the actuator and the form), or "".
    """

    active: np.ndarray
    strength: Matrix
    iterations: int
    jerk: Matrix
    failure: str = ""


class _Sides:
    """The one-sided constraints of the limited rows, shape (2 sides, L, Nr, n)."""

    def __init__(self, data: RowData):
        bounds = np.stack([data.lower, data.upper])
        self.has = np.isfinite(bounds)
        self.mask = self.has.astype(float)
        self.bounds = np.where(self.has, bounds, 0.0)
        self.count = np.maximum(self.mask.sum((0, 1, 3)), 1.0)  # per actuator
        self.fam = np.array(data.limited, dtype=int)
        self.scale = data.scale

    def proposal(self, s: Matrix, z: Matrix, cost: np.ndarray) -> np.ndarray:
        """Sides proposed active: multiplier, relative to the largest of its family and
        actuator (at least :data:`FLOOR` ``J / scale``), above the slack relative to the
        family's scale (multipliers grow from ~0 at the entry of an active arc; inactive
        slacks are O(scale))."""
        largest = np.maximum((self.mask * z).max((0, 3), keepdims=True, initial=0.0),
                             FLOOR * cost[:, None] / self.scale)
        return self.has & (z / largest > s / self.scale)


def interior_point(data: RowData, newton: NewtonSystem, tolerance: float,
                   max_iterations: int, stall: int | None = None) -> InteriorPointResult:
    """Minimise J under the limits of ``data`` from zero jerk (infeasible start in s, z).

    An actuator is done when its relative gap and residuals are below ``tolerance`` and the
    active-set proposal (:meth:`_Sides.proposal`) did not change over the last iteration, or
    its gap is below :data:`EXHAUSTED` times that. The dual residual ``G^T grad`` is measured
    against the size of the terms it sums (``|G|^T |grad|``, multipliers of active limits
    included), the scale of its rounding: at small dt these terms are many orders above the
    cost's own gradient.

    Args:
        data: The QP's rows.
        newton: The Newton linear algebra (condensed or full-state form).
        tolerance: Relative duality gap, primal and dual residuals that end it.
        max_iterations: Bound on iterations.
        stall: Give up once an unfinished actuator's steps stayed below :data:`SHORT_STEP`
            this many iterations in a row (None: never).

    Returns:
        The proposal and the last iterate (with ``failure`` set where it did not converge).

    Raises:
        QPSubproblemFailed: A Newton matrix stayed singular (the message names the actuator
            and the form).
    """
    op = Condensed(data)
    nr, n = op.nr, op.n
    sides = _Sides(data)
    fam, mask, has, sign = sides.fam, sides.mask, sides.has, _SIGN
    names = [data.problem.names[i] for i in data.cols]
    delta = newton.delta.copy()
    two_w = 2.0 * data.weight
    y = np.zeros((4, nr, n))
    s = np.where(has, np.maximum(-sign * sides.bounds, 1e-2 * data.scale), 1.0)
    cost = (data.weight * data.target ** 2).sum((0, 2)) + data.constant
    z = np.where(has, (cost / sides.count)[:, None] / s, 1.0)
    dual_scale = np.maximum(np.abs(op.adjoint(two_w * data.target)).max(1), _TINY)
    done = np.zeros(nr, dtype=bool)
    on = np.zeros(has.shape, dtype=bool)
    short = np.zeros(nr, dtype=int)  # consecutive short steps
    failure = ""
    for it in range(1, max_iterations + 1):
        res = y - data.target
        grad = two_w * res
        r_p = mask * (sign * (y[fam] - sides.bounds) - s)
        grad[fam] -= (sign * mask * z).sum(0)
        gap = (mask * s * z).sum((0, 1, 3))
        cost = (data.weight * res ** 2).sum((0, 2)) + data.constant
        on, previous = sides.proposal(s, z, cost), on
        terms = dual_scale[:, None] + op.adjoint(np.abs(grad), magnitude=True)
        small = (((np.abs(r_p) / data.scale).max((0, 1, 3), initial=0.0) <= tolerance)
                 & ((np.abs(op.adjoint(grad)) / terms).max(1) <= tolerance))
        relative_gap = gap / np.maximum(cost, _TINY)
        done |= small & ((relative_gap <= tolerance) & ~(on != previous).any((0, 1, 3))
                         | (relative_gap <= EXHAUSTED * tolerance))
        if done.all():
            break
        weight = _factorise(newton, two_w, fam, mask, s, z, delta, names, it)
        step = _Step(newton, fam, mask, grad, r_p, s, z, weight)

        _, ds, dz = step.direction(0.0)
        a = _longest(s, z, ds, dz)[:, None]
        gap_aff = (mask * (s + a * ds) * (z + a * dz)).sum((0, 1, 3))
        target_gap = np.minimum(gap_aff / np.maximum(gap, _TINY), 1.0) ** 3 * gap / sides.count
        dy, ds, dz = step.direction(mask * (ds * dz - target_gap[:, None]))
        a = np.where(done, 0.0, STEP_TO_BOUNDARY * _longest(s, z, ds, dz))[:, None]
        short = np.where(~done & (a[:, 0] < SHORT_STEP), short + 1, 0)
        if stall is not None and short.max() >= stall:
            failure = (f"{names[int(np.argmax(short))]}: banded QP interior point ({newton.name} "
                       f"form) stalled: steps below {SHORT_STEP} of the way for {stall} "
                       f"iterations, at iteration {it}")
            break
        y += a * dy
        s += a * ds
        z += a * dz
    else:
        failure = (f"{names[int(np.argmin(done))]}: banded QP interior point ({newton.name} form) "
                   f"did not converge in {max_iterations} iterations")
    active = np.zeros(data.lower.shape, dtype=np.int8)
    active[on[1]] = 1
    active[on[0]] = -1
    return InteriorPointResult(active, (mask * z).sum(0), it, y[0], failure)


@dataclass(frozen=True)
class _Step:
    """The Newton equations of one iteration (the matrix factorised, the residuals)."""

    newton: NewtonSystem
    fam: np.ndarray
    mask: Matrix
    grad: Matrix
    r_p: Matrix
    s: Matrix
    z: Matrix
    weight: Matrix

    def direction(self, extra: Matrix | float) -> tuple[Matrix, Matrix, Matrix]:
        """Newton step (dy, ds, dz) of the row values, slacks and multipliers towards the
        complementarity ``s z = -extra``."""
        shifted = self.r_p + self.s + extra / self.z
        g = self.grad.copy()
        g[self.fam] += (_SIGN * self.weight * shifted).sum(0)
        d_y = self.newton.direction(g)
        d_z = -self.weight * (_SIGN * d_y[self.fam] + shifted)
        return d_y, -self.mask * (self.s + (extra + self.s * d_z) / self.z), d_z


def _factorise(newton: NewtonSystem, two_w: Matrix, fam: np.ndarray, mask: Matrix, s: Matrix,
               z: Matrix, delta: Matrix, names: list[str], it: int) -> Matrix:
    """Factorise the Newton matrix, raising an actuator's ``delta`` (in place) 100-fold where
    it fails, up to three tries; return the limit sides' weights in it."""
    failed = 0
    for _ in range(3):
        weight = mask * z / (s + delta * z)
        d = two_w.copy()
        d[fam] += weight.sum(0)
        found = newton.factor(d)
        if found is None:
            return weight
        failed = found
        delta[:, failed] *= 100.0
    raise QPSubproblemFailed(f"{names[failed]}: banded QP Newton matrix ({newton.name} form) "
                             f"singular at interior-point iteration {it}")


def _longest(s: Matrix, z: Matrix, ds: Matrix, dz: Matrix) -> np.ndarray:
    """Largest step in [0, 1] per actuator that keeps s, z >= 0."""
    with np.errstate(over="ignore"):
        ratio = np.minimum(s / np.maximum(-ds, _TINY), z / np.maximum(-dz, _TINY))
    return np.minimum(ratio.min((0, 1, 3), initial=1.0), 1.0)
