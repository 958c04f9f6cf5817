# SPDX-License-Identifier: BSD-3-Clause
"""Checks of the closed-form 3PRRR reference (tests/reference/prrr_closed_form).

The reference is what the generic closed-chain kinematics is checked
against, so it is checked here on its own: geometry at IK solutions, eq. 14
literally, A and B against finite differences of the closure constraint,
J = A^-1 B against finite differences of a numerically re-solved pose, the
meaning of det A = 0 (concurrent distal lines), and its use in the robot
description and the pick-and-place task. No redres import.
"""

from __future__ import annotations

import itertools
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import fsolve

from reference import prrr_closed_form as cf

ROOT = Path(__file__).resolve().parents[1]
XACRO = ROOT / "redres" / "robots" / "3prrr" / "3prrr.urdf.xacro"
TASK = ROOT / "redres" / "robots" / "3prrr" / "tasks" / "pick_and_place.toml"
GEO = cf.geometry()
MODES = [np.array(m) for m in itertools.product((1, -1), repeat=3)]
ACTIVE = {"3RRR": (), "PRRR+2RRR": (0,), "2PRRR+RRR": (0, 1),
          "3PRRR": (0, 1, 2)}


def u(phi):
    return np.array([np.cos(phi), np.sin(phi)])


def random_configs(n, seed, mode, active=(0, 1, 2), min_det=0.2, min_b=0.2):
    """Random well-conditioned (pose, zeta, theta, beta) in a working mode."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        pose = np.array([*rng.uniform(-0.1, 0.1, 2), rng.uniform(-0.8, 0.8)])
        zeta = np.zeros(3)
        zeta[list(active)] = rng.uniform(-0.2, 0.2, len(active))
        try:
            th, be = cf.inverse_kinematics(pose, zeta, mode)
        except cf.Unreachable:
            continue
        A, _ = cf.singularity_matrices(pose, zeta, th, be)
        An = A / GEO.l3
        An[:, 2] /= GEO.h
        if abs(np.linalg.det(An)) < min_det:
            continue
        if np.min(np.abs(np.sin(be - th))) < min_b:
            continue
        out.append((pose, zeta, th, be))
    return out


# ------------------------------------------------------------ geometry ---
def test_geometry_table1():
    assert (GEO.h, GEO.a, GEO.l2, GEO.l3) == (0.0597, 0.2598, 0.191, 0.232)
    assert GEO.zeta_max == 0.2492
    np.testing.assert_allclose(GEO.gammas, [0, 2 * np.pi / 3, 4 * np.pi / 3])
    assert GEO.l_t == pytest.approx(np.sqrt(0.191**2 + 0.232**2))


def test_points_follow_design_convention():
    rng = np.random.default_rng(1)
    pose = np.array([0.03, -0.02, 0.4])
    zeta = rng.uniform(-0.2, 0.2, 3)
    A = cf.carriage_points(zeta)
    C = cf.platform_points(pose)
    for i, g in enumerate(GEO.gammas):
        np.testing.assert_allclose(A[i], GEO.a * u(g + np.pi / 2) + zeta[i] * u(g))
        np.testing.assert_allclose(C[i], pose[:2] + GEO.h * u(pose[2] + g + np.pi / 2))
    np.testing.assert_allclose(cf.distances_AC(pose, zeta),
                               np.linalg.norm(C - A, axis=1))
    # home: |A_iC_i| = a - h
    np.testing.assert_allclose(cf.distances_AC(np.zeros(3), np.zeros(3)),
                               GEO.a - GEO.h)


# --------------------------------------------------- inverse kinematics ---
@pytest.mark.parametrize("mode", MODES, ids=str)
def test_ik_closes_every_leg(mode):
    rng = np.random.default_rng(2)
    pose = np.column_stack([rng.uniform(-0.1, 0.1, (50, 2)),
                            rng.uniform(-1, 1, 50)]).reshape(5, 10, 3)
    zeta = rng.uniform(-0.2, 0.2, (5, 10, 3))
    th, be = cf.inverse_kinematics(pose, zeta, mode, on_unreachable="nan")
    ok = np.isfinite(th)
    assert ok.mean() > 0.5 and th.shape == (5, 10, 3)
    A = cf.carriage_points(zeta)
    B = cf.elbow_points(zeta, th)
    C = cf.platform_points(pose)
    np.testing.assert_allclose(np.linalg.norm(B - A, axis=-1)[ok], GEO.l2)
    np.testing.assert_allclose(np.linalg.norm(C - B, axis=-1)[ok], GEO.l3,
                               atol=1e-12)
    # beta is the absolute angle of B -> C
    d = C - B
    np.testing.assert_allclose(be[ok], np.arctan2(d[..., 1], d[..., 0])[ok])
    assert np.all(np.abs(cf.closure_residual(pose, zeta, th)[ok]) < 1e-13)
    # the eq. 14 sign puts B to the left (+1) / right (-1) of A -> C
    side = np.sign((C - A)[..., 0] * (B - A)[..., 1] - (C - A)[..., 1] * (B - A)[..., 0])
    np.testing.assert_array_equal(side[ok], np.broadcast_to(mode, side.shape)[ok])


@pytest.mark.parametrize("mode", MODES, ids=str)
def test_ik_equals_eq14_literally(mode):
    """theta = 2 atan((-e1 + s sqrt(e1^2 + e2^2 - e3^2)) / (e3 - e2))."""
    for pose, zeta, th, _ in random_configs(20, 3, mode):
        rho = cf.platform_points(pose) - cf.carriage_points(zeta)
        e1 = -2 * GEO.l2 * rho[:, 1]
        e2 = -2 * GEO.l2 * rho[:, 0]
        e3 = np.sum(rho**2, axis=1) + GEO.l2**2 - GEO.l3**2
        th14 = 2 * np.arctan((-e1 + mode * np.sqrt(e1**2 + e2**2 - e3**2)) / (e3 - e2))
        np.testing.assert_allclose(np.angle(np.exp(1j * (th14 - th))), 0, atol=1e-10)
        np.testing.assert_allclose(cf.discriminant(pose, zeta), e1**2 + e2**2 - e3**2)


@pytest.mark.parametrize("mode", MODES, ids=str)
def test_working_mode_round_trip(mode):
    for pose, zeta, th, be in random_configs(20, 4, mode):
        np.testing.assert_array_equal(cf.working_mode(th, be), mode)
        th2, be2 = cf.inverse_kinematics(pose, zeta, cf.working_mode(th, be))
        np.testing.assert_allclose(th2, th)
        np.testing.assert_allclose(be2, be)


def test_unreachable_is_reported_with_leg_and_shortfall():
    pose = np.array([[0.0, 0.0, 0.0], [0.0, 0.22, 0.0]])   # leg 1 folded
    zeta = np.zeros((2, 3))
    r = cf.distances_AC(pose, zeta)
    assert r[1, 0] < abs(GEO.l2 - GEO.l3)
    assert cf.discriminant(pose, zeta)[1, 0] < 0
    assert np.all(cf.discriminant(pose, zeta)[0] > 0)
    with pytest.raises(cf.Unreachable) as err:
        cf.inverse_kinematics(pose, zeta, [1, 1, 1])
    assert err.value.leg == 1 and err.value.index == (1,)
    assert err.value.shortfall == pytest.approx(abs(GEO.l2 - GEO.l3) - r[1, 0])
    assert "leg 1" in str(err.value)
    th, be = cf.inverse_kinematics(pose, zeta, [1, 1, 1], on_unreachable="nan")
    assert np.isnan(th[1, 0]) and np.isnan(be[1, 0])
    assert np.all(np.isfinite(th[0]))


def test_discriminant_sign_is_reachability():
    rng = np.random.default_rng(5)
    pose = np.column_stack([rng.uniform(-0.3, 0.3, (2000, 2)),
                            rng.uniform(-np.pi, np.pi, 2000)])
    zeta = rng.uniform(-0.25, 0.25, (2000, 3))
    r = cf.distances_AC(pose, zeta)
    inside = (r > abs(GEO.l2 - GEO.l3)) & (r < GEO.l2 + GEO.l3)
    np.testing.assert_array_equal(cf.discriminant(pose, zeta) > 0, inside)


# --------------------------------------------------------- A, B and J ----
def constraint(pose, theta, zeta):
    """f_i = |C_i - B_i|^2 - l3^2, written out independently."""
    f = np.empty(3)
    for i, g in enumerate(GEO.gammas):
        Ai = GEO.a * u(g + np.pi / 2) + zeta[i] * u(g)
        Bi = Ai + GEO.l2 * u(theta[i])
        Ci = pose[:2] + GEO.h * u(pose[2] + g + np.pi / 2)
        f[i] = np.sum((Ci - Bi) ** 2) - GEO.l3**2
    return f


@pytest.mark.parametrize("variant", ACTIVE)
@pytest.mark.parametrize("mode", [MODES[0], MODES[-1], MODES[3]], ids=str)
def test_A_B_are_the_constraint_derivatives(variant, mode):
    """A X' = B Theta' from d/dt f = 0: A = df/dX / 2,
    B = -df/dTheta / 2, by central differences."""
    active = ACTIVE[variant]
    eps = 1e-6
    for pose, zeta, th, be in random_configs(10, 6, mode, active):
        A, B = cf.singularity_matrices(pose, zeta, th, be, active)
        assert B.shape == (3, 3 + len(active))
        dfdX = np.empty((3, 3))
        for j in range(3):
            e = np.zeros(3)
            e[j] = eps
            dfdX[:, j] = (constraint(pose + e, th, zeta)
                          - constraint(pose - e, th, zeta)) / (2 * eps)
        dfdT = np.empty((3, 3 + len(active)))
        for j in range(3):
            e = np.zeros(3)
            e[j] = eps
            dfdT[:, j] = (constraint(pose, th + e, zeta)
                          - constraint(pose, th - e, zeta)) / (2 * eps)
        for m, i in enumerate(active):
            e = np.zeros(3)
            e[i] = eps
            dfdT[:, 3 + m] = (constraint(pose, th, zeta + e)
                              - constraint(pose, th, zeta - e)) / (2 * eps)
        np.testing.assert_allclose(A, dfdX / 2, atol=1e-9)
        np.testing.assert_allclose(B, -dfdT / 2, atol=1e-9)


def test_A_row_formula_and_sign_of_paper():
    """a_i3 = l3 h sin(beta - gamma - alpha - pi/2) (paper eq. 16 with its
    lower sign) and b_i,zeta = +l3 cos(beta - gamma)."""
    for pose, zeta, th, be in random_configs(10, 7, MODES[0]):
        A, B = cf.singularity_matrices(pose, zeta, th, be, (0, 1, 2))
        g, al = GEO.gammas, pose[2]
        np.testing.assert_allclose(A[:, 2], GEO.l3 * GEO.h * np.sin(be - g - al - np.pi / 2))
        np.testing.assert_allclose(np.diag(B[:, :3]), GEO.l2 * GEO.l3 * np.sin(be - th))
        np.testing.assert_allclose(np.diag(B[:, 3:]), GEO.l3 * np.cos(be - g))


def solve_pose(theta, zeta, guess):
    sol, info, ier, msg = fsolve(lambda X: constraint(X, theta, zeta), guess,
                                 xtol=1e-14, full_output=True)
    assert np.max(np.abs(constraint(sol, theta, zeta))) < 1e-15, msg
    return sol


@pytest.mark.parametrize("variant", ACTIVE)
def test_J_columns_by_re_solving_the_pose(variant):
    """Column j of J = d X / d Theta_j with the other actuators fixed."""
    active = ACTIVE[variant]
    eps = 1e-6
    for pose, zeta, th, be in random_configs(6, 8, MODES[0], active):
        J = cf.jacobian(pose, zeta, th, be, active)
        for j in range(3 + len(active)):
            dth, dz = np.zeros(3), np.zeros(3)
            if j < 3:
                dth[j] = eps
            else:
                dz[active[j - 3]] = eps
            Xp = solve_pose(th + dth, zeta + dz, pose)
            Xm = solve_pose(th - dth, zeta - dz, pose)
            np.testing.assert_allclose(J[:, j], (Xp - Xm) / (2 * eps),
                                       rtol=1e-5, atol=1e-7)


def test_locked_legs_have_no_column_and_order_is_leg_order():
    pose, zeta, th, be = random_configs(1, 9, MODES[0], (0, 2))[0]
    _, B = cf.singularity_matrices(pose, zeta, th, be, (0, 2))
    assert B.shape == (3, 5)
    assert B[0, 3] != 0 and B[2, 4] != 0
    assert B[1, 3] == B[1, 4] == 0 and B[0, 4] == 0 and B[2, 3] == 0
    with pytest.raises(ValueError):
        cf.singularity_matrices(pose, zeta, th, be, (2, 0))


def test_vectorised_matrices_match_pointwise():
    cfgs = random_configs(12, 10, MODES[0])
    P = np.array([c[0] for c in cfgs]).reshape(3, 4, 3)
    Z = np.array([c[1] for c in cfgs]).reshape(3, 4, 3)
    th, be = cf.inverse_kinematics(P, Z, MODES[0])
    A, B = cf.singularity_matrices(P, Z, th, be, (0, 1, 2))
    assert A.shape == (3, 4, 3, 3) and B.shape == (3, 4, 3, 6)
    for k, (pose, zeta, t1, b1) in enumerate(cfgs):
        A1, B1 = cf.singularity_matrices(pose, zeta, t1, b1, (0, 1, 2))
        np.testing.assert_allclose(A[k // 4, k % 4], A1)
        np.testing.assert_allclose(B[k // 4, k % 4], B1)


def test_type_two_singularity_is_concurrent_distal_lines():
    """At the origin in mode +++, det A vanishes at some alpha in (-45, -35)
    deg; there the three distal lines B_iC_i meet in one point."""
    def det(al):
        pose = np.array([0.0, 0.0, al])
        th, be = cf.inverse_kinematics(pose, np.zeros(3), MODES[0])
        return np.linalg.det(cf.singularity_matrices(pose, np.zeros(3), th, be)[0])

    lo, hi = np.radians(-45), np.radians(-35)
    assert det(lo) * det(hi) < 0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if det(lo) * det(mid) <= 0 else (mid, hi)
    pose = np.array([0.0, 0.0, 0.5 * (lo + hi)])
    th, be = cf.inverse_kinematics(pose, np.zeros(3), MODES[0])
    C = cf.platform_points(pose)
    # intersection of lines 1 and 2, distance of line 3 from it
    d = np.column_stack([u(be[0]), -u(be[1])])
    s = np.linalg.solve(d, C[1] - C[0])
    P = C[0] + s[0] * u(be[0])
    n3 = np.array([-np.sin(be[2]), np.cos(be[2])])
    assert abs(n3 @ (P - C[2])) < 1e-9
    # and a_i is l3 times the line's Pluecker coordinates about X
    A, _ = cf.singularity_matrices(pose, np.zeros(3), th, be)
    for i in range(3):
        r = C[i] - pose[:2]
        m = r[0] * np.sin(be[i]) - r[1] * np.cos(be[i])
        np.testing.assert_allclose(A[i], GEO.l3 * np.array([*u(be[i]), m]),
                                   atol=1e-12)


def test_forward_kinematics_inverts_ik():
    rng = np.random.default_rng(11)
    for pose, zeta, th, _ in random_configs(20, 12, MODES[0]):
        guess = pose + rng.normal(0, [0.005, 0.005, 0.02])
        X, res = cf.forward_kinematics(th, zeta, guess)
        np.testing.assert_allclose(X, pose, atol=1e-10)
        assert np.max(np.abs(res)) < 1e-12


def test_inverse_condition_number():
    M = np.diag([2.0, 1.0, 0.5])
    assert cf.inverse_condition_number(M) == pytest.approx(0.25)
    M2 = np.stack([M, np.full((3, 3), np.nan)])
    icn = cf.inverse_condition_number(M2)
    assert icn[0] == pytest.approx(0.25) and np.isnan(icn[1])


# ---------------------------------------- the robot description (xacro) ---
def _expand(variant):
    xacrodoc = pytest.importorskip("xacrodoc")
    return xacrodoc.XacroDoc.from_file(str(XACRO), subargs={"variant": variant}
                                       ).to_urdf_string()


@pytest.mark.parametrize("variant,nq", [("3RRR", 9), ("PRRR+2RRR", 10),
                                        ("2PRRR+RRR", 11), ("3PRRR", 12)])
def test_xacro_home_matches_closed_forms(variant, nq):
    """pinocchio's frames at the xacro's <home> agree with the closed forms
    (home mode +1 in every leg): distal ends on C_i, A_i and C_i in place."""
    pin = pytest.importorskip("pinocchio")
    import xml.etree.ElementTree as ET

    urdf = _expand(variant)
    model = pin.buildModelFromXML(urdf)
    assert model.nq == model.nv == nq
    names = set(model.names) - {"universe"}
    assert {"x", "y", "alpha"} <= names
    root = ET.fromstring(urdf)
    home = {j.get("name"): float(j.get("value"))
            for j in root.find("redres/home")}
    assert set(home) == names
    q = np.zeros(model.nq)
    for name, value in home.items():
        q[model.idx_qs[model.getJointId(name)]] = value
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    th, be = cf.inverse_kinematics(np.zeros(3), np.zeros(3), MODES[0])
    np.testing.assert_allclose([home[f"theta_{i}"] for i in (1, 2, 3)], th,
                               atol=1e-9)
    np.testing.assert_allclose([home[f"beta_{i}"] for i in (1, 2, 3)],
                               np.angle(np.exp(1j * (be - th))), atol=1e-9)
    A = cf.carriage_points(np.zeros(3))
    C = cf.platform_points(np.zeros(3))
    for i in range(3):
        end = data.oMf[model.getFrameId(f"distal_{i + 1}")].act(
            np.array([GEO.l3, 0.0, 0.0]))
        c = data.oMf[model.getFrameId(f"C_{i + 1}")].translation
        a = data.oMf[model.getFrameId(f"A_{i + 1}")].translation
        np.testing.assert_allclose(end, [*C[i], 0.0], atol=1e-4)
        np.testing.assert_allclose(c, [*C[i], 0.0], atol=1e-12)
        np.testing.assert_allclose(a, [*A[i], 0.0], atol=1e-12)


def test_xacro_rejects_unknown_variant():
    with pytest.raises(Exception, match="unknown variant"):
        _expand("4PRRR")


# ---------------------------------------------- the pick-and-place task ---
def test_pick_and_place_task_has_the_papers_property():
    """With zeta = 0 the 3RRR reaches the whole path with margin and det A
    changes sign exactly twice (once per segment, cleanly)."""
    with open(TASK, "rb") as f:
        task = tomllib.load(f)
    assert task["coordinates"] == ["x", "y", "rz"] and task["profile"] == "quintic"
    P = np.asarray(task["poses"], dtype=float)
    dur = np.asarray(task["durations"], dtype=float)
    assert P.shape == (3, 3) and dur.shape == (2,)
    dt = task["dt"]
    ends = np.concatenate([[0.0], np.cumsum(dur)])
    t = np.arange(int(round(ends[-1] / dt)) + 1) * dt
    seg = np.clip(np.searchsorted(ends, t, side="right") - 1, 0, 1)
    tau = (t - ends[seg]) / dur[seg]
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    X = P[seg] + (P[seg + 1] - P[seg]) * s[:, None]
    z = np.zeros_like(X)
    r = cf.distances_AC(X, z)
    assert np.min(np.minimum(r - abs(GEO.l2 - GEO.l3), GEO.l2 + GEO.l3 - r)) > 0.05
    th, be = cf.inverse_kinematics(X, z, MODES[0])
    np.testing.assert_array_equal(cf.working_mode(th, be), 1)
    det = np.linalg.det(cf.singularity_matrices(X, z, th, be)[0])
    home_det = np.linalg.det(cf.singularity_matrices(
        np.zeros(3), np.zeros(3), *cf.inverse_kinematics(np.zeros(3), np.zeros(3), MODES[0]))[0])
    assert np.sign(det[0]) == np.sign(home_det)
    k = np.nonzero(np.sign(det[1:]) != np.sign(det[:-1]))[0]
    assert len(k) == 2 and sorted(seg[k]) == [0, 1]
    slope = np.abs(np.gradient(det, t))[k]
    assert np.all(slope > abs(home_det))
