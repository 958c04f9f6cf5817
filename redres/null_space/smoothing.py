r"""Smoothing of the self-motion of a serial arm under every joint's limits.

The joint trajectory is ``q_k = b_k + N_k w_k`` around a base path b on the task (first the
task's motion of least joint velocity, eq. 1, which rests where the task rests), N_k the
orthonormal null-space basis of J(b_k) (continuous along the path), w_k the self-motion
coordinates; q_0 = b_0 is the start. The arm rests before and after the
motion (``q_{-2} = q_{-1} = q_0``, ``q_{n+1} = q_{n+2} = q_n``), and the joints'
velocities, accelerations and jerks are the first, second and third differences of that
sequence over dt, dt^2, dt^3. The QP in w (banded: :mod:`~redres.null_space.row_qp`)::

    minimise   c_r sum_k |q_k - q_ref,k|^2 + c_a sum |a|^2
    subject to |v| <= v_max, |a| <= a_max, |jerk| <= j_max, lower <= q <= upper  (every joint)

Each q_k is then moved back onto its pose (minimum-norm Newton; the QP only held the task
to first order), becomes the next base, and the QP is solved again about it until the
self-motion step is below :data:`SETTLED`: the fixed point holds the task exactly and is
optimal to first order along the task's self-motion manifold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import NotWithinLimits, QPSubproblemFailed
from ..model.robot_model import RobotModel
from .kinematics import null_bases, project_onto_task, task_jacobian
from .row_qp import RowQP, solve_row_qp

SETTLED = 1e-8
"""Largest self-motion step [rad or m] of a QP at which the iteration stops."""

ITERATIONS = 8
"""Most QPs solved about successive bases."""

MARGIN = 1e-7
"""Relative margin the QP keeps inside every limit, for the last projection's round-off."""

FAMILIES = ("position", "velocity", "acceleration", "jerk")
"""Limited quantities; family d is the d-th difference of the joints' positions."""


@dataclass(frozen=True)
class JointLimits:
    """Limits of every actuated joint, shape (nv,) each (inf: none).

    Attributes:
        lower, upper: Positions [rad or m]. velocity, acceleration, jerk: Symmetric bounds [SI].
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray


@dataclass(frozen=True)
class SmoothedSelfMotion:
    """The smoothed joint trajectory.

    Attributes:
        q: Configurations (n+1, nq), on the task's poses.
        cost: The QP's objective at the last base (w = its optimum).
        qps: QPs solved. iterations: Interior-point iterations, all QPs.
        step: Largest self-motion step of the last QP [rad or m].
    """

    q: np.ndarray
    cost: float
    qps: int
    iterations: int
    step: float


def extended(q: np.ndarray) -> np.ndarray:
    """The positions with the rest before and after, (n+5, ...): q_0 twice before, q_n twice after."""
    return np.concatenate([q[:1], q[:1], q, q[-1:], q[-1:]])


def differences(q: np.ndarray, dt: float) -> dict[str, np.ndarray]:
    """Velocities, accelerations and jerks of the joints' positions q (n+1, nv) resting before and after."""
    e = extended(q)
    return {name: np.diff(e, d, axis=0) / dt ** d for d, name in enumerate(FAMILIES) if d}


def self_motion_qp(base: np.ndarray, bases: np.ndarray, reference: np.ndarray, dt: float, cr: float, ca: float,
                   limits: JointLimits) -> tuple[RowQP, list[tuple[str, np.ndarray, np.ndarray]]]:
    """The QP about ``base`` (n+1, nv) with null bases (n+1, nv, r) and the reference (n+1, nv).

    Unknowns w_k for k = 1..n, sample-major (index (k-1) r + j).

    Returns:
        The QP and, per block of its limited rows, (family, joint index, sample index) of each
        row (for messages).
    """
    n, nv, r = base.shape[0] - 1, base.shape[1], bases.shape[2]
    taps = 4 * r
    blocks_cols, blocks_vals, offsets, weights, targets, lowers, uppers, where = [], [], [], [], [], [], [], []

    def add(cols, vals, offset, weight, target, lower, upper, family, joint, sample):
        pad = taps - cols.shape[1]
        blocks_cols.append(np.pad(cols, ((0, 0), (0, pad)), mode="edge"))
        blocks_vals.append(np.pad(vals, ((0, 0), (0, pad))))
        count = len(cols)
        offsets.append(offset)
        weights.append(np.broadcast_to(weight, (count,)))
        targets.append(np.broadcast_to(target, (count,)))
        lowers.append(np.broadcast_to(lower, (count,)))
        uppers.append(np.broadcast_to(upper, (count,)))
        where.append((family, np.broadcast_to(joint, (count,)), np.broadcast_to(sample, (count,))))

    # tracking rows: w_k itself, target -N_k^T (b_k - q_ref,k), so that |N w + b - q_ref|^2 = |w - t|^2 + const
    samples = np.arange(1, n + 1)
    target = -np.einsum("kir,ki->kr", bases[1:], base[1:] - reference[1:]).ravel()
    add(np.arange(n * r)[:, None], np.ones((n * r, 1)), np.zeros(n * r), cr, target, -np.inf, np.inf,
        "tracking", -1, np.repeat(samples, r))
    shrink = 1.0 - MARGIN
    span = limits.upper - limits.lower
    bounds = {0: (limits.lower + MARGIN * np.where(np.isfinite(span), span, 0.0),
                  limits.upper - MARGIN * np.where(np.isfinite(span), span, 0.0)),
              1: (-limits.velocity * shrink, limits.velocity * shrink),
              2: (-limits.acceleration * shrink, limits.acceleration * shrink),
              3: (-limits.jerk * shrink, limits.jerk * shrink)}
    for d in range(4):
        coefficients = np.array([(-1.0) ** (d - s) * _binomial(d, s) for s in range(d + 1)]) / dt ** d
        if d:  # positions p..p+d of the extended sequence, samples clamp(p + s - 2); rows that move
            tap_samples = np.clip(np.arange(n + 5 - d)[:, None] + np.arange(d + 1) - 2, 0, n)  # (P, d+1)
            tap_samples = tap_samples[tap_samples.max(1) > tap_samples.min(1)]
        else:
            tap_samples = np.arange(1, n + 1)[:, None]
        rows = len(tap_samples)
        lower, upper = bounds[d]
        limited = np.isfinite(lower) | np.isfinite(upper)
        if d != 2 and not limited.any():
            continue
        for i in range(nv):  # a few joints: the rows of one joint at once
            if d != 2 and not limited[i]:
                continue
            vals = coefficients[None, :, None] * bases[tap_samples, i, :]  # (P, d+1, r)
            vals = np.where((tap_samples >= 1)[:, :, None], vals, 0.0)
            cols = (np.maximum(tap_samples, 1) - 1)[:, :, None] * r + np.arange(r)
            offset = (coefficients[None] * base[tap_samples, i]).sum(1)
            add(cols.reshape(rows, -1), vals.reshape(rows, -1), offset, ca if d == 2 else 0.0, 0.0,
                lower[i], upper[i], FAMILIES[d], i, tap_samples.max(1) if d else tap_samples[:, 0])
    qp = RowQP(n * r, taps - 1, np.concatenate(blocks_cols), np.concatenate(blocks_vals), np.concatenate(offsets),
               np.concatenate(weights).astype(float), np.concatenate(targets).astype(float),
               np.concatenate(lowers).astype(float), np.concatenate(uppers).astype(float))
    return qp, where


def smooth_self_motion(robot: RobotModel, reference: np.ndarray, start: np.ndarray, poses: np.ndarray,
                       times: np.ndarray, cr: float, ca: float, limits: JointLimits) -> SmoothedSelfMotion:
    """Smooth the reference's self-motion under ``limits`` (see the module).

    Args:
        reference: The reference configurations (n+1, nq) on the task's ``poses`` (n+1, m).
        start: The first base (n+1, nq) on the poses: a path that holds the limits (the task's
            motion of least joint velocity), so that the first QP is feasible.
        times: The samples' times [s], evenly spaced.
        cr, ca: Tracking and acceleration weights.

    Raises:
        NotWithinLimits: A limit that no self-motion can hold (naming the joint, the limit and
            the time): the task alone asks more of the joint.
        PoseUnreachable: A projection fails (naming the time).
        QPSubproblemFailed: The QP's Newton matrix fails.
    """
    dt = float(times[1] - times[0])
    base, jacobian = start.copy(), task_jacobian(robot, start)[1]
    iterations, step, cost, qps = 0, np.inf, 0.0, 0
    while qps < ITERATIONS:
        qps += 1
        bases = null_bases(jacobian)
        qp, where = self_motion_qp(base, bases, reference, dt, cr, ca, limits)
        result = solve_row_qp(qp)
        iterations += result.iterations
        if not result.converged:
            _refuse(robot, qp, result.violation, where, times, limits)
        w = np.vstack([np.zeros((1, bases.shape[2])), result.x.reshape(-1, bases.shape[2])])
        motion = (bases @ w[:, :, None])[:, :, 0]
        cost = qp.cost(result.x)
        step = float(np.abs(motion).max())
        base, jacobian = project_onto_task(robot, robot.integrate(base, motion), poses, times)
        if step <= SETTLED:
            break
    return SmoothedSelfMotion(base, cost, qps, iterations, step)


def _binomial(d: int, s: int) -> float:
    return float(np.prod(np.arange(d - s + 1, d + 1)) / np.prod(np.arange(1, s + 1)))


def _refuse(robot: RobotModel, qp: RowQP, violation: np.ndarray, where: list, times: np.ndarray,
            limits: JointLimits) -> None:
    """Raise the NotWithinLimits of the row farthest outside its bounds at the last iterate."""
    worst = int(np.argmax(violation))
    ends = np.cumsum([len(joints) for _, joints, _ in where])
    block = int(np.searchsorted(ends, worst, side="right"))
    family, joints, samples = where[block]
    if family == "tracking":
        raise QPSubproblemFailed("null-space smoothing: the QP did not converge")
    row = worst - (int(ends[block - 1]) if block else 0)
    joint, sample = int(joints[row]), int(samples[row])
    name = robot.actuated_names[joint]
    bound = {"position": (limits.lower[joint], limits.upper[joint]), "velocity": limits.velocity[joint],
             "acceleration": limits.acceleration[joint], "jerk": limits.jerk[joint]}[family]
    time = float(times[min(sample, len(times) - 1)])
    raise NotWithinLimits(f"t = {time:.4f} s: no self-motion holds {name}'s {family} limit {bound} (SI) along the "
                          f"task: the end-effector's motion alone asks more of the joint there",
                          joint=name, time=time)
