r"""Exact whole-horizon solution of the smoothing problem with O(n) banded linear algebra.

Per actuator the problem (eqs. 3-9, every limit hard, a hard ``a(n) = 0`` an equality) is
one convex QP over the horizon; the actuators are independent and their blocks are stacked
into one band. Its jobs, one module each:

- :mod:`~redres.smoothing.qp_rows`: the QP as weighted rows of difference forms, each limit
  bounding one row;
- :mod:`~redres.smoothing.interior_point`: Mehrotra predictor-corrector on those rows, with
  the Newton linear algebra of either
- :mod:`~redres.smoothing.condensed` (the positions alone, banded Cholesky of bandwidth 3:
  fast, but its Newton matrix spans ``~1 / (c_r dt^6)``, which stalls it at small dt) or
- :mod:`~redres.smoothing.state_kkt` (per stage ``zeta, v, a, u`` and the dynamics'
  multipliers, banded LU of bandwidths 4: ~4x the time per iteration, well conditioned at
  any dt and any active set);
- :mod:`~redres.smoothing.polish`: the exact solve for the proposed active set and its KKT
  certificate.

This module runs them: the condensed interior point within :data:`CONDENSED_ITERATIONS`;
should it fail or stall (:data:`CONDENSED_STALL`), or its proposal not certify, the full-state interior point (time
still linear in n: every form is banded). The polish then certifies the full-state proposal,
or, where the optimum's active limits are dependent (bang-bang chains between fixed
accelerations and velocities; round limits do it, e.g. the 3PRRR's 16 m/s^3, 0.8 m/s^2 and
0.2 m/s, where a carriage reaches 0.2 m/s after 0.05 + 0.2 + 0.05 s exactly), the
full-state interior point's last iterate is the plan: optimal to ``tolerance`` with every
limit held, ``unpolished`` saying why the exact solve was not used.

Degenerate optima: where J does not depend on some jerk (``c_fa = 0`` soft, or
``c_a = c_fv = 0``) a negligible tie-break picks the smallest one (see
:func:`~redres.smoothing.qp_rows.row_data`); dependent active limits of bang-bang chains are
thinned in the polish (see :meth:`~redres.smoothing.state_kkt.StateKKT.independent`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from redres._typing import Matrix
from redres.exceptions import QPSubproblemFailed
from redres.smoothing.condensed import Condensed, CondensedNewton
from redres.smoothing.interior_point import interior_point
from redres.smoothing.polish import polish
from redres.smoothing.problem import SmoothingProblem, Trajectory
from redres.smoothing.qp_rows import FAMILIES, RowData, row_data
from redres.smoothing.state_kkt import StateKKT, StateNewton

CONDENSED_ITERATIONS = 30
"""Iterations the condensed interior point gets before the full-state one takes over (where
it converges it takes 13-23 on the bundled tasks; where it stalls it would take hundreds)."""

CONDENSED_STALL = 8
"""The condensed interior point is left after this many short steps in a row (see
:func:`~redres.smoothing.interior_point.interior_point`): where it converges, 4 at most on
the bundled task at dt = 1-4 ms; where it stalls (dt <= 0.5 ms), every step from the 3rd-9th
on is below 0.6."""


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
        unpolished: Why the exact polish failed, if it did (then ``jerk`` is the full-state
            interior point's last iterate, optimal to its tolerance, not exact); "" otherwise.
        form: The Newton form of the interior point whose proposal (or iterate) gave the
            plan: "condensed" or "full-state" ("" where no actuator needed one).
        notes: Why the condensed form was left, per occasion ("" if it was not).
    """

    jerk: Matrix
    trajectory: Trajectory
    cost: float
    active: dict[str, np.ndarray]
    iterations: int
    polish_solves: int
    unpolished: str = ""
    form: str = ""
    notes: str = ""

    @property
    def holds_state_limit(self) -> bool:
        """True if a velocity or position limit is active at the optimum."""
        return bool(np.any(self.active["velocity"]) or np.any(self.active["position"]))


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
    data = row_data(problem, np.arange(nr), positions)
    # Zero jerk is optimal for a reference at rest.
    at_rest = (data.weight * data.target ** 2).sum((0, 2)) + data.constant == 0.0
    cols = np.flatnonzero(~at_rest)
    if not cols.size:
        traj = problem.integrate(jerk)
        return BandedQPSolution(jerk, traj, problem.cost(traj), active, 0, 0)
    data = data if cols.size == nr else row_data(problem, cols, positions)
    found = _optimise(data, tolerance, max_iterations, max_polish)
    jerk[:, cols] = found.jerk.T
    for j, f in enumerate(data.limited):
        active[FAMILIES[f]][:, cols] = found.active[j].T
    traj = problem.integrate(jerk)
    return BandedQPSolution(jerk, traj, problem.cost(traj), active, found.iterations,
                            found.solves, found.unpolished, found.form, found.notes)


@dataclass(frozen=True)
class _Found:
    """The plan of :func:`_optimise` for the actuators of its data."""

    jerk: Matrix
    active: np.ndarray
    iterations: int
    solves: int
    form: str
    unpolished: str = ""
    notes: str = ""


def _optimise(data: RowData, tolerance: float, max_iterations: int, max_polish: int) -> _Found:
    """The condensed interior point and its polish, else the full-state ones (see the module)."""
    kkt = StateKKT(data)
    iterations = solves = 0
    try:
        fast = interior_point(data, CondensedNewton(data, Condensed(data)), tolerance,
                              min(CONDENSED_ITERATIONS, max_iterations), CONDENSED_STALL)
        iterations = fast.iterations
        if fast.failure:
            raise QPSubproblemFailed(fast.failure)
        u, certified, solves = polish(data, fast.active, fast.strength, tolerance, max_polish, kkt)
        return _Found(u, certified, iterations, solves, "condensed")
    except QPSubproblemFailed as error:
        note = f"condensed form: {error}"
    robust = interior_point(data, StateNewton(data, kkt), tolerance, max_iterations)
    if robust.failure:
        raise QPSubproblemFailed(robust.failure)
    iterations += robust.iterations
    try:
        u, certified, more = polish(data, robust.active, robust.strength, tolerance, max_polish, kkt)
    except QPSubproblemFailed as error:  # dependent active limits: the interior point's plan
        return _Found(robust.jerk, robust.active, iterations, solves, "full-state", str(error), note)
    return _Found(u, certified, iterations, solves + more, "full-state", "", note)
