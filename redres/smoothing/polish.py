r"""The exact polish of the banded solve: the active set's KKT system, certified or repaired.

The interior point's proposal of the active set fixes every active limit at its side in the
full-state KKT system (:meth:`~redres.smoothing.state_kkt.StateKKT.solve`; there each limit
bounds one unknown, so an active one is a fixed value). The solution is then checked:
inactive limits hold and active limits' multipliers have the right sign. That is the KKT
certificate of the convex QP: the plan is the global optimum up to rounding, not up to an
interior-point tolerance. Where the check fails, limits are released or added one at a
time per family and actuator and the solve repeated (primal-dual active-set steps);
usually the first solve certifies.
"""

from __future__ import annotations

import numpy as np

from redres._typing import Matrix
from redres.exceptions import QPSubproblemFailed
from redres.smoothing.qp_rows import RowData
from redres.smoothing.state_kkt import StateKKT

SIGN_TOLERANCE = 1e-6
"""Multipliers of active limits may have the wrong sign by this much, relative to the
largest of their family and actuator, in the polish's KKT certificate: weakly active limits
carry multipliers of rounding size (costates sum terms like ``2 c_fa a(n)``), and such a
multiplier, freed, would lower J at second order only. A wrong active set has wrong-signed
multipliers of ordinary size."""

_TINY = 1e-300


def polish(data: RowData, active: np.ndarray, strength: Matrix, tolerance: float,
           max_solves: int, kkt: StateKKT | None = None) -> tuple[Matrix, np.ndarray, int]:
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
    kkt = kkt if kkt is not None else StateKKT(data)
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
            return kkt.jerks(sol), active, solve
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
