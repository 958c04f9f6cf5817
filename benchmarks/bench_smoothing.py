"""Benchmark of redres.smoothing: banded QP, DDP, proxsuite QP and crocoddyl's SolverBoxDDP;
the bundled 3PRRR task at every dt and on long horizons; limits that barely let it move.

Run: ``python benchmarks/bench_smoothing.py [--part solvers|dt|plans|all]`` (default all,
~5 min on the 2-core CI machine). Prints tables; no asserts.

``solvers``: a paper-like reference (2 s, dt = 2 ms, Nr = 3, a fast transition per actuator
plus a ripple), reproducible (no randomness), with the paper's weights and a jerk limit that
puts ~11 % of the jerks on their bound. The optimum J* is the banded solver's (certified by
its KKT check; the DDP rows agree with it to rounding).

``dt``: the smoothing alone (``smooth``, default method) on the gradient projection's
reference of the bundled 3PRRR task (its plan.toml: jerk 16 m/s^3, acceleration 0.8 m/s^2,
velocity 0.2 m/s) at dt = 4, 2, 1, 0.5, 0.25 ms, then on that reference played back and
forth to 2 s ... 60 s at dt = 2 ms; then the limits of the issue (jerk 1e-6 m/s^3).
``plans``: the whole ``redres plan`` of the bundled task at each dt, by stage.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import redres
from redres.exceptions import RedresError
from redres.smoothing import Limits, SmoothingProblem, Weights, smooth, solve_ddp, solve_horizon_qp
from redres.smoothing.banded_qp import solve_banded_qp

DT = 0.002
JERK = 50.0  # [m/s^3]
QP_N = 250  # proxsuite's sparse QP takes ~1 min at n = 1000 here: it runs on a shorter horizon


def paper_like(n: int, nr: int = 3) -> np.ndarray:
    """A pick-and-place-like reference [m]: one fast transition per 2 s period and actuator."""
    t = np.arange(n + 1) * DT
    phase = np.mod(t, 2.0)
    cols = [0.1 * np.tanh((phase - 0.8 - 0.1 * i) / 0.03) * np.where(np.mod(t // 2.0, 2) == 0, 1, -1)
            + 0.02 * np.sin(7 * t + i) for i in range(nr)]
    return np.stack(cols, axis=1)


def timed(fn, repeat: int = 1):
    best, out = np.inf, None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def crocoddyl_box_ddp(problem: SmoothingProblem):
    """The identical problem (jerk box, c_fa as a penalty) with crocoddyl's SolverBoxDDP."""
    import crocoddyl

    n, nr, h = problem.n, problem.nr, problem.dt
    a1 = np.array([[1.0, h, 0.0], [0.0, 1.0, h], [0.0, 0.0, 1.0]])
    a = np.kron(np.eye(nr), a1)
    b = np.kron(np.eye(nr), np.array([[0.0], [0.0], [h]]))
    zeros_f, r_u, n_xu = np.zeros(3 * nr), np.zeros((nr, nr)), np.zeros((3 * nr, nr))

    def model(k: int, terminal: bool):
        diag = np.zeros(3 * nr)
        diag[0::3] = 2 * problem.cr
        diag[2::3] = 2 * (problem.cfa if terminal else problem.ca)
        if terminal:
            diag[1::3] = 2 * problem.cfv
        q = np.zeros(3 * nr)
        q[0::3] = -2 * problem.cr * problem.reference[k]
        m = crocoddyl.ActionModelLQR(a, b, np.diag(diag), r_u, n_xu, zeros_f, q, np.zeros(nr))
        m.u_lb, m.u_ub = -problem.jerk, problem.jerk
        return m

    x0 = np.zeros(3 * nr)
    x0[0::3] = problem.reference[0]
    shoot = crocoddyl.ShootingProblem(x0, [model(k, False) for k in range(n)], model(n, True))
    solver = crocoddyl.SolverBoxDDP(shoot)
    start = time.perf_counter()
    solver.solve([], [], 1000)
    elapsed = time.perf_counter() - start
    return elapsed, np.array(solver.us), solver.iter


def on_bound(problem: SmoothingProblem, jerk: np.ndarray) -> float:
    """Fraction of jerks on their box (jerk limit or acceleration tube)."""
    lower, upper, _, _ = problem.jerk_bounds(problem.integrate(jerk).acceleration[:-1])
    return float(((jerk >= upper - 1e-9) | (jerk <= lower + 1e-9)).mean())


def solvers() -> None:
    """The solver comparison and the horizon scaling of the paper-like reference."""
    n = 1000
    limits = Limits(jerk=JERK)
    problem = SmoothingProblem.build(paper_like(n), DT, Weights.paper(), limits)
    t_band, band = timed(lambda: solve_banded_qp(problem), repeat=5)
    j_opt = band.cost
    rows = [("banded QP (method 'banded')", n, t_band,
             f"{band.iterations}+{band.polish_solves}", 0.0, on_bound(problem, band.jerk))]
    t_def, res = timed(lambda: smooth(problem.reference, DT, limits=limits), repeat=5)
    rows.append(("banded + DDP warm (default)", n, t_def, f"{res.iterations}",
                 (res.cost - j_opt) / j_opt, res.active_fraction))
    t_warm, warm = timed(lambda: solve_ddp(problem, warm_start=band.jerk), repeat=3)
    rows.append(("  of which the DDP pass", n, t_warm, f"{warm.iterations}",
                 (warm.cost - j_opt) / j_opt, float((warm.on_upper | warm.on_lower).mean())))
    t_c2f, c2f = timed(lambda: solve_ddp(problem))
    rows.append(("DDP, coarse-to-fine start", n, t_c2f,
                 f"{c2f.iterations}+{c2f.coarse_iterations}c", (c2f.cost - j_opt) / j_opt,
                 float((c2f.on_upper | c2f.on_lower).mean())))
    t_cold, cold = timed(lambda: solve_ddp(problem, coarse_to_fine=False))
    rows.append(("DDP, zero-jerk start", n, t_cold, f"{cold.iterations}",
                 (cold.cost - j_opt) / j_opt, float((cold.on_upper | cold.on_lower).mean())))
    small = SmoothingProblem.build(paper_like(QP_N), DT, Weights.paper(), limits)
    j_small = solve_banded_qp(small).cost
    t_qp, qp = timed(lambda: solve_horizon_qp(small))
    rows.append(("proxsuite sparse QP", QP_N, t_qp, f"{qp.iterations}",
                 (small.cost(small.integrate(qp.jerk)) - j_small) / j_small,
                 on_bound(small, qp.jerk)))
    t_bs, bs = timed(lambda: solve_banded_qp(small), repeat=5)
    rows.append(("banded QP, same n", QP_N, t_bs, f"{bs.iterations}+{bs.polish_solves}", 0.0,
                 on_bound(small, bs.jerk)))
    try:
        import crocoddyl  # noqa: F401

        t_cr, us, it = crocoddyl_box_ddp(problem)
        j_cr = problem.cost(problem.integrate(us))
        on = float((np.abs(us) >= JERK - 1e-9).mean())
        rows.append(("crocoddyl SolverBoxDDP", n, t_cr, f"{it}", (j_cr - j_opt) / j_opt, on))
    except ImportError as err:
        print(f"crocoddyl row skipped: {err}")
    print(f"\nNr = 3, dt = {DT} s, jerk limit {JERK} m/s^3, weights of Table 2 (c_fa = 1e16: "
          f"a(n) = 0 hard; crocoddyl takes it as a penalty); J* = {j_opt:.10g} at n = {n} "
          f"(banded, KKT-certified), {j_small:.10g} at n = {QP_N}. proxsuite runs at n = {QP_N} "
          "(~1 min at n = 1000 here), against the banded optimum of that n.")
    print("iter: banded 'interior-point iterations + full-state KKT solves'; DDP backward passes "
          "('c': on the coarse levels); default: the DDP's passes")
    print(f"{'solver':30s} {'n':>5s} {'time [s]':>9s} {'iter':>7s} {'(J-J*)/J*':>11s} "
          f"{'on bound':>9s}")
    for name, n_row, t, it, gap, frac in rows:
        print(f"{name:30s} {n_row:5d} {t:9.4f} {it:>7s} {gap:11.2e} {frac:9.3f}")

    print("\nHorizon scaling of the default method (banded + DDP warm start; dt fixed, the 2 s "
          "motion repeated):")
    print(f"{'n':>6s} {'time [s]':>9s} {'time/n [us]':>12s} {'banded [s]':>11s} "
          f"{'IP iter':>8s} {'KKT solves':>11s} {'DDP passes':>11s} {'on bound':>9s}")
    for n in (250, 1000, 4000, 16000):
        prob = SmoothingProblem.build(paper_like(n), DT, Weights.paper(), limits)
        repeat = 3 if n <= 1000 else 1
        t, res = timed(lambda prob=prob: smooth(prob.reference, DT, limits=limits), repeat=repeat)
        t_b, b = timed(lambda prob=prob: solve_banded_qp(prob), repeat=repeat)
        print(f"{n:6d} {t:9.3f} {1e6 * t / n:12.1f} {t_b:11.3f} {b.iterations:8d} "
              f"{b.polish_solves:11d} {res.iterations:11d} {res.active_fraction:9.3f}")


BUNDLED_DTS = (0.004, 0.002, 0.001, 0.0005, 0.00025)
DURATIONS = (2.0, 4.0, 8.0, 15.0, 30.0, 60.0)


def _bundled() -> tuple[redres.RobotModel, object, object]:
    from redres.planning.pipeline import default_config

    robot = redres.load("3prrr")
    return robot, robot.description.default_task, default_config(robot)


def _reference(robot: redres.RobotModel, task_path: object, config: object, dt: float) -> np.ndarray:
    """zeta_r of the bundled task at dt (the gradient projection of ``redres plan``)."""
    from redres.costs import build_cost
    from redres.redundancy import gradient_projection
    from redres.tasks import load_task

    task = load_task(task_path, dt=dt)
    cost = build_cost(robot, config.costs, config.cost_options)
    return gradient_projection(robot, cost, task, tolerance=config.tolerance,
                               accuracy=config.accuracy).zeta


def _bundled_limits(robot: redres.RobotModel, config: object) -> Limits:
    from redres.planning.pipeline import _limits

    return _limits(robot, config)


def _form(res) -> str:
    """The method and, for the banded solve, its form and polish (from the fallback note)."""
    if res.method != "banded":
        return res.method
    return "banded, unpolished" if "exact polish failed" in res.fallback else "banded"


def _smoothing_row(label: str, zeta: np.ndarray, dt: float, limits: Limits, names: list[str]) -> None:
    start = time.perf_counter()
    res = smooth(zeta, dt, limits=limits, names=names)
    elapsed = time.perf_counter() - start
    problem = SmoothingProblem.build(zeta, dt, limits=limits, names=names)
    banded = solve_banded_qp(problem)  # for its form and counts (the same solve smooth() ran)
    n = zeta.shape[0] - 1
    print(f"{label:>14s} {n:7d} {elapsed:9.3f} {1e6 * elapsed / n:10.1f} {_form(res):>18s} "
          f"{banded.form:>10s} {banded.iterations:5d} {banded.polish_solves:5d} "
          f"{res.active_fraction:8.3f}")


def dt_sweep() -> None:
    """The smoothing of the bundled task at each dt, on long horizons, and tiny limits."""
    robot, task_path, config = _bundled()
    limits = _bundled_limits(robot, config)
    names = list(robot.redundant_names)
    print("\nThe bundled 3PRRR task's smoothing (smooth(), default method; 'form': the banded "
          "solve's interior point, 'IP': its iterations (condensed + full-state), 'KKT': exact "
          "solves of the polish, 0 where the active limits are dependent and the full-state "
          "interior point's plan is kept):")
    header = (f"{'case':>14s} {'n':>7s} {'time [s]':>9s} {'per step':>10s} {'method':>18s} "
              f"{'form':>10s} {'IP':>5s} {'KKT':>5s} {'on bound':>8s}")
    print(header + "\n" + " " * 36 + "[us]")
    references = {}
    for dt in BUNDLED_DTS:
        references[dt] = _reference(robot, task_path, config, dt)
        _smoothing_row(f"dt {1e3 * dt:g} ms", references[dt], dt, limits, names)
    base = references[0.002]
    for duration in DURATIONS:
        n = int(round(duration / 0.002))
        swings = [base if k % 2 == 0 else base[::-1] for k in range(-(-n // (base.shape[0] - 1)))]
        zeta = np.concatenate([swings[0]] + [s[1:] for s in swings[1:]])[:n + 1]
        _smoothing_row(f"{duration:g} s", zeta, 0.002, limits, names)
    print("\nLimits that barely let the carriages move (the issue's 15-minute case), dt = 2 ms:")
    tiny = Limits(jerk=1e-6, acceleration=0.8, velocity=limits.velocity, position=limits.position)
    _smoothing_row("jerk 1e-6", base, 0.002, tiny, names)
    outside = Limits(jerk=16.0, acceleration=0.8, position=(base[0] + 0.01, base[0] + 0.1))
    start = time.perf_counter()
    try:
        smooth(base, 0.002, limits=outside, names=names)
        print("start outside the position limits: accepted (unexpected)")
    except RedresError as error:
        print(f"start outside the position limits: {type(error).__name__} after "
              f"{time.perf_counter() - start:.3f} s: {error}")


def plans() -> None:
    """The whole plan of the bundled task at each dt, by stage (plan.meta['timing'])."""
    from redres.tasks import load_task

    robot, task_path, config = _bundled()
    print("\nThe whole 'redres plan 3prrr' at each dt [s] (redres.plan; numba's first compile excluded):")
    print(f"{'dt [ms]':>8s} {'n':>7s} {'gradient proj.':>15s} {'smoothing':>10s} {'inverse kin.':>13s} "
          f"{'indicators':>11s} {'total':>8s} {'per step [us]':>14s} {'method':>10s}")
    for dt in BUNDLED_DTS:
        task = load_task(task_path, dt=dt)
        start = time.perf_counter()
        plan = redres.plan(robot, task, config)
        total = time.perf_counter() - start
        timing = plan.meta["timing"]
        print(f"{1e3 * dt:8g} {task.stages:7d} {timing['gradient_projection']:15.3f} "
              f"{timing['smoothing']:10.3f} {timing['inverse_kinematics']:13.3f} "
              f"{timing['indicators']:11.3f} {total:8.3f} {1e6 * total / task.stages:14.1f} "
              f"{plan.meta['smoothing']['method']:>10s}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--part", choices=("solvers", "dt", "plans", "all"), default="all")
    part = parser.parse_args().part
    if part in ("solvers", "all"):
        solvers()
    if part in ("dt", "all"):
        dt_sweep()
    if part in ("plans", "all"):
        plans()


if __name__ == "__main__":
    main()
