"""The smoothing without cliffs: small dt and degenerate active sets (against proxsuite on
small n and against the KKT conditions, computed here, at large n), and smooth()'s inputs."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import linprog

from redres.exceptions import ConfigError, InputError, RedresError
from redres.smoothing import Limits, SmoothingProblem, Weights, smooth, solve_banded_qp, solve_horizon_qp

smooth_module = importlib.import_module("redres.smoothing.smooth")

BUNDLED = Limits(jerk=16.0, acceleration=0.8, velocity=0.2)  # the 3PRRR's plan.toml, with its URDF's 0.2 m/s


def step_reference(dt: float, n: int, amplitude: float) -> np.ndarray:
    """A jump of one actuator and a fast transition of the other [m]."""
    t = np.arange(n + 1) * dt
    duration = n * dt
    return np.stack([amplitude * (t > 0.2 * duration),
                     -0.5 * amplitude * np.tanh((t - 0.5 * duration) / (0.05 * duration))], axis=1)


def kkt_residual(problem: SmoothingProblem, jerk: np.ndarray, active_tolerance: float = 1e-8
                 ) -> list[tuple[float, float]]:
    """Per actuator: the smallest stationarity residual of the KKT conditions, relative to the
    cost's gradient, over dynamics multipliers and limit multipliers of the right sign on the
    limits the plan touches (complementarity: none elsewhere), found by an LP; and the plan's
    largest limit excess [SI]. Written from eqs. 3-9 on the full state, apart from the solvers."""
    n, h = problem.n, problem.dt
    traj = problem.integrate(jerk)
    out = []
    for i in range(problem.nr):
        nz = n + 1
        iz, iv, ia, iu = 0, nz, 2 * nz, 3 * nz
        nvar = 3 * nz + n
        x = np.concatenate([traj.position[:, i], traj.velocity[:, i], traj.acceleration[:, i], jerk[:, i]])
        hard = problem.cfa[i] > 1e8
        curvature = np.zeros(nvar)
        curvature[iz:iz + nz] = 2 * problem.cr[i]
        curvature[ia:ia + n] = 2 * problem.ca[i]
        curvature[iv + n] = 2 * problem.cfv[i]
        curvature[ia + n] = 0.0 if hard else 2 * problem.cfa[i]
        grad = curvature * x
        grad[iz:iz + nz] -= 2 * problem.cr[i] * problem.reference[:, i]
        rows, cols, vals = [0, 1, 2], [iz, iv, ia], [1.0, 1.0, 1.0]  # initial rest
        k = np.arange(n)
        for block, (this, rate) in enumerate(((iz, iv), (iv, ia), (ia, iu))):
            r = 3 + 3 * k + block
            rows += [*r, *r, *r]
            cols += [*(this + k + 1), *(this + k), *(rate + k)]
            vals += [1.0] * n + [-1.0] * n + [-h] * n
        m = 3 + 3 * n
        if hard:
            rows.append(m)
            cols.append(ia + n)
            vals.append(1.0)
            m += 1
        equalities = sp.csr_matrix((vals, (rows, cols)), shape=(m, nvar))
        touched, side, excess = [], [], 0.0
        for start, lo, hi in ((iu, -problem.jerk[i], problem.jerk[i]),
                              (ia + 1, -problem.acceleration[i], problem.acceleration[i]),
                              (iv + 1, -problem.velocity[i], problem.velocity[i]),
                              (iz + 1, problem.position_lower[i], problem.position_upper[i])):
            values = x[start:start + n]
            excess = max(excess, float(np.max(np.maximum(values - hi, lo - values))))
            for bound, sign in ((hi, 1.0), (lo, -1.0)):
                if np.isfinite(bound):
                    on = np.flatnonzero(np.abs(values - bound) <= active_tolerance * max(1.0, abs(bound)))
                    touched += list(start + on)
                    side += [sign] * on.size
        limits = sp.csr_matrix((side, (np.arange(len(side)), touched)), shape=(len(side), nvar))
        # grad + E^T lambda + C^T mu + p - q = 0 with mu, p, q >= 0; minimise sum(p + q)
        a_eq = sp.hstack([equalities.T, limits.T, sp.eye(nvar), -sp.eye(nvar)]).tocsc()
        cost = np.r_[np.zeros(m + len(side)), np.ones(2 * nvar)]
        bounds = [(None, None)] * m + [(0, None)] * (len(side) + 2 * nvar)
        lp = linprog(cost, A_eq=a_eq, b_eq=-grad, bounds=bounds, method="highs")
        assert lp.status == 0, lp.message
        start = m + len(side)
        residual = lp.x[start:start + nvar] - lp.x[start + nvar:]
        out.append((float(np.abs(residual).max() / np.abs(grad).max()), excess))
    return out


@pytest.mark.parametrize("dt,n", [(0.001, 1000), pytest.param(0.0005, 2000, marks=pytest.mark.slow)],
                         ids=["1ms", "0.5ms"])
def test_dependent_active_limits_at_small_dt_satisfy_kkt(dt: float, n: int) -> None:
    """The bundled limits' bang-bang chains (jerk, acceleration, velocity all active, with
    dependent constraints: 16 m/s^3 for 50 ms reaches 0.8 m/s^2 exactly): the plan is the
    full-state interior point's, and it satisfies the KKT conditions; a slightly moved plan
    does not (the check can fail)."""
    problem = SmoothingProblem.build(step_reference(dt, n, 0.1), dt, Weights.paper(), BUNDLED)
    banded = solve_banded_qp(problem)
    assert banded.form == "full-state" and banded.notes.startswith("condensed form")
    for family in ("jerk", "acceleration", "velocity"):
        assert np.count_nonzero(banded.active[family]) > n // 20
    for stationarity, excess in kkt_residual(problem, banded.jerk):
        assert stationarity <= 1e-7
        assert excess <= 1e-12
    moved = banded.jerk.copy()
    moved[n // 2:n // 2 + n // 10, 1] += 0.16
    moved[n // 2 + n // 10:n // 2 + n // 5, 1] -= 0.16
    assert kkt_residual(problem, moved)[1][0] > 1e-5


@pytest.mark.slow
def test_full_state_form_matches_proxsuite_at_small_dt() -> None:
    """dt = 0.25 ms, where the condensed form stalls: the full-state interior point's active set,
    polished, is proxsuite's optimum (proxsuite takes ~40 s on these 300 steps)."""
    dt = 0.00025
    problem = SmoothingProblem.build(step_reference(dt, 300, 0.004), dt, Weights.paper(), BUNDLED)
    banded = solve_banded_qp(problem)
    assert banded.form == "full-state" and not banded.unpolished and banded.polish_solves >= 1
    assert np.any(banded.active["jerk"])
    j_qp = problem.cost(problem.integrate(solve_horizon_qp(problem).jerk))
    assert abs(banded.cost - j_qp) <= 1e-9 * j_qp
    problem.check_limits(banded.trajectory, tolerance=1e-12)


def test_small_dt_never_takes_proxsuite(monkeypatch: pytest.MonkeyPatch) -> None:
    """smooth() at dt = 0.25 ms with dependent active limits: a banded plan, no proxsuite."""
    def refused(problem: SmoothingProblem) -> None:
        raise AssertionError("the proxsuite whole-horizon QP was called")

    monkeypatch.setattr(smooth_module, "solve_horizon_qp", refused)
    dt = 0.00025
    res = smooth(step_reference(dt, 1600, 0.05), dt, limits=BUNDLED, names=["left", "right"])
    assert res.method == "banded" and "velocity or position" in res.fallback
    assert np.abs(res.velocity).max() <= 0.2 + 1e-9 and np.abs(res.jerk).max() <= 16.0 + 1e-12
    assert np.all(np.abs(res.acceleration[-1]) <= 1e-12)


def test_tiny_jerk_limit_is_solved_not_stalled() -> None:
    """Jerk 1e-6 with acceleration 0.8 (the issue's 15-minute case): the motion barely leaves
    the start, and that is the optimum (zero jerk is feasible whatever the limits; J is
    within the jerk limit's reach of its value at zero jerk)."""
    ref = step_reference(0.002, 1000, 0.05)
    limits = Limits(jerk=1e-6, acceleration=0.8, velocity=0.2)
    res = smooth(ref, 0.002, limits=limits)
    problem = SmoothingProblem.build(ref, 0.002, limits=limits)
    assert np.abs(res.jerk).max() <= 1e-6 * (1 + 1e-12)
    assert res.cost <= problem.cost(problem.integrate(np.zeros((1000, 2))))
    for stationarity, excess in kkt_residual(problem, res.jerk):
        assert stationarity <= 1e-7 and excess <= 1e-15


# --- smooth()'s inputs ---------------------------------------------------------------------

REF = step_reference(0.004, 30, 0.05)


@pytest.mark.parametrize("reference,match", [
    (np.zeros((1, 2)), r"reference: .*at least 2 samples.*\(1, 2\)"),
    (np.zeros(1), r"reference: .*at least 2 samples"),
    (np.zeros((3, 2, 2)), r"reference: .*shape \(3, 2, 2\)"),
    (np.zeros((3, 0)), r"reference: .*1 actuator"),
    ([[0.0, 1.0], [0.0, "a"]], r"reference: expected real numbers, found str"),
    ("abc", r"reference: expected real numbers"),
    (np.ones((5, 2), dtype=bool), r"reference: expected real numbers, found bool"),
    ([[0.0, 1.0], [0.0]], r"reference: expected real numbers"),
], ids=["one-sample", "one-sample-1d", "3d", "no-actuator", "string-entry", "string", "booleans", "ragged"])
def test_bad_reference(reference: object, match: str) -> None:
    with pytest.raises(InputError, match=match):
        smooth(reference, 0.004)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_reference_names_sample_and_time(bad: float) -> None:
    ref = REF.copy()
    ref[7, 1] = bad
    with pytest.raises(InputError, match=r"reference: expected finite values, found .* at sample 7 "
                                         r"\(t = 0.028 s\), actuator 1"):
        smooth(ref, 0.004)


@pytest.mark.parametrize("dt", ["0.004", True, None, np.inf, 0.0, -1e-3, [0.004]])
def test_bad_time_step_types(dt: object) -> None:
    with pytest.raises(ConfigError, match="dt: expected a finite time step > 0"):
        smooth(REF, dt)  # type: ignore[arg-type]


@pytest.mark.parametrize("field,value,match", [
    ("cr", "2000", r"weights.cr: expected real numbers, found str"),
    ("ca", True, r"weights.ca: expected real numbers, found bool"),
    ("cfv", [300.0, False], r"weights.cfv: expected real numbers, found bool"),
    ("cfa", [1.0, 2.0, 3.0], r"weights.cfa: expected a number or one per actuator, shape \(2,\)"),
    ("cr", [2000.0, np.nan], r"weights.cr: .*finite"),
    ("ca", -0.1, r"weights.ca: .*>= 0"),
])
def test_bad_weight_values(field: str, value: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        smooth(REF, 0.004, weights={field: value})


@pytest.mark.parametrize("limits,match", [
    ({"jerk": 0.0}, r"limits.jerk: .*> 0"),
    ({"velocity": [0.2, 0.0]}, r"limits.velocity: .*> 0"),
    ({"velocity": -0.2}, r"limits.velocity: .*> 0"),
    ({"acceleration": 0.0}, r"limits.acceleration: .*> 0"),
    ({"jerk": np.nan}, r"limits.jerk: .*> 0"),
    ({"jerk": "16"}, r"limits.jerk: expected real numbers, found str"),
    ({"velocity": True}, r"limits.velocity: expected real numbers, found bool"),
    ({"position": (0.1, 0.1)}, r"limits.position: need lower < upper"),
    ({"position": (0.1, -0.1)}, r"limits.position: need lower < upper"),
    ({"position": 0.1}, r"limits.position: expected \(lower, upper\)"),
    ({"position": (np.nan, 1.0)}, r"limits.position"),
    ({"position": ("a", 1.0)}, r"limits.position lower: expected real numbers"),
])
def test_bad_limit_values(limits: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        smooth(REF, 0.004, limits=limits)


@pytest.mark.parametrize("names,match", [("left", "names: expected a list of 2 strings"),
                                         ([1, 2], "names: expected a list of 2 strings"),
                                         (["left"], r"names: expected 2 names")])
def test_bad_names(names: object, match: str) -> None:
    with pytest.raises(InputError, match=match):
        smooth(REF, 0.004, names=names)  # type: ignore[arg-type]


def test_input_errors_are_redres_errors_and_value_errors() -> None:
    with pytest.raises(RedresError):
        smooth(np.zeros((1, 2)), 0.004)
    with pytest.raises(ValueError):
        smooth(np.zeros((1, 2)), 0.004)
    with pytest.raises(InputError, match="method must be one of"):
        smooth(REF, 0.004, method="ilqr")


def test_infinite_limits_mean_none() -> None:
    unlimited = smooth(REF, 0.004, method="banded")
    infinite = smooth(REF, 0.004, limits={"jerk": np.inf, "velocity": [np.inf, np.inf],
                                          "position": (-np.inf, np.inf)}, method="banded")
    assert np.array_equal(unlimited.jerk, infinite.jerk)
