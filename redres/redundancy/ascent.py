"""Ascent of H at a fixed pose: the start maximum, and a step of the flow as a proximal step.

:func:`maximize_at_pose` climbs to a local maximum of H over the redundant joints (damped Newton
with finite-difference Hessians, inside the joints' limits); :func:`proximal_step` takes a BDF step
that Newton cannot (the flow jumps within it) as the maximiser of H - |zeta - c|^2 / (2 h) that the
ascent reaches.
"""

from __future__ import annotations

import numpy as np

from ..costs.cost import Cost
from ..costs.point import KinematicPoints
from ..exceptions import NotWithinLimits, PoseUnreachable, RedresError
from ..model.robot_model import RobotModel
from .bdf import bdf_coefficients, solve_bdf
from .flow import Flow, Grid, Maps, moved

_ROUND_OFF_STEP = 1e-10  # [m or rad] steps of the maximisation this small are at H's round-off floor
_ROUND_OFF_GAIN = 1e-12  # ... and so are steps that promise a relative gain of H this small


def maximize_at_pose(robot: RobotModel, cost: Cost, pose: np.ndarray, zeta: np.ndarray, q_guess: np.ndarray,
                     mode: tuple[int, ...], tolerance: float = 1e-10,
                     iterations: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """A local maximum of H over the redundant joints at a fixed pose.

    Damped Newton (Levenberg-Marquardt) on the exact gradient with finite-difference
    Hessians, each step accepted only if H does not decrease, inside the redundant joints'
    limits; it stops at ``tolerance`` on the gradient, or at H's round-off: a step below
    1e-10 (m or rad), or a refused step that promised a relative gain below 1e-12.

    Returns:
        The redundant values and the configuration there.

    Raises:
        RedresError: The start is not admissible (H = -inf).
    """
    flow = Flow(robot, cost, np.asarray(pose, dtype=float)[None], np.zeros(1), mode)
    return climb(flow, np.asarray(zeta, dtype=float), np.asarray(q_guess, dtype=float), tolerance, iterations)[:2]


def climb(flow: Flow, zeta: np.ndarray, q_guess: np.ndarray, tolerance: float = 1e-10,
           iterations: int = 200, anchor: tuple[np.ndarray, float] | None = None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Maps | None]:
    """:func:`maximize_at_pose` on the one pose of ``flow``; also returns H (1,), grad H (1, Nr) and
    the inverse kinematics' maps there.

    With an ``anchor`` (centre c (Nr,), step h [s]) it maximises H(zeta) - |zeta - c|^2 / (2 h)
    instead, whose stationary points are the roots of the one-step BDF equation
    zeta - c - h grad H(zeta) = 0 (c: minus the history terms): a step of the flow as a
    proximal step, which picks the root that the ascent from ``zeta`` reaches where the
    equation has several; ``tolerance`` then bounds that residual."""
    robot = flow.robot
    zeta = zeta[None]
    q, reached, value, gradient, hessian, maps = flow.solve(zeta, q_guess[None], with_hessians=True)
    if not reached[0]:
        raise RedresError(f"the cost is -inf or the pose out of reach at the start zeta = {zeta[0]}")
    centre, step_size = (zeta[0], np.inf) if anchor is None else anchor
    if anchor is not None:
        tolerance /= step_size

    def objective(z: np.ndarray, h_value: np.ndarray, h_gradient: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        offset = z - centre
        return h_value - 0.5 * (offset**2).sum(1) / step_size, h_gradient - offset / step_size

    span = robot.upper[robot.redundant_q] - robot.lower[robot.redundant_q]
    lower, upper = robot.lower[robot.redundant_q] + 1e-6 * span, robot.upper[robot.redundant_q] - 1e-6 * span
    damping = 1.0
    for _ in range(iterations):
        f_value, f_gradient = objective(zeta, value, gradient)
        if np.abs(f_gradient).max() <= tolerance:
            break
        hessian = (flow.hessians(q, gradient) if hessian is None else hessian)[0] - np.eye(zeta.shape[1]) / step_size
        scale = max(np.abs(np.linalg.eigvalsh(hessian)).max(), 1e-12)
        improved = False
        while damping < 1e12:
            shift = max(np.linalg.eigvalsh(hessian).max(), 0.0) + damping * scale
            step = np.linalg.solve(shift * np.eye(len(hessian)) - hessian, f_gradient[0])
            if np.abs(step).max() <= _ROUND_OFF_STEP:
                break
            trial = np.clip(zeta + step, lower, upper)
            at = flow.solve(trial, moved(robot, q, trial - zeta, maps), with_hessians=True)
            if at.reached[0] and objective(trial, at.values, at.gradients)[0][0] >= f_value[0]:
                improved = True
                break
            if f_gradient[0] @ step <= _ROUND_OFF_GAIN * abs(f_value[0]):  # the gain is below H's round-off
                break
            damping *= 10.0
        if not improved:
            break
        zeta, q, value, gradient, hessian, maps = trial, at.q, at.values, at.gradients, at.hessians, at.maps
        damping = max(damping / 100.0, 1e-12)
    return zeta[0], q[0], value, gradient, maps


def _single_step_error(flow: Flow, row: int, zeta: np.ndarray, q: np.ndarray, failure: RedresError) -> RedresError:
    """The error for a single step that has no solution: the pose out of reach at the last zeta
    (naming the time, the pose and the loop that stays open), else why the step failed."""
    time = float(flow.times[row])
    where = f"(with the redundant joints at {np.array2string(zeta, precision=4)}, where the gradient projection got)"
    try:
        flow.robot.inverse_kinematics(flow.poses[row], zeta, q_guess=q, mode=flow.mode)
    except PoseUnreachable as error:
        return PoseUnreachable(f"t = {time:.4f} s: {error} {where}", pose=flow.poses[row], time=time)
    except NotWithinLimits as error:
        return NotWithinLimits(f"t = {time:.4f} s: {error} {where}", joint=error.joint, value=error.value,
                               lower=error.lower, upper=error.upper, time=time)
    except RedresError as error:
        return error
    return failure if isinstance(failure, PoseUnreachable) else RedresError(str(failure))


def proximal_step(flow: Flow, rows: np.ndarray, history: np.ndarray, q: np.ndarray, tolerance: float,
                   failure: RedresError) -> Grid:
    """The one BDF step to pose ``rows[-1]`` after the known ``history`` (zeta at rows[:-1]), for a
    step whose Newton iterations from the last known zeta find no root: the maximiser of
    H - |zeta - c|^2 / (2 h) that the ascent from there reaches (:func:`climb` with an anchor),
    polished by Newton on the step's equation. Where the ascent ends on a kink of H instead
    (:meth:`~redres.costs.Cost.kink`), the flow slides along a ridge that BDF cannot follow,
    and the error says so.

    Args:
        q: The configuration at the last known step, the start of the inverse kinematics.
        failure: Why Newton failed, raised if the proximal step fails too.

    Raises:
        RedresError: No root of the step's equation, or a ridge of H (names the time).
    """
    coefficients, steps = bdf_coefficients(flow.times[rows], len(history))
    centre = -np.einsum("j,jr->r", coefficients[0, 1:len(history) + 1], history[::-1])
    row = rows[-1]
    at_pose = Flow(flow.robot, flow.cost, flow.poses[row:row + 1], flow.times[row:row + 1], flow.mode)
    try:
        zeta, q_step, _, gradient, _ = climb(at_pose, history[-1], q, tolerance, anchor=(centre, steps[0]))
    except RedresError:
        raise _single_step_error(flow, row, history[-1], q, failure) from None
    if np.abs(zeta - centre - steps[0] * gradient[0]).max() > tolerance:
        kink = flow.cost.kink(KinematicPoints(flow.robot, q_step[None]))
        if kink:  # the ascent ended on a ridge of H, not at a root
            time = float(flow.times[row])
            raise RedresError(f"gradient projection cannot follow the flow at t = {time:.4f} s: it reaches zeta = "
                              f"{np.array2string(zeta, precision=4)}, where H is not differentiable ({kink}); "
                              "the flow slides along that ridge, which BDF steps cannot follow (lower that cost's "
                              "weight, or change the task)")
    try:
        return solve_bdf(flow, rows, history, zeta[None], q_step[None], None, tolerance, fresh_hessians=False)
    except RedresError:
        raise _single_step_error(flow, row, history[-1], q, failure) from None
