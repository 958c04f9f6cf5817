"""Public entry point: :func:`smooth` a redundancy reference (paper eqs. 3-9)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from redres._typing import Matrix
from redres.exceptions import InputError, NotWithinLimits, QPSubproblemFailed
from redres.smoothing.banded_qp import solve_banded_qp
from redres.smoothing.ddp import solve_ddp
from redres.smoothing.horizon_qp import solve_horizon_qp
from redres.smoothing.problem import Limits, SmoothingProblem, Weights

METHODS = ("ddp", "banded", "qp")


@dataclass(frozen=True)
class SmoothingResult:
    """A smoothed motion of the redundant actuators.

    Attributes:
        position: zeta [m], shape (n+1, Nr).
        velocity: v [m/s], shape (n+1, Nr).
        acceleration: a [m/s^2], shape (n+1, Nr).
        jerk: u [m/s^3], shape (n, Nr); the states are integrated from it exactly.
        cost: J of eq. 6 with every weight as given (the c_fa term of a hard a(n) = 0 is ~0).
        iterations: DDP backward passes on the fine grid ("ddp"), interior-point iterations
            plus full-state KKT solves ("banded"), or proxsuite iterations ("qp").
        method: What produced the plan: "ddp", "banded" or "qp" (asked for, or the
            fallback, see ``fallback``).
        converged: The solver reported convergence (DDP: KKT point or relative cost change
            below 1e-10; banded: KKT certificate; QP: proxsuite solved to its accuracy).
        active_fraction: Fraction of jerk samples on their box (jerk or acceleration limit).
        fallback: Why the asked method's plan was replaced, or "".
    """

    position: Matrix
    velocity: Matrix
    acceleration: Matrix
    jerk: Matrix
    cost: float
    iterations: int
    method: str
    converged: bool
    active_fraction: float
    fallback: str = ""


def smooth(reference: object, dt: float, weights: Weights | Mapping[str, object] | None = None,
           limits: Limits | Mapping[str, object] | None = None, method: str = "ddp",
           names: list[str] | tuple[str, ...] | None = None) -> SmoothingResult:
    """Smooth a reference of the redundant actuators under their limits.

    ``method="banded"`` solves the whole-horizon problem, all limits hard, exactly and in
    O(n) (:func:`~redres.smoothing.banded_qp.solve_banded_qp`). ``method="ddp"`` (default)
    then runs the DDP of :mod:`redres.smoothing.ddp` warm-started at that optimum: one
    backward pass certifies it and gives the plan (:func:`~redres.smoothing.ddp.solve_ddp`
    called the same way also returns the stage feedback gains). The DDP does not hold
    velocity or position limits: where one is active at the optimum, or the DDP plan
    breaks one (or does not converge), the certified banded plan is kept (``fallback``
    says so). Should the banded solve fail (it has not on any case tried: its full-state
    form is well conditioned at any dt), the DDP starts from its own coarse-to-fine guess
    where no velocity or position limit is finite, and the failure is raised otherwise: every
    path of ``"ddp"`` and ``"banded"`` takes time linear in n. ``method="qp"`` solves the
    whole-horizon QP with proxsuite (slow: ~1 min at n = 1000 with active limits, tens of
    seconds at n = 300 with dt = 0.25 ms; the independent cross-check).

    Args:
        reference: zeta_r [m], shape (n+1, Nr), sampled every dt.
        dt: Time step [s].
        weights: Cost weights (:class:`Weights`, or a dict of some of its fields such as
            ``{"cr": 1000.0}``); default the paper's Table 2.
        limits: Actuator limits (:class:`Limits`, or a dict such as ``{"jerk": 16.0}``);
            default none.
        method: "ddp", "banded" or "qp".
        names: Actuator names used in error messages.

    Returns:
        The smoothed motion.

    Raises:
        InputError: A reference that is not real numbers of shape (n+1, Nr) with n >= 1, or
            holds NaN or inf (named by sample, time and actuator); bad names; an unknown method.
        ConfigError: Invalid dt, weights or limits: not real numbers (strings and booleans
            are refused), the wrong shape, out of range (weights >= 0 and c_r > 0; jerk,
            acceleration and velocity limits > 0, inf or None for none; position lower <
            upper); the message names the field.
        NotWithinLimits: A limit cannot hold (the message names the actuator and the time).
        QPSubproblemFailed: The banded solve failed ("banded", or "ddp" with a velocity or
            position limit), or the proxsuite QP did ("qp"); the message names the actuator
            and the iteration or stage.
    """
    if method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {method!r}")
    problem = SmoothingProblem.build(reference, dt, weights, limits, names)
    jerk, iterations, method, converged, fallback = _plan(problem, method)
    jerk = np.clip(jerk, -problem.jerk, problem.jerk)
    traj = problem.integrate(jerk)
    problem.check_limits(traj)
    lower, upper, _, _ = problem.jerk_bounds(traj.acceleration[:-1])
    scale = 1e-9 * np.maximum(1.0, np.abs(jerk))
    on_box = (jerk >= upper - scale) | (jerk <= lower + scale)
    return SmoothingResult(traj.position, traj.velocity, traj.acceleration, traj.jerk,
                           problem.cost(traj), iterations, method, converged,
                           float(on_box.mean()), fallback)


_Plan = tuple[Matrix, int, str, bool, str]  # jerk, iterations, method, converged, fallback


def _plan(problem: SmoothingProblem, method: str) -> _Plan:
    """Run the asked method with its fallbacks (see :func:`smooth`)."""
    if method == "qp":
        qp = solve_horizon_qp(problem)
        return qp.jerk, qp.iterations, "qp", True, ""
    try:
        banded = solve_banded_qp(problem)
    except QPSubproblemFailed as err:
        if method == "banded" or problem.has_state_limits:
            raise  # no fallback of linear time holds velocity or position limits
        sol = solve_ddp(problem)
        return (sol.jerk, sol.iterations, "ddp", sol.converged,
                f"banded solve failed ({err}); DDP from its coarse-to-fine start")
    kept = (banded.jerk, banded.iterations + banded.polish_solves, "banded", True)
    unpolished = (f"; the exact polish failed ({banded.unpolished}): the full-state interior point's plan, optimal "
                  "to 1e-9" if banded.unpolished else "")
    if method == "banded":
        return *kept, unpolished.lstrip("; ")
    if banded.holds_state_limit:
        return *kept, ("a velocity or position limit is active at the optimum, which the DDP "
                       "does not hold: kept the banded whole-horizon plan" + unpolished)
    sol = solve_ddp(problem, warm_start=banded.jerk)
    if not (sol.converged and np.isfinite(sol.cost)):
        return *kept, (f"the DDP did not converge from the banded optimum (cost {sol.cost}); "
                       "kept the banded whole-horizon plan")
    if problem.has_state_limits:
        try:
            problem.check_limits(problem.integrate(sol.jerk))
        except NotWithinLimits as err:
            return *kept, f"DDP plan broke a limit ({err}); kept the banded whole-horizon plan"
    return sol.jerk, sol.iterations, "ddp", sol.converged, ""

