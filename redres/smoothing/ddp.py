r"""Control-limited DDP for the smoothing problem, vectorised over actuators.

The problem is linear-quadratic, so the DDP's backward pass is an exact Riccati recursion.
It runs on the augmented state ``[zeta, v, a, 1]`` (value ``V(x) = 1/2 x^T P x``, P packed
to its 10 upper entries) for all Nr actuators at once: a Python loop over the n stages,
each step ~15 numpy operations on (Nr, .) arrays. At stage k the stage QP

.. math:: \min_u Q_k(\bar x_k, u)\quad \text{s.t.}\quad \max(-j, (-A_{k+1}-a_k)/dt)
          \le u \le \min(j, (A_{k+1}-a_k)/dt)

(jerk limit j; acceleration tube A, see
:attr:`~redres.smoothing.problem.SmoothingProblem.acceleration_tube`) is solved at the
nominal state by a :class:`~redres.smoothing.box_qp.StageBoxQP` (exact clamp by default,
or proxsuite). Its active set fixes the stage's law: a free input takes the Riccati
gains; an input on its jerk bound is constant (zero feedback gain, as in Tassa et al. 2014);
an input on its acceleration bound is ``u = (+-A_{k+1} - a_k)/dt``, whose gain is the
bound's derivative, so the value function stays exact. The hard terminal condition
``a(n) = 0`` is the tube value ``A_n = 0``: stage n-1 is pinned to ``u = -a_{n-1}/dt``,
folded into V_{n-1}, and the tube keeps it within the jerk limit at all earlier stages.

Iterations. Each iteration is one backward pass at the current nominal trajectory and one
full-step forward pass of the resulting affine policy, not clamped: the new nominal is the
exact optimum for the active set the stage QPs chose (a Newton step of the KKT system,
i.e. a primal-dual active-set step: stages whose input leaves its box become active at the
next backward pass, active stages whose multiplier changes sign are released). When the
active set repeats, the nominal is a fixed point of every stage QP, hence a KKT point of
the convex problem: the global optimum, not an approximation. The iteration also stops
when the nominal is feasible and its cost changes by less than ``tolerance`` relatively.
Honest limits: on bang-bang jerk arcs the active set grows by about one knot per end per
iteration (the cost has no jerk term, so the Newton step is not mesh independent): from
zero jerk the paper-like benchmark (n = 1000, 11 % of jerks on the bound) needs 23
iterations. The coarse-to-fine warm start of :func:`solve_ddp` brings that to ~8-10 fine
iterations at any n (time linear in n). A backward pass costs ~50 us per stage on the
2-core benchmark machine (numpy's per-call overhead on (Nr, .) arrays dominates; a pass is
~35 calls), so n = 1000 takes ~0.5-0.9 s there, not tens of milliseconds. Warm-started at
the exact optimum of :func:`~redres.smoothing.banded_qp.solve_banded_qp`, one pass
(~50 ms at n = 1000) confirms it and yields the policy. Should the
active set cycle, the solver goes on with classic box-DDP iterations (forward pass
clamped to the box at the actual state, backtracking line search on the cost,
Levenberg-Marquardt regularisation of Q_uu), which decrease the cost monotonically.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from redres._typing import Matrix
from redres.smoothing.box_qp import ClampBoxQP, StageBoxQP
from redres.smoothing.problem import SmoothingProblem

_IU, _JU = np.triu_indices(4)


def _packing(dt: float) -> tuple[Matrix, Matrix, Matrix, Matrix]:
    """Linear maps of the packed Riccati step for the Euler triple integrator.

    Returns:
        ``(W, S, A, B)``: W maps packed P (10) to [packed A^T P A (10), A^T P B (4), B^T P B];
        S maps a flattened 4x4 outer product M to packed (M + M^T); A, B the augmented
        dynamics.
    """
    a = np.eye(4)
    a[0, 1] = a[1, 2] = dt
    b = np.array([0.0, 0.0, dt, 0.0])
    w = np.zeros((10, 15))
    for i in range(10):
        p = np.zeros((4, 4))
        p[_IU[i], _JU[i]] = p[_JU[i], _IU[i]] = 1.0
        w[i, :10] = (a.T @ p @ a)[_IU, _JU]
        w[i, 10:14] = a.T @ p @ b
        w[i, 14] = b @ p @ b
    s = np.zeros((16, 10))
    for c, (row, col) in enumerate(zip(_IU, _JU)):
        s[4 * row + col, c] += 1.0
        s[4 * col + row, c] += 1.0
    return w, s, a, b


def _stage_cost(problem: SmoothingProblem) -> tuple[Matrix, Matrix]:
    """Packed Hessians of the running costs, shape (n, Nr, 15), and the terminal, (Nr, 10)."""
    n, nr = problem.n, problem.nr
    ref = problem.reference
    full = np.zeros((n + 1, nr, 4, 4))
    full[..., 0, 0] = 2 * problem.cr
    full[..., 0, 3] = full[..., 3, 0] = -2 * problem.cr * ref
    full[..., 3, 3] = 2 * problem.cr * ref ** 2
    full[:n, :, 2, 2] = 2 * problem.ca
    full[n, :, 1, 1] = 2 * problem.cfv
    full[n, :, 2, 2] = np.where(problem.hard_terminal, 0.0, 2 * problem.cfa)
    packed = full[..., _IU, _JU]
    running = np.zeros((n, nr, 15))
    running[..., :10] = packed[:n]
    return running, packed[n]


@dataclass(frozen=True)
class DDPSolution:
    """What :func:`solve_ddp` found.

    Attributes:
        jerk: The optimal jerks [m/s^3], shape (n, Nr).
        policy: The final affine policy, ``u_k = policy[k, i] . [zeta, v, a, 1]``,
            shape (n, Nr, 4) (feedback gains and feedforward of the last backward pass).
        on_upper, on_lower: Active sets of the stage QPs, bool, shape (n, Nr).
        cost: J of the returned jerks (recomputed from the forward pass).
        iterations: Backward passes done.
        converged: The active set repeated (KKT point) or the relative cost change fell
            below the tolerance on a feasible nominal.
        costs: Cost after each iteration.
        coarse_iterations: Backward passes spent on the coarse levels of the warm start.
    """

    jerk: Matrix
    policy: Matrix
    on_upper: np.ndarray
    on_lower: np.ndarray
    cost: float
    iterations: int
    converged: bool
    costs: tuple[float, ...]
    coarse_iterations: int = 0


class _Solver:
    """The DDP iterations on one problem (arrays shared by the passes)."""

    def __init__(self, problem: SmoothingProblem, stage_qp: StageBoxQP):
        self.p = problem
        self.qp = stage_qp
        self.n, self.nr, self.h = problem.n, problem.nr, problem.dt
        self.w, self.s, self.a, self.b = _packing(self.h)
        self.running, self.terminal = _stage_cost(problem)
        self.tube_next = problem.acceleration_tube[1:]
        self.x0 = np.zeros((self.nr, 4))
        self.x0[:, 0] = problem.reference[0]
        self.x0[:, 3] = 1.0
        self.last_quu = np.ones((self.n, self.nr))

    def bounds(self, x: Matrix) -> tuple[Matrix, Matrix, Matrix, Matrix, np.ndarray]:
        """Jerk box and its laws at the states x (n, Nr, 4).

        Where an infeasible nominal makes the box empty, the acceleration side wins for both
        sides (its law brings a back into the tube).

        Returns:
            ``(lower, upper, law_lower, law_upper, pinned)``; laws of shape (n, Nr, 4);
            ``pinned`` (n, Nr) marks boxes that are one point (e.g. stage n-1 under a(n) = 0,
            or a jerk bound meeting the tube): the stage QP still picks the side whose
            multiplier is positive, and a point box with no curvature takes its upper law.
        """
        lower, upper, lower_acc, upper_acc = self.p.jerk_bounds(x[:, :, 2])
        laws = []
        for sign, is_acc in ((-1.0, lower_acc), (1.0, upper_acc)):
            law = np.zeros(x.shape[:2] + (4,))
            law[..., 2] = np.where(is_acc, -1.0 / self.h, 0.0)
            with np.errstate(invalid="ignore"):
                law[..., 3] = np.where(is_acc, sign * self.tube_next / self.h, sign * self.p.jerk)
            laws.append(law)
        law_lo, law_up = laws
        empty = lower > upper
        to_lower = (empty & lower_acc)[..., None]
        to_upper = (empty & ~lower_acc)[..., None]
        upper = np.where(empty & lower_acc, lower, upper)
        lower = np.where(empty & ~lower_acc, upper, lower)
        law_up, law_lo = np.where(to_lower, law_lo, law_up), np.where(to_upper, law_up, law_lo)
        return lower, upper, law_lo, law_up, lower >= upper

    def backward(self, x: Matrix, reg: float) -> tuple[Matrix, Matrix, np.ndarray, np.ndarray]:
        """Riccati pass with the stage QPs solved at the nominal states x (n+1, Nr, 4).

        Args:
            x: Nominal augmented states.
            reg: Levenberg-Marquardt term added to Q_uu for the free gains.

        Returns:
            ``(policy, free_policy, on_upper, on_lower)``: the stage laws (n, Nr, 4), the
            unconstrained gains (n, Nr, 4) and the active sets (n, Nr).
        """
        n, nr = self.n, self.nr
        lower, upper, law_lo, law_up, pinned = self.bounds(x[:n])
        policy = np.empty((n, nr, 4))
        free_policy = np.empty((n, nr, 4))
        on_up = np.empty((n, nr), dtype=bool)
        on_lo = np.empty((n, nr), dtype=bool)
        quus = np.empty((n, nr))
        w, s, qp, running = self.w, self.s, self.qp, self.running
        y = self.terminal.copy()
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for k in range(n - 1, -1, -1):
                q_all = y @ w
                q_all += running[k]
                q = q_all[:, 10:14]
                quu = q_all[:, 14]
                up, lo = qp.solve(quu + reg, np.vecdot(q, x[k]), lower[k], upper[k], k)
                up |= pinned[k] & ~lo
                kf = q * (-1.0 / (quu + reg))[:, None]
                gain = np.where(up[:, None], law_up[k], np.where(lo[:, None], law_lo[k], kf))
                t = q + (0.5 * quu)[:, None] * gain
                y = q_all[:, :10] + (t[:, :, None] * gain[:, None, :]).reshape(nr, 16) @ s
                policy[k], free_policy[k], on_up[k], on_lo[k], quus[k] = gain, kf, up, lo, quu
        self.last_quu = quus
        return policy, free_policy, on_up, on_lo

    def rollout(self, policy: Matrix) -> Matrix:
        """States (n+1, Nr, 4) under the affine policy, not clamped."""
        closed = self.a + self.b[:, None] * policy[:, :, None, :]
        x = np.empty((self.n + 1, self.nr, 4, 1))
        x[0, :, :, 0] = self.x0
        for k in range(self.n):
            np.matmul(closed[k], x[k], out=x[k + 1])
        return x[..., 0]

    def clamped_rollout(self, free_policy: Matrix, offset: Matrix) -> tuple[Matrix, Matrix]:
        """Box-DDP forward pass: ``u = clamp(K x + offset)`` to the box at the actual state.

        Returns:
            States (n+1, Nr, 4) and jerks (n, Nr).
        """
        n, h, jerk, tube = self.n, self.h, self.p.jerk, self.tube_next
        x = np.empty((n + 1, self.nr, 4))
        u = np.empty((n, self.nr))
        x[0] = self.x0
        with np.errstate(invalid="ignore"):
            for k in range(n):
                xk = x[k]
                acc = xk[:, 2]
                uk = (free_policy[k] * xk).sum(1) + offset[k]
                hi = np.minimum(jerk, (tube[k] - acc) / h)
                lo = np.maximum(-jerk, (-tube[k] - acc) / h)
                uk = np.fmin(np.fmax(uk, lo), hi)  # fmax/fmin: a pinned stage has no free gain
                u[k] = uk
                x[k + 1] = xk @ self.a.T
                x[k + 1, :, 2] += h * uk
        return x, u

    def cost(self, x: Matrix) -> float:
        """J of a state trajectory (n+1, Nr, 4)."""
        p = self.p
        err = p.reference - x[..., 0]
        acc = x[..., 2]
        running = (p.cr * err[:-1] ** 2 + p.ca * acc[:-1] ** 2).sum()
        return float(running + (p.cr * err[-1] ** 2 + p.cfv * x[-1, :, 1] ** 2
                                + p.cfa * acc[-1] ** 2).sum())

    def violation(self, x: Matrix, u: Matrix) -> float:
        """Largest excess [m/s^3] of a jerk over the box at its state."""
        lower, upper, _, _ = self.p.jerk_bounds(x[:-1, :, 2])
        return float(np.max(np.maximum(u - upper, lower - u)))


COARSENING = 4
"""Ratio of time steps between two levels of the coarse-to-fine warm start."""
COARSEST = 64
"""Horizons shorter than ``COARSENING * COARSEST`` stages are solved from zero jerk."""


def _coarse_problem(problem: SmoothingProblem) -> SmoothingProblem:
    """The same motion on a grid COARSENING times coarser (running weights scaled by the
    step ratio so that the sums approximate the same integrals)."""
    n, dt = problem.n, problem.dt
    n_c = -(-n // COARSENING)
    dt_c = n * dt / n_c
    pos = np.arange(n_c + 1) * (n / n_c)
    i0 = np.minimum(pos.astype(int), n - 1)
    frac = (pos - i0)[:, None]
    ref = problem.reference[i0] * (1.0 - frac) + problem.reference[i0 + 1] * frac
    ratio = dt_c / dt
    return SmoothingProblem(ref, dt_c, problem.cr * ratio, problem.ca * ratio, problem.cfv,
                            problem.cfa, problem.jerk, problem.acceleration, problem.velocity,
                            problem.position_lower, problem.position_upper, problem.names)


def solve_ddp(problem: SmoothingProblem, stage_qp: StageBoxQP | None = None,
              max_iterations: int = 1000, tolerance: float = 1e-10,
              feasibility: float = 1e-9, coarse_to_fine: bool = True,
              warm_start: Matrix | None = None) -> DDPSolution:
    """Minimise J under the jerk limits, the acceleration limits and a hard a(n) = 0.

    Velocity and position limits are not held here (see
    :func:`redres.smoothing.smooth`).

    Warm start (``coarse_to_fine``): the same motion is first solved, recursively, on a grid
    4x coarser; its jerks, held over the fine steps and clamped to the fine box, are the
    first nominal. Active arcs then start within a few knots of their place, so the fine
    level needs a few iterations instead of one per knot of arc growth; the coarse levels
    cost 1/4 + 1/16 + ... of a fine pass each. The result is the fine problem's optimum
    either way (the warm start only changes the first nominal).

    Warm start from given jerks (``warm_start``, e.g. the exact optimum of
    :func:`~redres.smoothing.banded_qp.solve_banded_qp`): they, clipped to the jerk limit,
    are the first nominal, and the coarse levels are skipped. From the optimum one backward
    pass reproduces its active set and the rollout of its policy changes the cost by
    rounding only, so the DDP stops after that pass by its relative-cost test (the
    active-set-repeat test would take a second pass); its policy holds the optimum's
    feedback gains.

    Args:
        problem: The smoothing problem.
        stage_qp: Stage box-QP solver; default :class:`ClampBoxQP` (exact).
        max_iterations: Bound on backward passes on this level.
        tolerance: Relative cost change |dJ| <= tolerance |J| that ends the iterations
            (together with a feasible nominal).
        feasibility: Allowed jerk-box excess [m/s^3] of a nominal counted as feasible.
        coarse_to_fine: Use the coarse-grid warm start (else start from zero jerk); ignored
            with ``warm_start``.
        warm_start: First nominal jerks [m/s^3], shape (n, Nr).

    Returns:
        The solution; ``coarse_iterations`` counts the passes of the coarser levels.

    Raises:
        ValueError: ``warm_start`` has the wrong shape.
        QPSubproblemFailed: A stage QP could not be solved (proxsuite only).
    """
    qp = stage_qp if stage_qp is not None else ClampBoxQP()
    sol = _Solver(problem, qp)
    n, nr = problem.n, problem.nr
    coarse_iterations = 0
    if warm_start is not None:
        if np.shape(warm_start) != (n, nr):
            raise ValueError(f"warm_start: expected jerks of shape {(n, nr)}, "
                             f"got {np.shape(warm_start)}")
        u = np.clip(np.asarray(warm_start, dtype=float), -problem.jerk, problem.jerk)
        traj = problem.integrate(u)
        x = np.stack([traj.position, traj.velocity, traj.acceleration,
                      np.ones_like(traj.position)], axis=-1)
    elif coarse_to_fine and n >= COARSENING * COARSEST:
        coarse = solve_ddp(_coarse_problem(problem), qp, max_iterations, tolerance,
                           feasibility, True)
        coarse_iterations = coarse.iterations + coarse.coarse_iterations
        n_c = coarse.jerk.shape[0]
        held = coarse.jerk[np.minimum(np.arange(n) * n_c // n, n_c - 1)]
        x, u = sol.clamped_rollout(np.zeros((n, nr, 4)), held)
    else:
        x = sol.rollout(np.zeros((n, nr, 4)))
        u = np.zeros((n, nr))
    cost = sol.cost(x)
    costs: list[float] = []
    seen: set[bytes] = set()
    previous: bytes | None = None
    converged = False
    it = 0
    while it < max_iterations:
        it += 1
        policy, free, on_up, on_lo = sol.backward(x, 0.0)
        on_acc = (on_up | on_lo) & (policy[..., 2] != 0.0)  # which bound: jerk or tube
        key = np.packbits(np.concatenate([on_up, on_lo, on_acc])).tobytes()
        if key == previous:  # same laws as the last pass: the nominal is a KKT point
            converged = True
            break
        if key in seen:  # the active set cycles: go on monotonically
            x, u = sol.clamped_rollout(free, np.zeros_like(u))
            cost = sol.cost(x)
            break
        seen.add(key)
        previous = key
        x = sol.rollout(policy)
        u = (policy * x[:-1]).sum(-1)
        new_cost = sol.cost(x)
        costs.append(new_cost)
        change = abs(cost - new_cost)
        cost = new_cost
        if sol.violation(x, u) <= feasibility and change <= tolerance * abs(new_cost):
            converged = True
            break
    if not converged:
        x, u, policy, on_up, on_lo, cost, it, converged = _monotone(
            sol, x, u, cost, it, max_iterations, tolerance, costs)
    return DDPSolution(u, policy, on_up, on_lo, cost, it, converged, tuple(costs),
                       coarse_iterations)


def _monotone(sol: _Solver, x: Matrix, u: Matrix, cost: float, it: int, max_iterations: int,
              tolerance: float, costs: list[float]
              ) -> tuple[Matrix, Matrix, Matrix, np.ndarray, np.ndarray, float, int, bool]:
    """Classic box-DDP iterations from a nominal (x, u): forward pass clamped to the box at
    the actual state, backtracking line search, Levenberg-Marquardt regularisation."""
    if sol.violation(x, u) > 0.0:  # start from a feasible nominal
        _, free, _, _ = sol.backward(x, 0.0)
        x, u = sol.clamped_rollout(free, np.zeros_like(u))
        cost = sol.cost(x)
    reg = 0.0
    policy, free, on_up, on_lo = sol.backward(x, reg)  # defined even if no iteration is left
    while it < max_iterations:
        it += 1
        policy, free, on_up, on_lo = sol.backward(x, reg)
        step = (free * x[:-1]).sum(-1) - u
        for alpha in (1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125):
            x_new, u_new = sol.clamped_rollout(free, (alpha - 1.0) * step)
            new_cost = sol.cost(x_new)
            if new_cost < cost:
                break
        else:
            reg = max(10.0 * reg, 1e-9 * float(np.mean(sol.last_quu)))
            if reg > 1e6 * float(np.mean(sol.last_quu)):
                return x, u, policy, on_up, on_lo, cost, it, False
            continue
        reg /= 10.0
        change = cost - new_cost
        x, u, cost = x_new, u_new, new_cost
        costs.append(cost)
        if change <= tolerance * abs(cost):
            return x, u, policy, on_up, on_lo, cost, it, True
    return x, u, policy, on_up, on_lo, cost, it, False
