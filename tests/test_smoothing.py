"""Tests of redres.smoothing: banded QP vs DDP vs proxsuite QP vs closed form, limits, errors."""

from __future__ import annotations

import dataclasses
import importlib
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from redres.exceptions import ConfigError, NotWithinLimits, QPSubproblemFailed
from redres.smoothing import Limits, SmoothingProblem, Weights, qp_rows, smooth, solve_ddp, solve_horizon_qp
from redres.smoothing.banded_qp import solve_banded_qp
from redres.smoothing.box_qp import ProxsuiteBoxQP
from redres.smoothing.polish import polish

smooth_module = importlib.import_module("redres.smoothing.smooth")  # the package exports smooth()

DT = 0.004


def reference(n: int, nr: int = 2, seed: int = 0) -> np.ndarray:
    """A fast transition per actuator plus high-frequency content, at rest at the end."""
    rng = np.random.default_rng(seed)
    t = np.arange(n + 1) * DT
    end = t[-1]
    cols = []
    for i in range(nr):
        step = 0.04 * np.tanh((t - (0.35 + 0.1 * i) * end) / 0.02)
        wiggle = 0.008 * np.sin(rng.uniform(20, 40) * t + rng.uniform(0, 6)) * (t < 0.8 * end)
        cols.append(step + wiggle)
    return np.stack(cols, axis=1)


def cost_of(problem: SmoothingProblem, jerk: np.ndarray) -> float:
    return problem.cost(problem.integrate(jerk))


def on_box_fraction(problem: SmoothingProblem, jerk: np.ndarray) -> float:
    traj = problem.integrate(jerk)
    lower, upper, _, _ = problem.jerk_bounds(traj.acceleration[:-1])
    return float(((jerk >= upper - 1e-7) | (jerk <= lower + 1e-7)).mean())


@pytest.mark.parametrize("limits", [Limits(), Limits(jerk=25.0), Limits(jerk=40.0, acceleration=1.2)],
                         ids=["unlimited", "jerk", "jerk+acceleration"])
def test_ddp_matches_whole_horizon_qp(limits: Limits) -> None:
    problem = SmoothingProblem.build(reference(150), DT, Weights.paper(), limits)
    ddp = solve_ddp(problem)
    qp = solve_horizon_qp(problem)
    j_ddp, j_qp = cost_of(problem, ddp.jerk), cost_of(problem, qp.jerk)
    assert ddp.converged
    assert abs(j_ddp - j_qp) <= 1e-6 * j_qp
    if limits.jerk is not None:
        assert on_box_fraction(problem, ddp.jerk) > 0.05


def test_proxsuite_stage_qp_gives_the_clamp_solution() -> None:
    problem = SmoothingProblem.build(reference(80, nr=3), DT, limits=Limits(jerk=25.0))
    clamp = solve_ddp(problem)
    prox = solve_ddp(problem, stage_qp=ProxsuiteBoxQP(3))
    assert abs(clamp.cost - prox.cost) <= 1e-9 * clamp.cost
    np.testing.assert_allclose(prox.jerk, clamp.jerk, atol=1e-6)


def dense_least_squares(problem: SmoothingProblem, hard: bool) -> float:
    """Closed-form optimum without limits: zeta, v, a are affine in the jerks."""
    n, h = problem.n, problem.dt
    low = np.tril(np.ones((n, n)))
    m_a = np.vstack([np.zeros((1, n)), h * low])
    m_v = np.vstack([np.zeros((1, n)), h * low @ m_a[:-1]])
    m_z = np.vstack([np.zeros((1, n)), h * low @ m_v[:-1]])
    total = 0.0
    for i in range(problem.nr):
        cr, ca, cfv, cfa = (float(getattr(problem, f)[i]) for f in ("cr", "ca", "cfv", "cfa"))
        ref = problem.reference[:, i]
        rows = [np.sqrt(cr) * m_z, np.sqrt(ca) * m_a[:-1], np.sqrt(cfv) * m_v[-1:]]
        rhs = [np.sqrt(cr) * (ref - ref[0]), np.zeros(n), np.zeros(1)]
        if not hard:
            rows.append(np.sqrt(cfa) * m_a[-1:])
            rhs.append(np.zeros(1))
        a_ls, b_ls = np.vstack(rows), np.concatenate(rhs)
        if hard:  # KKT of the equality a(n) = 0
            e = m_a[-1:]
            kkt = np.block([[a_ls.T @ a_ls, e.T], [e, np.zeros((1, 1))]])
            u = np.linalg.solve(kkt, np.concatenate([a_ls.T @ b_ls, [0.0]]))[:n]
        else:
            u = np.linalg.lstsq(a_ls, b_ls, rcond=None)[0]
        total += float(np.sum((a_ls @ u - b_ls) ** 2))
    return total


@pytest.mark.parametrize("cfa", [1e3, 1e16], ids=["soft-terminal", "hard-terminal"])
def test_unconstrained_ddp_matches_closed_form(cfa: float) -> None:
    weights = Weights(cr=2000.0, ca=0.1, cfv=300.0, cfa=cfa)
    problem = SmoothingProblem.build(reference(60), DT, weights)
    expected = dense_least_squares(problem, hard=cfa > 1e8)
    assert abs(solve_ddp(problem).cost - expected) <= 1e-7 * expected


def test_plan_holds_limits_dynamics_and_terminal_state() -> None:
    limits = Limits(jerk=30.0, acceleration=2.0)
    res = smooth(reference(250), DT, limits=limits)
    assert res.method == "ddp" and res.converged and res.active_fraction > 0.05
    assert np.all(np.abs(res.jerk) <= 30.0 + 1e-9)
    assert np.all(np.abs(res.acceleration) <= 2.0 + 1e-9)
    z, v, a = res.position[0].copy(), np.zeros(2), np.zeros(2)
    for k in range(res.jerk.shape[0]):  # re-integrate step by step
        z, v, a = z + DT * v, v + DT * a, a + DT * res.jerk[k]
        np.testing.assert_allclose([z, v, a], [res.position[k + 1], res.velocity[k + 1],
                                               res.acceleration[k + 1]], rtol=0, atol=1e-12)
    assert np.all(np.abs(res.acceleration[-1]) < 1e-12)
    assert np.all(np.abs(res.velocity[-1]) < 0.05 * np.abs(res.velocity).max())


def test_hard_terminal_is_the_limit_of_penalties() -> None:
    ref = reference(100)
    hard = SmoothingProblem.build(ref, DT, Weights.paper(), Limits(jerk=30.0))
    soft = SmoothingProblem.build(ref, DT, Weights(cfa=1e6), Limits(jerk=30.0))
    j_hard, j_soft = solve_ddp(hard).cost, solve_ddp(soft).cost
    assert j_soft <= j_hard <= j_soft * (1 + 1e-3)
    # the QP with a(n) = 0 as an equality agrees with the eliminated form
    assert abs(cost_of(hard, solve_horizon_qp(hard).jerk) - j_hard) <= 1e-6 * j_hard


def test_terminal_condition_reachable_under_tight_jerk_limit() -> None:
    res = smooth(reference(100), DT, limits=Limits(jerk=2.0))
    assert np.all(np.abs(res.jerk) <= 2.0 + 1e-12)
    assert np.all(np.abs(res.acceleration[-1]) < 1e-12)


def test_active_state_limits_keep_the_banded_plan() -> None:
    ref = reference(120)
    free = smooth(ref, DT, limits=Limits(jerk=30.0))
    vmax = 0.8 * float(np.abs(free.velocity).max())
    limits = Limits(jerk=30.0, velocity=vmax, position=(-0.05, 0.05))
    res = smooth(ref, DT, limits=limits)
    assert res.method == "banded" and "velocity or position" in res.fallback
    assert np.all(np.abs(res.velocity) <= vmax + 1e-9)
    assert res.cost >= free.cost
    problem = SmoothingProblem.build(ref, DT, limits=limits)
    j_qp = cost_of(problem, solve_horizon_qp(problem).jerk)
    assert abs(res.cost - j_qp) <= 1e-9 * j_qp


@pytest.mark.parametrize("field,value", [("cr", -1.0), ("ca", np.nan), ("cfv", np.inf),
                                         ("cfa", -5.0), ("cr", 0.0)])
def test_bad_weights(field: str, value: float) -> None:
    with pytest.raises(ConfigError, match=field):
        smooth(reference(20), DT, weights=Weights(**{field: value}))


@pytest.mark.parametrize("dt", [0.0, -0.01, np.nan])
def test_bad_time_step(dt: float) -> None:
    with pytest.raises(ConfigError, match="dt"):
        smooth(reference(20), dt)


def test_bad_shapes() -> None:
    with pytest.raises(ValueError, match="reference"):
        smooth(np.zeros((1, 2)), DT)
    with pytest.raises(ValueError, match="reference"):
        smooth(np.zeros((3, 2, 2)), DT)
    with pytest.raises(ConfigError, match="limits.jerk"):
        smooth(reference(20), DT, limits=Limits(jerk=[1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match="names"):
        smooth(reference(20), DT, names=["only one"])
    with pytest.raises(ValueError, match="method"):
        smooth(reference(20), DT, method="ilqr")


def test_weights_and_limits_as_dicts_mean_their_dataclasses() -> None:
    ref = reference(60)
    given = smooth(ref, DT, weights={"cr": 500.0}, limits={"jerk": 20.0, "velocity": 0.3}, method="banded")
    dataclass = smooth(ref, DT, weights=Weights(cr=500.0), limits=Limits(jerk=20.0, velocity=0.3), method="banded")
    assert np.array_equal(given.jerk, dataclass.jerk)
    assert given.cost == dataclass.cost
    with pytest.raises(ConfigError, match=r"weights: unknown fields \['c_r'\]"):
        smooth(ref, DT, weights={"c_r": 1.0})
    with pytest.raises(ConfigError, match="limits: expected Limits"):
        smooth(ref, DT, limits=[1.0, 2.0])


def test_bad_limits() -> None:
    with pytest.raises(ConfigError, match="acceleration"):
        smooth(reference(20), DT, limits=Limits(acceleration=-1.0))
    with pytest.raises(ConfigError, match="position"):
        smooth(reference(20), DT, limits=Limits(position=(0.1, -0.1)))


@pytest.mark.parametrize("method", ["ddp", "banded", "qp"])
def test_start_outside_position_limits_names_joint_and_time(method: str) -> None:
    ref = reference(20)
    with pytest.raises(NotWithinLimits, match="zeta_2.*t = 0 s") as info:
        smooth(ref, DT, limits=Limits(position=([-1.0, 0.0], [1.0, 1.0])), method=method,
               names=["zeta_1", "zeta_2"])
    assert info.value.joint == "zeta_2" and info.value.time == 0.0


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(8, 80), jerk=st.floats(1.0, 200.0),
       acc=st.one_of(st.none(), st.floats(0.05, 3.0)))
def test_ddp_beats_zero_jerk_and_holds_limits(seed: int, n: int, jerk: float, acc: float | None) -> None:
    ref = reference(n, nr=2, seed=seed)
    problem = SmoothingProblem.build(ref, DT, limits=Limits(jerk=jerk, acceleration=acc))
    res = smooth(ref, DT, limits=Limits(jerk=jerk, acceleration=acc))
    assert res.cost <= cost_of(problem, np.zeros((n, 2))) * (1 + 1e-12)
    assert np.all(np.abs(res.jerk) <= jerk + 1e-9)
    if acc is not None:
        assert np.all(np.abs(res.acceleration) <= acc + 1e-9)
    assert np.all(np.abs(res.acceleration[-1]) < 1e-10)


# --- the banded whole-horizon solver and the DDP warm-started from it ----------------------

BANDED_CASES = {  # weights, limits, the family that must be active at the optimum
    "unlimited-hard": (Weights(), Limits(), None),
    "unlimited-soft": (Weights(cfa=1e3), Limits(), None),
    "jerk-hard": (Weights(), Limits(jerk=25.0), "jerk"),
    "jerk-soft": (Weights(cfa=1e3), Limits(jerk=25.0), "jerk"),
    "acceleration": (Weights(), Limits(jerk=40.0, acceleration=1.2), "acceleration"),
    "velocity": (Weights(), Limits(jerk=30.0, velocity=0.2), "velocity"),
    "position": (Weights(), Limits(jerk=30.0, position=(-0.045, 0.035)), "position"),
    "position-loose": (Weights(), Limits(jerk=30.0, position=(-0.2, 0.2)), "jerk"),  # solved without them
    "all-soft": (Weights(cfa=1e4), Limits(jerk=30.0, acceleration=1.5, velocity=0.25,
                                          position=(-0.045, 0.035)), "all"),
    "a(n)-free": (Weights(cfa=0.0), Limits(jerk=60.0), "jerk"),  # J does not see u_{n-1}
}


@pytest.mark.parametrize("case", [pytest.param(case, marks=pytest.mark.slow) if case == "all-soft" else case
                                  for case in BANDED_CASES])  # all-soft: proxsuite takes ~8 s
def test_banded_matches_proxsuite_qp(case: str) -> None:
    weights, limits, family = BANDED_CASES[case]
    problem = SmoothingProblem.build(reference(150), DT, weights, limits)
    banded = solve_banded_qp(problem)
    j_qp = cost_of(problem, solve_horizon_qp(problem).jerk)
    assert abs(banded.cost - j_qp) <= 1e-9 * j_qp
    problem.check_limits(banded.trajectory, tolerance=1e-12)  # proxsuite's own excess: ~1e-10
    families = list(banded.active) if family == "all" else [family] if family else []
    for name in families:
        assert np.any(banded.active[name]), f"no {name} limit active: the case tests nothing"
    if not families:
        assert not any(np.any(a) for a in banded.active.values())
    if weights.cfa > 1e8:
        assert np.all(np.abs(banded.trajectory.acceleration[-1]) < 1e-12)


@pytest.mark.parametrize("cfa", [1e3, 1e16], ids=["soft-terminal", "hard-terminal"])
def test_unconstrained_banded_matches_closed_form(cfa: float) -> None:
    problem = SmoothingProblem.build(reference(60), DT, Weights(cfa=cfa))
    expected = dense_least_squares(problem, hard=cfa > 1e8)
    assert abs(solve_banded_qp(problem).cost - expected) <= 1e-9 * expected


@pytest.mark.parametrize("limits,cfa", [(Limits(jerk=25.0), 1e16), (Limits(jerk=25.0), 1e6),
                                        (Limits(jerk=2.0), 1e16),
                                        (Limits(jerk=40.0, acceleration=1.2), 1e16)],
                         ids=["jerk", "jerk-soft", "bang-bang", "jerk+acceleration"])
def test_banded_matches_ddp_cold_start(limits: Limits, cfa: float) -> None:
    # n = 150: under jerk 2 the plan is bang-bang 75/75 and ends exactly at a(n) = 0 (the
    # active jerk bounds and a(n) = 0 are dependent)
    problem = SmoothingProblem.build(reference(150), DT, Weights(cfa=cfa), limits)
    banded, ddp = solve_banded_qp(problem), solve_ddp(problem, coarse_to_fine=False)
    assert ddp.converged
    assert abs(banded.cost - ddp.cost) <= 1e-9 * ddp.cost
    np.testing.assert_allclose(banded.jerk, ddp.jerk, rtol=0, atol=1e-6 * float(limits.jerk))


def test_ddp_warm_started_from_banded_stops_within_two_iterations() -> None:
    problem = SmoothingProblem.build(reference(600, nr=3), DT, limits=Limits(jerk=25.0))
    banded = solve_banded_qp(problem)
    warm = solve_ddp(problem, warm_start=banded.jerk)
    cold = solve_ddp(problem)
    assert cold.iterations + cold.coarse_iterations > 2  # so the warm start is what counts
    assert warm.converged and warm.iterations <= 2 and warm.coarse_iterations == 0
    assert abs(warm.cost - banded.cost) <= 1e-12 * banded.cost
    assert abs(warm.cost - cold.cost) <= 1e-9 * cold.cost
    np.testing.assert_allclose(warm.jerk, banded.jerk, rtol=0, atol=1e-8)
    assert np.all(np.isfinite(warm.policy)) and np.any(warm.on_upper | warm.on_lower)
    with pytest.raises(ValueError, match="warm_start"):
        solve_ddp(problem, warm_start=banded.jerk[1:])


def test_polish_repairs_a_wrong_active_set() -> None:
    problem = SmoothingProblem.build(reference(150), DT, limits=Limits(jerk=25.0))
    optimum = solve_banded_qp(problem)
    data = qp_rows.row_data(problem, np.arange(problem.nr))
    proposal = np.stack([optimum.active["jerk"].T])  # (1 family, Nr, n)
    free = np.flatnonzero(proposal[0, 0] == 0)
    arc = np.flatnonzero(proposal[0, 1] != 0)
    proposal[0, 0, free[len(free) // 2]] = 1  # a spurious limit: its multiplier has the wrong sign
    proposal[0, 1, arc[len(arc) // 2]] = 0  # a missing one: the plan breaks it
    jerk, certified, solves = polish(data, proposal, np.ones(proposal.shape), 1e-9, 20)
    assert solves >= 2
    np.testing.assert_array_equal(certified[0].T, optimum.active["jerk"])
    assert abs(cost_of(problem, jerk.T) - optimum.cost) <= 1e-12 * optimum.cost


def test_smooth_methods_agree() -> None:
    ref, limits = reference(200), Limits(jerk=25.0, acceleration=1.5)
    default, banded, qp = (smooth(ref, DT, limits=limits, method=m)
                           for m in ("ddp", "banded", "qp"))
    assert (default.method, banded.method, qp.method) == ("ddp", "banded", "qp")
    assert default.iterations <= 2 and default.converged and not default.fallback
    assert abs(default.cost - banded.cost) <= 1e-12 * banded.cost
    assert abs(default.cost - qp.cost) <= 1e-9 * qp.cost
    assert default.active_fraction > 0.05


def test_banded_failures_name_the_actuator_and_the_iteration() -> None:
    problem = SmoothingProblem.build(reference(150), DT, limits=Limits(jerk=30.0, velocity=0.2),
                                     names=["left", "right"])
    with pytest.raises(QPSubproblemFailed, match="(left|right): .*interior point .* 2 iterations"):
        solve_banded_qp(problem, max_iterations=2)
    unpolished = solve_banded_qp(problem, max_polish=1)  # this case needs a second, repaired solve
    assert re.match("(left|right): .*not certified after 1 ", unpolished.unpolished)
    polished = solve_banded_qp(problem)
    assert not polished.unpolished
    assert 0.0 <= unpolished.cost - polished.cost <= 1e-6 * polished.cost  # the interior point's plan


@pytest.mark.slow
def test_dependent_velocity_chain_keeps_the_interior_point_plan() -> None:
    """From rest to the velocity limit by a bang-bang of round numbers (30 m/s^3 for 25 steps
    of 4 ms each way gives 0.3 m/s exactly): the exact polish's KKT matrix is singular."""
    t = np.arange(201) * DT
    ref = np.stack([0.3 * (t > 0.1), -0.3 * (t > 0.2)], axis=1)
    limits = Limits(jerk=30.0, velocity=0.3)
    banded = smooth(ref, DT, limits=limits, method="banded")
    assert "singular full-state KKT matrix" in banded.fallback
    qp = smooth(ref, DT, limits=limits, method="qp")
    assert abs(banded.cost - qp.cost) <= 1e-6 * qp.cost
    assert np.abs(banded.velocity).max() <= 0.3 + 1e-9 and np.abs(banded.acceleration[-1]).max() <= 1e-9
    default = smooth(ref, DT, limits=limits)  # the pipeline's method: no slow proxsuite fallback
    assert default.method == "banded" and "interior point" in default.fallback


def test_smooth_falls_back_when_the_banded_solve_fails(monkeypatch: pytest.MonkeyPatch) -> None:
    def failing(problem: SmoothingProblem) -> None:
        raise QPSubproblemFailed("actuator 0: banded QP interior point did not converge")

    def refused(problem: SmoothingProblem) -> None:
        raise AssertionError("the proxsuite whole-horizon QP was called")

    monkeypatch.setattr(smooth_module, "solve_banded_qp", failing)
    monkeypatch.setattr(smooth_module, "solve_horizon_qp", refused)
    res = smooth(reference(60), DT, limits=Limits(jerk=30.0))  # no state limit: the DDP, linear in n
    assert res.method == "ddp" and res.fallback.startswith("banded solve failed")
    for limits, method in ((Limits(jerk=30.0), "banded"), (Limits(jerk=30.0, velocity=0.2), "ddp")):
        with pytest.raises(QPSubproblemFailed, match="actuator 0: banded QP"):
            smooth(reference(60), DT, limits=limits, method=method)


def test_smooth_keeps_the_banded_plan_when_the_ddp_plan_is_unusable(
        monkeypatch: pytest.MonkeyPatch) -> None:
    ref = reference(100)
    free = smooth(ref, DT, limits=Limits(jerk=30.0), method="banded")
    vmax = 1.01 * float(np.abs(free.velocity).max())  # holds, inactive at the optimum
    limits = Limits(jerk=30.0, velocity=vmax)
    real_ddp = smooth_module.solve_ddp

    def overshooting(problem: SmoothingProblem, **kwargs: object):
        sol = real_ddp(problem, **kwargs)
        return dataclasses.replace(sol, jerk=1.2 * sol.jerk)  # breaks the velocity limit

    monkeypatch.setattr(smooth_module, "solve_ddp", overshooting)
    res = smooth(ref, DT, limits=limits)
    assert res.method == "banded" and "broke a limit" in res.fallback
    assert abs(res.cost - free.cost) <= 1e-12 * free.cost


def test_smooth_plan_is_finite_where_j_ignores_the_last_jerk() -> None:
    ref, weights, limits = reference(100), Weights(cfa=0.0), Limits(jerk=60.0)
    res = smooth(ref, DT, weights, limits)  # the DDP divides by Q_uu = 0 at stage n-1
    assert np.all(np.isfinite(res.jerk)) and res.converged
    problem = SmoothingProblem.build(ref, DT, weights, limits)
    j_qp = cost_of(problem, solve_horizon_qp(problem).jerk)
    assert abs(res.cost - j_qp) <= 1e-9 * j_qp
