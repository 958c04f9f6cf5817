"""Assembling a mechanism whose home guess leaves its loops open: the closed configuration
nearest the guess, every joint free (the actuated ones too).

Descriptions exported from CAD, such as Gepetto's example-parallel-robots, often do not close
at the neutral configuration: their loop cuts open by tens of centimetres and turns of up to pi.
Gepetto's own tools "mount" such a robot before use: the configuration q = q0 (+) dq with
the smallest |dq| that closes every cut (``closedLoopMount`` of toolbox-parallel-robots, an
optimisation over all joints from the neutral configuration). :func:`mount` finds the same
kind of point in two phases:

1. **Closing**: damped Gauss-Newton (Levenberg-Marquardt) steps of least norm on all the
   cuts' rows, with a backtracking line search on the residual's squared norm, from ``q0``
   (and, if that stalls, from a few seeded random configurations near it: :data:`RESTARTS`);
2. **Nearest**: steps that slide along the closed set toward ``q0`` (the tangential part of
   -(q (-) q0), projected on the null space of the constraint Jacobian), each followed by
   phase 1 again; kept only while |q (-) q0| decreases. The result is a closed configuration
   where |q (-) q0| is locally least: the first-order optimality of Gepetto's problem.

The rows here are exact far from closure, where the model's own rows need not be (they are
exact at closure, which is all the kinematics uses): a fixed cut's rotation rows are
log3(R_p^T R_c) (zero only for equal frames: a half-turn is a residual of pi, not zero); a
revolute cut's are the cross product of its two world axes, as the model's.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import ClosureNotSatisfied
from .closure import LoopConstraint

TOLERANCE = 1e-12
"""Residual max-norm of a closed configuration [m, rad]."""

RESTARTS, RESTART_SPREAD = 8, 0.1
"""Where phase 1 stops with the loops open (a stationary point of the residual, such as legs
stretched along one line, whose Jacobian has a zero row), it starts again from the guess moved
by this many seeded normal draws of this size [rad or m per velocity coordinate]."""


def loop_terms(model: pin.Model, data: pin.Data, loops: Sequence[LoopConstraint],
               q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every cut's rows at ``q`` (nq,), exact at any distance from closure, and their Jacobian (rows, nv).

    Translation rows p_child - p_parent [m] (world); a fixed cut adds log3(R_p^T R_c) [rad], a
    revolute cut (R_p a_p) x (R_c a_c) (its axes in the world, on one line either way).
    """
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    residuals, jacobians = [], []
    for loop in loops:
        parent, child = data.oMf[loop.parent_frame], data.oMf[loop.child_frame]
        j_parent = pin.getFrameJacobian(model, data, loop.parent_frame, pin.LOCAL_WORLD_ALIGNED)
        j_child = pin.getFrameJacobian(model, data, loop.child_frame, pin.LOCAL_WORLD_ALIGNED)
        residuals.append(child.translation - parent.translation)
        jacobians.append(j_child[:3] - j_parent[:3])
        if loop.type == "fixed":
            relative = parent.rotation.T @ child.rotation
            residuals.append(pin.log3(relative))
            jacobians.append(pin.Jlog3(relative) @ child.rotation.T @ (j_child[3:] - j_parent[3:]))
        elif loop.type == "revolute":  # the hinge's line: parallel or opposite axes are the same hinge
            a_parent, a_child = parent.rotation @ loop.parent_axis, child.rotation @ loop.child_axis
            residuals.append(np.cross(a_parent, a_child))
            jacobians.append(pin.skew(a_child) @ pin.skew(a_parent) @ j_parent[3:]
                             - pin.skew(a_parent) @ pin.skew(a_child) @ j_child[3:])
    if not residuals:
        return np.zeros(0), np.zeros((0, model.nv))
    return np.concatenate(residuals), np.vstack(jacobians)


def close_all(model: pin.Model, data: pin.Data, loops: Sequence[LoopConstraint], q: np.ndarray,
              iterations: int = 300) -> tuple[np.ndarray, float]:
    """Phase 1: damped least-norm Gauss-Newton on every joint from ``q``; (q, residual max-norm)."""
    residual, jacobian = loop_terms(model, data, loops, q)
    damping = 1e-6
    for _ in range(iterations):
        if np.abs(residual).max(initial=0.0) < TOLERANCE:
            break
        cost = residual @ residual
        step = -jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + damping * np.eye(len(residual)), residual)
        for _ in range(30):  # backtracking: halve the step (and damp more) until the residual drops
            trial = pin.integrate(model, q, step)
            trial_residual, trial_jacobian = loop_terms(model, data, loops, trial)
            if trial_residual @ trial_residual < cost:
                break
            step *= 0.5
            damping *= 4.0
        else:
            break  # a stationary point of the residual: no closed configuration near
        q, residual, jacobian = trial, trial_residual, trial_jacobian
        damping = max(damping / 4.0, 1e-14)
    return q, float(np.abs(residual).max(initial=0.0))


def mount(model: pin.Model, loops: Sequence[LoopConstraint], q0: np.ndarray, iterations: int = 50) -> np.ndarray:
    """The closed configuration nearest ``q0`` (locally, in |q (-) q0|), every joint free.

    Args:
        model: The tree with its cut frames. loops: Its cuts. q0: The guess (nq,).

    Returns:
        A configuration (nq,) whose every cut row is below :data:`TOLERANCE`.

    Raises:
        ClosureNotSatisfied: Phase 1 stops with the loops open (residual: its max-norm).
    """
    data = model.createData()
    q, residual = close_all(model, data, loops, q0)
    generator = np.random.default_rng(0)  # seeded: the same home every load
    for _ in range(RESTARTS):
        if residual < TOLERANCE:
            break
        start = pin.integrate(model, q0, RESTART_SPREAD * generator.standard_normal(model.nv))
        q, residual = min((close_all(model, data, loops, start), (q, residual)), key=lambda found: found[1])
    if residual >= TOLERANCE:
        raise ClosureNotSatisfied(f"no closed configuration found near the home guess (least residual "
                                  f"{residual:.3g} with every joint free)", residual)
    distance = np.linalg.norm(pin.difference(model, q0, q))
    for _ in range(iterations):
        jacobian = loop_terms(model, data, loops, q)[1]
        offset = pin.difference(model, q0, q)  # at q0's tangent, taken as q's: exact for 1-DOF joints
        slide = -(offset - np.linalg.pinv(jacobian, rcond=1e-10) @ (jacobian @ offset))
        if np.linalg.norm(slide) < 1e-10:
            break
        for scale in 0.5 ** np.arange(12):
            trial, trial_residual = close_all(model, data, loops, pin.integrate(model, q, scale * slide))
            trial_distance = np.linalg.norm(pin.difference(model, q0, trial))
            if trial_residual < TOLERANCE and trial_distance < distance:
                q, distance = trial, trial_distance
                break
        else:
            break
    return q


def open_by(model: pin.Model, loops: Sequence[LoopConstraint], q: np.ndarray) -> float:
    """The max-norm of every cut's exact rows at ``q`` [m, rad]: a weld half a turn off is open by pi."""
    return float(np.abs(loop_terms(model, model.createData(), loops, q)[0]).max(initial=0.0))
