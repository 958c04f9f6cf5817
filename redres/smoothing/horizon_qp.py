"""The whole-horizon QP: the smoothing problem as one sparse QP, solved by proxsuite.

Per actuator (the problem separates) the variables are ``[zeta_0..n, v_0..n, a_0..n,
u_0..n-1]``; the initial state, the Euler dynamics and, for a hard terminal weight,
``a(n) = 0`` are equalities; the jerk, acceleration, velocity and position limits are
inequalities, all hard. The acceleration limit is the plain one (not the reachability
tube the DDP uses: the tube is implied by the jerk limit and a(n) = 0), which makes the QP
an independent cross-check of the DDP. ``proxsuite.proxqp.sparse`` is slow on this
structure (seconds at n = 1000 with active bounds); use it for checks and for the state
limits the DDP does not hold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from redres._typing import Matrix
from redres.exceptions import QPSubproblemFailed
from redres.smoothing.problem import SmoothingProblem


@dataclass(frozen=True)
class HorizonQPSolution:
    """What :func:`solve_horizon_qp` found.

    Attributes:
        jerk: Jerks [m/s^3], shape (n, Nr).
        iterations: proxsuite iterations, summed over actuators.
    """

    jerk: Matrix
    iterations: int


def _actuator_qp(problem: SmoothingProblem, i: int):
    """Sparse data ``(H, g, A, b, C, l, u)`` of actuator i's QP."""
    import scipy.sparse as sp  # here: a plan does not need scipy (its import costs start-up time)

    n, h = problem.n, problem.dt
    nz = n + 1
    iz, iv, ia, iu = 0, nz, 2 * nz, 3 * nz
    nvar = 3 * nz + n
    hard = bool(problem.hard_terminal[i])
    diag = np.zeros(nvar)
    diag[iz:iz + nz] = 2 * problem.cr[i]
    diag[ia:ia + n] = 2 * problem.ca[i]
    diag[iv + n] = 2 * problem.cfv[i]
    diag[ia + n] = 0.0 if hard else 2 * problem.cfa[i]
    g = np.zeros(nvar)
    g[iz:iz + nz] = -2 * problem.cr[i] * problem.reference[:, i]
    k = np.arange(n)
    rows, cols, vals = [np.arange(3)], [np.array([iz, iv, ia])], [np.ones(3)]
    for block, (this, rate) in enumerate(((iz, iv), (iv, ia), (ia, iu))):
        r = 3 + 3 * k + block
        rows += [r, r, r]
        cols += [this + k + 1, this + k, rate + k]
        vals += [np.ones(n), -np.ones(n), -h * np.ones(n)]
    b = np.zeros(3 + 3 * n)
    b[0] = problem.reference[0, i]
    if hard:
        rows.append(np.array([3 + 3 * n]))
        cols.append(np.array([ia + n]))
        vals.append(np.ones(1))
        b = np.append(b, 0.0)
    a_eq = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(b.size, nvar))
    cols_in, low, up = [], [], []
    last = n if hard else n + 1
    for start, count, lo, hi in ((iu, n, -problem.jerk[i], problem.jerk[i]),
                                 (ia + 1, last - 1, -problem.acceleration[i],
                                  problem.acceleration[i]),
                                 (iv + 1, n, -problem.velocity[i], problem.velocity[i]),
                                 (iz + 1, n, problem.position_lower[i],
                                  problem.position_upper[i])):
        if np.isfinite(lo) or np.isfinite(hi):
            cols_in.append(np.arange(start, start + count))
            low.append(np.full(count, max(lo, -1e20)))
            up.append(np.full(count, min(hi, 1e20)))
    if cols_in:
        c_cols = np.concatenate(cols_in)
        c_in = sp.csc_matrix((np.ones(c_cols.size), (np.arange(c_cols.size), c_cols)),
                             shape=(c_cols.size, nvar))
        low_b, up_b = np.concatenate(low), np.concatenate(up)
    else:
        c_in, low_b, up_b = None, None, None
    return sp.diags(diag).tocsc(), g, a_eq, b, c_in, low_b, up_b


def solve_horizon_qp(problem: SmoothingProblem, eps_abs: float = 1e-10,
                     max_iter: int = 100000) -> HorizonQPSolution:
    """Solve the whole-horizon QP of every actuator with ``proxsuite.proxqp.sparse``.

    Args:
        problem: The smoothing problem.
        eps_abs: proxsuite's absolute accuracy (primal and dual residuals and duality gap);
            eps_rel is 0. The infeasibility tolerances are 1e-12: the problem is always
            feasible (zero jerk holds every limit once the start does), and proxsuite's
            default 1e-4 reports false infeasibility at this accuracy.
        max_iter: proxsuite's iteration bound.

    Returns:
        The jerks.

    Raises:
        QPSubproblemFailed: proxsuite did not reach the accuracy (message names the actuator).
    """
    import proxsuite  # here: only this cross-check and the fallback need it

    jerk = np.empty((problem.n, problem.nr))
    iterations = 0
    iu = 3 * (problem.n + 1)
    for i in range(problem.nr):
        data = _actuator_qp(problem, i)
        n_in = 0 if data[4] is None else data[4].shape[0]
        qp = proxsuite.proxqp.sparse.QP(data[0].shape[0], data[2].shape[0], n_in)
        qp.settings.eps_abs = eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = max_iter
        qp.settings.check_duality_gap = True  # else the cost may stay ~1e-4 above the optimum
        qp.settings.eps_duality_gap_abs = eps_abs
        qp.settings.eps_duality_gap_rel = 0.0
        qp.settings.eps_primal_inf = qp.settings.eps_dual_inf = 1e-12  # never infeasible
        qp.settings.verbose = False
        qp.init(*data)
        qp.solve()
        info = qp.results.info
        if info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
            raise QPSubproblemFailed(f"{problem.names[i]}: the whole-horizon QP was not solved "
                                     f"({info.status} after {info.iter} iterations)")
        iterations += int(info.iter)
        jerk[:, i] = qp.results.x[iu:]
    return HorizonQPSolution(jerk, iterations)
