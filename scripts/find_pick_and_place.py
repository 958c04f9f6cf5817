#!/usr/bin/env python3
# SPDX-License-Identifier: BSD-3-Clause
"""How the poses of ``pick_and_place.toml`` were chosen, reproducibly.

The paper (section 4, fig. 6) gives its three pick-and-place poses only in a
figure, so we choose our own, with the closed forms of
``tests/reference/prrr_closed_form.py`` (DESIGN.md's convention), the home
working mode of ``3prrr.urdf.xacro`` (eq. 14's sign s_i = +1 in every leg)
and the task's profile (quintic per segment, 1 s each, dt = 2 ms).

A candidate (three poses on a lattice: x, y every 1 cm in [-0.10, 0.10] m,
alpha every 5 deg in [-60, 60] deg) is *admissible* if

1. the 3RRR (zeta = 0) reaches the whole path in the home working mode with
   margin: |A_iC_i| stays >= MARGIN inside [|l2 - l3|, l2 + l3];
2. det A of the 3RRR has the home sign at pose 1 and changes sign exactly
   once per segment, inside the fast middle of the quintic
   (tau in [0.25, 0.75]) and cleanly: |d det A/dt| at the crossing
   >= SLOPE_MIN |det A(home)| per second;
3. it looks like a pick-and-place: positions >= 8 cm apart, |alpha| <= 60 deg,
   |delta alpha| <= 75 deg per segment;
4. the 3PRRR can avoid the crossings pose by pose: at every sample, some
   zeta on a grid in [-0.2, 0.2]^3 keeps det A of the home sign, |A_iC_i|
   >= 3 cm inside its bounds and sigma_min/sigma_max(A_n) >= ICN_MIN.

A_n is A with its third column divided by h (alpha-dot expressed as the
speed of a point at radius h), so that its condition number is
dimensionless; the raw A's is reported too. Among admissible candidates the
score (printed) favours a robust 3PRRR escape, clean crossings and small
rotations. The best dozen are ranked again by a smooth carriage motion
(clamped cubic spline, knots every 0.25 s, starting at zeta = 0, speed
<= 0.2 m/s, acceleration <= 1 m/s^2: the carriage's reflected rotor inertia,
~585 kg, allows ~0.87 m/s^2 at the nominal 515 N); the winner is reported at
dt = 2 ms for each redundant variant (zeta grid every 10 ms, and the smooth
motion), to show what continuous carriage motions within +-0.2 m achieve.

Usage (from the repository root; the search takes a few minutes)::

    PY=.venv/bin/python; S=scripts/find_pick_and_place.py
    $PY $S            # search + report
    $PY $S --check    # report on the poses of pick_and_place.toml (~1-2 min)
    $PY $S --write    # search, then write pick_and_place.toml (atomically)
"""

from __future__ import annotations

import argparse
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from tests.reference import prrr_closed_form as cf  # noqa: E402

TOML = ROOT / "redres" / "robots" / "3prrr" / "tasks" / "pick_and_place.toml"
GEO = cf.geometry()
LO, HI = abs(GEO.l2 - GEO.l3), GEO.l2 + GEO.l3
MODE = np.array([1, 1, 1])          # home working mode (eq. 14 sign per leg)
DT = 0.002                          # [s]
DURATIONS = (1.0, 1.0)              # [s]
MARGIN = 0.05                       # [m] reach margin of the 3RRR
SLOPE_MIN = 1.0                     # [1/s] relative |d det A/dt| at crossings
ICN_MIN = 0.3                       # per-sample escape of the 3PRRR
ZETA_SEARCH = 0.2                   # [m] carriage range searched
ZETA_MARGIN = 0.03                  # [m] reach margin required with zeta
V_MAX = 0.2                         # [m/s] carriage speed (1200 rpm, 10 mm lead)
A_MAX = 1.0                         # [m/s^2] carriage acceleration (README)
VARIANTS = {"PRRR+2RRR": (0,), "2PRRR+RRR": (0, 1), "3PRRR": (0, 1, 2)}


# ------------------------------------------------------------------ path --
def sample_path(poses, durations=DURATIONS, dt=DT):
    """Quintic per segment (zero velocity and acceleration at each pose).

    Returns t (n,), X (n, 3), segment index (n,), tau in [0, 1] (n,).
    """
    poses = np.asarray(poses, dtype=float)
    ends = np.concatenate([[0.0], np.cumsum(durations)])
    t = np.arange(int(round(ends[-1] / dt)) + 1) * dt
    seg = np.clip(np.searchsorted(ends, t, side="right") - 1, 0,
                  len(durations) - 1)
    tau = (t - ends[seg]) / np.asarray(durations)[seg]
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    X = poses[seg] + (poses[seg + 1] - poses[seg]) * s[:, None]
    return t, X, seg, tau


def reach_margin(X, zeta):
    """min over legs of the distance of |A_iC_i| to its bounds [m]."""
    r = cf.distances_AC(X, zeta)
    return np.min(np.minimum(r - LO, HI - r), axis=-1)


def det_icn(X, zeta):
    """det A (raw), ICN of A (raw) and ICN of A_n (third column / h), by SVD."""
    th, be = cf.inverse_kinematics(X, zeta, MODE, on_unreachable="nan")
    A, _ = cf.singularity_matrices(X, zeta, th, be)
    with np.errstate(invalid="ignore"):
        det = np.linalg.det(A)
    icn_raw = cf.inverse_condition_number(A)
    An = A.copy()
    An[..., 2] /= GEO.h
    icn = cf.inverse_condition_number(An)
    return det, icn_raw, icn


def _det3(M):
    return (M[..., 0, 0] * (M[..., 1, 1] * M[..., 2, 2] - M[..., 1, 2] * M[..., 2, 1])
            - M[..., 0, 1] * (M[..., 1, 0] * M[..., 2, 2] - M[..., 1, 2] * M[..., 2, 0])
            + M[..., 0, 2] * (M[..., 1, 0] * M[..., 2, 1] - M[..., 1, 1] * M[..., 2, 0]))


def det_icn_fast(X, zeta):
    """det A and ICN(A_n) from the closed-form eigenvalues of A_n^T A_n
    (trigonometric method): for the search and the optimiser only (agrees
    with the SVD to ~1e-8); reported figures use :func:`det_icn`."""
    th, be = cf.inverse_kinematics(X, zeta, MODE, on_unreachable="nan")
    A, _ = cf.singularity_matrices(X, zeta, th, be)
    A[..., 2] /= GEO.h
    det = _det3(A)
    M = np.einsum("...ki,...kj->...ij", A, A)
    q = np.trace(M, axis1=-2, axis2=-1) / 3.0
    p1 = M[..., 0, 1] ** 2 + M[..., 0, 2] ** 2 + M[..., 1, 2] ** 2
    p2 = ((M[..., 0, 0] - q) ** 2 + (M[..., 1, 1] - q) ** 2
          + (M[..., 2, 2] - q) ** 2 + 2.0 * p1)
    pp = np.sqrt(p2 / 6.0)
    safe = np.where(pp > 0, pp, 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        Bm = (M - q[..., None, None] * np.eye(3)) / safe[..., None, None]
        phi = np.arccos(np.clip(_det3(Bm) / 2.0, -1.0, 1.0)) / 3.0
        lmax = q + 2.0 * pp * np.cos(phi)
        lmin = q + 2.0 * pp * np.cos(phi + 2.0 * np.pi / 3.0)
        icn = np.sqrt(np.maximum(lmin, 0.0) / lmax)
    icn = np.where(pp > 0, icn, 1.0)
    icn = np.where(np.isfinite(det), icn, np.nan)
    return det * GEO.h, icn


HOME_DET = float(det_icn(np.zeros(3), np.zeros(3))[0])
HOME_SIGN = np.sign(HOME_DET)


def crossings(t, det):
    """Sign changes of det: list of (time by linear interpolation, index)."""
    k = np.nonzero(np.sign(det[1:]) != np.sign(det[:-1]))[0]
    tc = t[k] - det[k] * (t[k + 1] - t[k]) / (det[k + 1] - det[k])
    return list(zip(tc, k))


# ---------------------------------------------------- zeta grid search ---
def zeta_grid(active, n):
    g = np.linspace(-ZETA_SEARCH, ZETA_SEARCH, n)
    mesh = np.stack(np.meshgrid(*([g] * len(active)), indexing="ij"), -1)
    Z = np.zeros(mesh.shape[:-1] + (3,))
    Z[..., list(active)] = mesh
    return Z.reshape(-1, 3)


def best_zeta(X, active, n=9, chunk=64):
    """Per sample: max over the zeta grid of ICN(A_n) with det A of the home
    sign and reach margin >= ZETA_MARGIN. Returns (best icn, argmax zeta)."""
    Z = zeta_grid(active, n)
    best = np.empty(len(X))
    arg = np.empty((len(X), 3))
    for k0 in range(0, len(X), chunk):
        XX = np.broadcast_to(X[k0:k0 + chunk, None, :],
                             (min(chunk, len(X) - k0), len(Z), 3))
        ZZ = np.broadcast_to(Z, XX.shape)
        det, _, icn = det_icn(XX, ZZ)
        ok = (np.sign(det) == HOME_SIGN) & (reach_margin(XX, ZZ) >= ZETA_MARGIN)
        val = np.where(ok & np.isfinite(icn), icn, 0.0)
        j = np.argmax(val, axis=1)
        best[k0:k0 + chunk] = val[np.arange(len(j)), j]
        arg[k0:k0 + chunk] = Z[j]
    return best, arg


# ------------------------------------------------- smooth zeta motion ----
def smooth_zeta(poses, active, zeta0=None, knot_dt=0.25, k_soft=60.0,
                opt_dt=0.01, maxiter=500):
    """Optimise a clamped cubic spline zeta(t) (zeta(0) = 0, zero end
    velocities, knots every ``knot_dt``) maximising the soft-min over t of
    sign(det A) ICN(A_n), with |zeta| <= ZETA_SEARCH, |zeta'| <= V_MAX,
    |zeta''| <= A_MAX and reach margin >= ZETA_MARGIN as penalties.

    The optimisation samples the path every ``opt_dt`` (L-BFGS-B, batched
    forward-difference gradient); the result is evaluated at DT with SVDs.
    ``zeta0``: initial knot values (n_knots - 1, n_active), zeros if None.
    Returns the details of the motion found.
    """
    na = len(active)
    t_o, X_o, _, _ = sample_path(poses, dt=opt_dt)
    knots = np.arange(0.0, t_o[-1] + 1e-9, knot_dt)
    npar = (len(knots) - 1) * na

    def spline(pb):
        """Splines for a batch of parameter vectors pb (m, npar)."""
        m = len(pb)
        vals = np.zeros((len(knots), m, na))
        vals[1:] = pb.reshape(m, len(knots) - 1, na).transpose(1, 0, 2)
        return CubicSpline(knots, vals, bc_type="clamped")

    def cost_batch(pb):
        cs = spline(pb)
        za, v, a = cs(t_o), cs(t_o, 1), cs(t_o, 2)     # (n, m, na)
        Z = np.zeros(za.shape[:2] + (3,))
        Z[..., list(active)] = za
        Xb = np.broadcast_to(X_o[:, None, :], Z.shape)
        det, icn = det_icn_fast(Xb, Z)
        f = np.where(np.isfinite(icn), icn * np.sign(det) * HOME_SIGN, -1.0)
        soft = -np.log(np.mean(np.exp(-k_soft * f), axis=0)) / k_soft
        pen = (np.sum(np.maximum(np.abs(za) - ZETA_SEARCH, 0.0) ** 2, (0, 2))
               + np.sum(np.maximum(ZETA_MARGIN - reach_margin(Xb, Z), 0.0) ** 2, 0)
               + np.sum(np.maximum(np.abs(v) - V_MAX, 0.0) ** 2, (0, 2))
               + 1e-2 * np.sum(np.maximum(np.abs(a) - A_MAX, 0.0) ** 2, (0, 2)))
        return -soft + 1e4 * pen

    eps = 1e-6

    def fun_jac(p):
        pb = np.vstack([p, p + eps * np.eye(npar)])
        c = cost_batch(pb)
        return c[0], (c[1:] - c[0]) / eps

    p0 = np.zeros(npar) if zeta0 is None else np.ravel(zeta0)
    res = minimize(fun_jac, p0, jac=True, method="L-BFGS-B",
                   bounds=[(-ZETA_SEARCH, ZETA_SEARCH)] * npar,
                   options={"maxiter": maxiter})
    # evaluate at DT, with SVDs
    t, X, _, _ = sample_path(poses)
    cs = spline(res.x[None])
    Z = np.zeros((len(t), 3))
    Z[:, list(active)] = cs(t)[:, 0]
    det, _, icn = det_icn(X, Z)
    f = np.where(np.isfinite(icn), icn * np.sign(det) * HOME_SIGN, -1.0)
    return {"min_signed_icn": float(f.min()),
            "t_at_min": float(t[np.argmin(f)]),
            "sign_changes": len(crossings(t, f)),
            "min_margin": float(reach_margin(X, Z).min()),
            "max_abs_zeta": float(np.abs(Z).max()),
            "max_speed": float(np.abs(cs(t, 1)).max()),
            "max_acc": float(np.abs(cs(t, 2)).max()),
            "knots": knots, "knot_values": cs(knots)[:, 0], "params": res.x}


def best_smooth_zeta(poses, active, tries=(0.0, 0.1, -0.1), maxiter=500):
    """smooth_zeta from a few constant initial guesses; the best result."""
    best = None
    for z0 in tries:
        n_k = int(round(sum(DURATIONS) / 0.25))
        sm = smooth_zeta(poses, active, zeta0=np.full((n_k, len(active)), z0),
                         maxiter=maxiter)
        if best is None or sm["min_signed_icn"] > best["min_signed_icn"]:
            best = sm
    return best


# ---------------------------------------------------------- screening ----
def screen(poses, n_per_segment=100):
    """Cheap admissibility tests 1-3 on a coarse path; None if rejected,
    else the crossing data."""
    P = np.asarray(poses)
    xy = P[:, :2]
    dists = [np.linalg.norm(xy[i] - xy[j]) for i, j in ((0, 1), (1, 2), (0, 2))]
    if min(dists) < 0.08:
        return None
    if np.max(np.abs(P[:, 2])) > np.radians(60) + 1e-9:
        return None
    if np.max(np.abs(np.diff(P[:, 2]))) > np.radians(75) + 1e-9:
        return None
    t, X, seg, tau = sample_path(P, dt=DURATIONS[0] / n_per_segment)
    z = np.zeros_like(X)
    if reach_margin(X, z).min() < MARGIN:
        return None
    det, _, _ = det_icn(X, z)
    if np.sign(det[0]) != HOME_SIGN or not np.all(np.isfinite(det)):
        return None
    cr = crossings(t, det)
    if len(cr) != 2 or sorted(seg[k] for _, k in cr) != [0, 1]:
        return None
    slope = np.abs(np.gradient(det, t))
    for _, k in cr:
        if not 0.25 <= tau[k] <= 0.75:
            return None
        if slope[k] < SLOPE_MIN * abs(HOME_DET):
            return None
    return {"slope_rel": min(slope[k] for _, k in cr) / abs(HOME_DET)}


def search(n_candidates=40000, n_final=12, seed=20240607, verbose=True):
    """Random lattice search: screen (tests 1-4), then rank the best
    ``n_final`` by the speed-limited smooth 3PRRR motion."""
    rng = np.random.default_rng(seed)
    xs = np.round(np.arange(-0.10, 0.1001, 0.01), 2)
    als = np.radians(np.arange(-60, 61, 5))
    admissible = []
    tic = time.perf_counter()
    for _ in range(n_candidates):
        P = np.column_stack([rng.choice(xs, 3), rng.choice(xs, 3),
                             rng.choice(als, 3)])
        s = screen(P)
        if s is None:
            continue
        _, X, _, _ = sample_path(P, dt=0.05)
        esc, _ = best_zeta(X, VARIANTS["3PRRR"], n=9)
        if esc.min() < ICN_MIN:
            continue
        shape = (0.25 * min(s["slope_rel"], 4.0) / 4.0
                 - 0.25 * np.max(np.abs(np.diff(P[:, 2]))) / np.radians(75))
        admissible.append((esc.min() + shape, shape, P))
    admissible.sort(key=lambda c: -c[0])
    if verbose:
        print(f"search: {n_candidates} random lattice candidates, "
              f"{len(admissible)} admissible, "
              f"{time.perf_counter() - tic:.1f} s")
    best = None
    for pre, shape, P in admissible[:n_final]:
        sm = best_smooth_zeta(P, VARIANTS["3PRRR"], tries=(0.0,), maxiter=150)
        ok = (sm["sign_changes"] == 0 and sm["max_speed"] <= 1.01 * V_MAX)
        score = sm["min_signed_icn"] + shape if ok else -np.inf
        if verbose:
            print(f"  {np.round(P[:, :2], 2).tolist()} alpha "
                  f"{np.round(np.degrees(P[:, 2])).tolist()} deg: "
                  f"pre-score {pre:.3f}, smooth 3PRRR min ICN "
                  f"{sm['min_signed_icn']:.3f}, score {score:.3f}")
        if best is None or score > best[0]:
            best = (score, P)
    return best[1]


# ------------------------------------------------------------- report ----
def report(poses):
    P = np.asarray(poses, dtype=float)
    t, X, seg, tau = sample_path(P)
    z = np.zeros_like(X)
    det, icn_raw, icn = det_icn(X, z)
    cr = crossings(t, det)
    ddet = np.gradient(det, t)
    out = {
        "poses": P,
        "samples": len(t),
        "reach_margin_3RRR": float(reach_margin(X, z).min()),
        "min_disc_3RRR": float(cf.discriminant(X, z).min()),
        "home_det": HOME_DET,
        "crossings": [(float(tc), float(ddet[k]), float(ddet[k] / HOME_DET))
                      for tc, k in cr],
        "icn_raw_min_3RRR": float(icn_raw.min()),
        "icn_min_3RRR": float(icn.min()),
        "icn_home": float(det_icn(np.zeros(3), np.zeros(3))[2]),
        "icn_raw_home": float(det_icn(np.zeros(3), np.zeros(3))[1]),
        "variants": {},
    }
    for name, active in VARIANTS.items():
        n = {1: 81, 2: 41, 3: 17}[len(active)]
        tg, Xg, _, _ = sample_path(P, dt=0.01)
        esc, arg = best_zeta(Xg, active, n=n)
        sm = best_smooth_zeta(P, active)
        out["variants"][name] = {"grid_min_best_icn": float(esc.min()),
                                 "grid_t_at_min": float(tg[np.argmin(esc)]),
                                 **sm}
    return out


def print_report(r):
    deg = np.degrees
    print("poses [m, m, deg]:")
    for p in r["poses"]:
        print(f"  ({p[0]:+.3f}, {p[1]:+.3f}, {deg(p[2]):+.1f})")
    print(f"samples: {r['samples']} (dt = {DT} s)")
    print(f"3RRR (zeta = 0, mode +++): min reach margin "
          f"{r['reach_margin_3RRR']:.4f} m, min discriminant "
          f"{r['min_disc_3RRR']:.3e} m^4")
    print(f"det A at home {r['home_det']:.4e} m^4; ICN(A) at home "
          f"{r['icn_raw_home']:.4f} (raw), {r['icn_home']:.4f} (A_n)")
    for tc, s, rel in r["crossings"]:
        print(f"  det A changes sign at t = {tc:.4f} s, d det/dt = {s:+.3e}"
              f" m^4/s ({rel:+.2f} |det A(home)|/s)")
    print(f"3RRR min ICN along the path: {r['icn_raw_min_3RRR']:.2e} (raw), "
          f"{r['icn_min_3RRR']:.2e} (A_n), sampled at 2 ms")
    for name, v in r["variants"].items():
        print(f"{name}: grid (|zeta| <= 0.2, every 10 ms) per-sample best "
              f"ICN(A_n), min "
              f"over t = {v['grid_min_best_icn']:.3f} (t = "
              f"{v['grid_t_at_min']:.3f} s)")
        print(f"  smooth zeta(t) from 0 (|v| <= {V_MAX}, |a| <= {A_MAX}): "
              f"min sign*ICN(A_n) = "
              f"{v['min_signed_icn']:.3f} at t = {v['t_at_min']:.3f} s, "
              f"{v['sign_changes']} sign changes, max |zeta| "
              f"{v['max_abs_zeta']:.3f} m, max speed {v['max_speed']:.3f} m/s,"
              f" max acc {v['max_acc']:.2f} m/s^2, min reach margin "
              f"{v['min_margin']:.3f} m")


def toml_text(r):
    """The task file, its comment carrying the findings of ``report``."""
    P = r["poses"] + 0.0            # no "-0.0"
    deg = np.degrees
    v = r["variants"]
    lines = [
        "# Pick-and-place task of the 3PRRR (paper, section 4; its poses are only",
        "# in its fig. 6, so these are ours). Generated by find_pick_and_place.py",
        "# (reproduce: python scripts/find_pick_and_place.py",
        "# --write; check: ... --check). Closed forms: tests/reference/prrr_closed_form.py.",
        "#",
        "# How the poses were found: random search over a lattice (x, y every 1 cm in",
        "# [-0.10, 0.10] m, alpha every 5 deg in [-60, 60] deg) for three poses such",
        "# that, with a quintic per segment, 1 s each, sampled every 2 ms,",
        f"#  - the 3RRR (zeta = 0) reaches the whole path in the home working mode",
        f"#    (eq. 14 sign +1 in every leg) with |A_iC_i| at least {MARGIN} m inside",
        f"#    [|l2 - l3|, l2 + l3] (achieved: {r['reach_margin_3RRR']:.3f} m);",
        "#  - det A of the 3RRR has the home sign at pose 1 and changes sign exactly",
        "#    once per segment, in the fast middle of the quintic, cleanly;",
        "#  - positions >= 8 cm apart, |alpha| <= 60 deg, |delta alpha| <= 75 deg;",
        "#  - the 3PRRR can keep det A of the home sign: per sample on a zeta grid,",
        "#    then with a smooth carriage motion (|zeta| <= 0.2 m, speed <= 0.2 m/s,",
        "#    acceleration <= 1 m/s^2, starting at zeta = 0).",
        "# ICN = sigma_min/sigma_max; A_n = A with its alpha column divided by h.",
        "#",
        "# Findings (dt = 2 ms; det A(home) > 0):",
    ]
    for k, (tc, sl, rel) in enumerate(r["crossings"]):
        lines.append(f"#  - 3RRR det A changes sign at t = {tc:.3f} s "
                     f"(d det A/dt = {sl:+.2e} m^4/s = {rel:+.2f} |det A(home)|/s)")
    lines += [
        f"#  - 3RRR min ICN along the path: {r['icn_raw_min_3RRR']:.1e} (A), "
        f"{r['icn_min_3RRR']:.1e} (A_n);",
        f"#    at home: {r['icn_raw_home']:.3f} (A), {r['icn_home']:.3f} (A_n)",
    ]
    for name in VARIANTS:
        lines.append(
            f"#  - {name}: best ICN(A_n) over the zeta grid, min over t = "
            f"{v[name]['grid_min_best_icn']:.3f};")
        lines.append(
            f"#    smooth motion: min ICN(A_n) {v[name]['min_signed_icn']:.3f} "
            f"(t = {v[name]['t_at_min']:.2f} s), {v[name]['sign_changes']} "
            f"sign changes of det A,")
        lines.append(
            f"#    max |zeta| {v[name]['max_abs_zeta']:.3f} m, max speed "
            f"{v[name]['max_speed']:.3f} m/s, max acceleration "
            f"{v[name]['max_acc']:.2f} m/s^2")
    if v["3PRRR"]["t_at_min"] == 0.0:
        lines.append("#    (bounded by pose 1 at zeta = 0, where the motion starts)")
    lines += [
        "",
        'name = "pick_and_place"',
        'coordinates = ["x", "y", "rz"]   # [m, m, rad]',
        "dt = 0.002                        # [s]",
        'profile = "quintic"',
        "poses = [",
    ]
    labels = ("pick", "place", "retreat")
    for k, p in enumerate(P):
        lines.append(f"    [{p[0]:.2f}, {p[1]:.2f}, {float(p[2])!r}],"
                     f"   # {labels[k]}: ({p[0] * 100:.0f} cm, {p[1] * 100:.0f} cm, "
                     f"{deg(p[2]):.0f} deg)")
    lines += ["]", "durations = [1.0, 1.0]            # [s]", ""]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(
        description="Find (or check) the 3PRRR pick-and-place poses.")
    ap.add_argument("--check", action="store_true",
                    help="report on the poses of pick_and_place.toml")
    ap.add_argument("--write", action="store_true",
                    help="write pick_and_place.toml with the found poses "
                         "(with --check: rewrite it from its own poses)")
    ap.add_argument("--candidates", type=int, default=40000)
    args = ap.parse_args(argv)
    if args.check:
        with open(TOML, "rb") as f:
            poses = tomllib.load(f)["poses"]
    else:
        poses = search(args.candidates)
    r = report(poses)
    print_report(r)
    if args.write:
        tmp = TOML.with_suffix(".toml.tmp")
        tmp.write_text(toml_text(r))
        tmp.replace(TOML)
        print(f"wrote {TOML}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
