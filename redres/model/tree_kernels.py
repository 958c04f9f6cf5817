"""Compiled loops of :mod:`redres.model.tree_kinematics`: one pass over configurations and joints.

The formulas are those of :mod:`~redres.model.tree_kinematics`; the index arrays that say which
Jacobian entries to fill come from :class:`~redres.model.tree_kinematics.TreeKinematics`, which
builds them once per model (and per row request). Compiled by numba on first use and cached on disk.
"""

from __future__ import annotations

import numpy as np

from redres._compiled import compiled


@compiled
def _cross_into(out: np.ndarray, a: np.ndarray, b: np.ndarray) -> None:
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@compiled
def _cross_component(a: np.ndarray, b: np.ndarray, k: int) -> float:
    """Component k of a x b."""
    k1, k2 = (k + 1) % 3, (k + 2) % 3
    return a[k1] * b[k2] - a[k2] * b[k1]


@compiled
def frame_states(q: np.ndarray, parents: np.ndarray, idx_q: np.ndarray, revolute: np.ndarray,
                 unbounded: np.ndarray, constants: np.ndarray, frame_joint: np.ndarray, frame_constants: np.ndarray,
                 column_joint: np.ndarray, pair_frame: np.ndarray, pair_column: np.ndarray,
                 fill_component: np.ndarray, fill_pair: np.ndarray, fill_place: np.ndarray,
                 jacobian_size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Frame placements and LWA Jacobians at configurations q (N, nq).

    Args:
        parents, idx_q, revolute, unbounded: Per joint (index 0: the universe): parent joint, first
            configuration entry, whether it is revolute (else prismatic) and unbounded (its
            configuration (cos, sin) of the angle).
        constants: Per joint, the columns of [R0, R0 K, R0 K^2, R0 a, t0] (K: the axis' cross
            matrix), shape (njoints, 11, 3).
        frame_joint, frame_constants: Per frame, its joint and the columns of [R0 | t0] (F, 4, 3).
        column_joint: The joint of each velocity column (nv,).
        pair_frame, pair_column: (frame, supporting column) pairs.
        fill_component, fill_pair, fill_place: Jacobian entries to fill: row component 0-5, pair,
            and place in the flat (F * 6 * nv) Jacobian of a configuration.

    Returns:
        Frame positions (N, F, 3), rotations (N, F, 3, 3), Jacobians (N, F * 6 * nv), world axes
        and origins of the velocity columns' joints (N, nv, 3).
    """
    count, joints, frames, nv = q.shape[0], parents.shape[0], frame_joint.shape[0], column_joint.shape[0]
    positions = np.empty((count, frames, 3))
    rotations = np.empty((count, frames, 3, 3))
    jacobians = np.zeros((count, jacobian_size))
    axes = np.empty((count, nv, 3))
    origins = np.empty((count, nv, 3))
    joint_rotation = np.zeros((joints, 3, 3))
    joint_origin = np.zeros((joints, 3))
    joint_axis = np.zeros((joints, 3))
    moved = np.empty(11)
    offset = np.empty(3)
    for r in range(3):
        joint_rotation[0, r, r] = 1.0
    for n in range(count):
        for i in range(1, joints):
            parent, c = joint_rotation[parents[i]], constants[i]
            angle = np.arctan2(q[n, idx_q[i] + 1], q[n, idx_q[i]]) if unbounded[i] else q[n, idx_q[i]]
            sine, versine = (np.sin(angle), 1.0 - np.cos(angle)) if revolute[i] else (0.0, 0.0)
            for r in range(3):  # row r of R_p [R0, R0 K, R0 K^2, R0 a, t0], then of R_i
                for col in range(11):
                    moved[col] = parent[r, 0] * c[col, 0] + parent[r, 1] * c[col, 1] + parent[r, 2] * c[col, 2]
                for col in range(3):
                    joint_rotation[i, r, col] = moved[col] + sine * moved[3 + col] + versine * moved[6 + col]
                joint_axis[i, r] = moved[9]
                joint_origin[i, r] = joint_origin[parents[i], r] + moved[10] + (0.0 if revolute[i] else moved[9] * angle)
        for s in range(frames):
            rotation, c = joint_rotation[frame_joint[s]], frame_constants[s]
            for r in range(3):
                for col in range(3):
                    rotations[n, s, r, col] = (rotation[r, 0] * c[col, 0] + rotation[r, 1] * c[col, 1]
                                               + rotation[r, 2] * c[col, 2])
                positions[n, s, r] = (joint_origin[frame_joint[s], r] + rotation[r, 0] * c[3, 0]
                                      + rotation[r, 1] * c[3, 1] + rotation[r, 2] * c[3, 2])
        for col in range(nv):
            axes[n, col] = joint_axis[column_joint[col]]
            origins[n, col] = joint_origin[column_joint[col]]
        for e in range(fill_place.shape[0]):
            k, pair = fill_component[e], fill_pair[e]
            col = pair_column[pair]
            axis = axes[n, col]
            if not revolute[column_joint[col]]:
                value = axis[k] if k < 3 else 0.0
            elif k < 3:
                for r in range(3):
                    offset[r] = positions[n, pair_frame[pair], r] - origins[n, col, r]
                value = _cross_component(axis, offset, k)
            else:
                value = axis[k - 3]
            jacobians[n, fill_place[e]] = value
    return positions, rotations, jacobians, axes, origins


@compiled
def jacobian_variation(positions: np.ndarray, axes: np.ndarray, origins: np.ndarray, velocity: np.ndarray,
                       column_order: np.ndarray, column_parent: np.ndarray, column_revolute: np.ndarray,
                       frame_column: np.ndarray, pair_frame: np.ndarray, pair_column: np.ndarray,
                       source_component: np.ndarray, source_pair: np.ndarray, place: np.ndarray,
                       size: int) -> np.ndarray:
    """Time derivatives of LWA Jacobian entries along joint velocities (N, D, nv), shape (N, D, size).

    Args:
        positions, axes, origins: From :func:`frame_states`.
        column_order, column_parent: The velocity columns, parents first, and each one's parent
            column (nv: the universe, at rest).
        column_revolute: Whether each column's joint is revolute (nv,).
        frame_column: The column of each frame's joint (nv for the universe).
        source_component, source_pair, place: Entries to fill: component 0-5, (frame, column) pair
            and place in the flat output of a configuration and velocity.
    """
    count, directions, nv = velocity.shape
    out = np.zeros((count, directions, size))
    omega = np.zeros((nv + 1, 3))  # angular velocity of each column's body; the last: the universe
    linear = np.zeros((nv + 1, 3))  # its linear velocity at the world origin
    turning = np.zeros((nv, 3))
    origin_velocity = np.zeros((nv, 3))
    frame_velocity = np.empty(3)
    offset = np.empty(3)
    for n in range(count):
        for d in range(directions):
            for col in column_order:
                parent, rate, axis = column_parent[col], velocity[n, d, col], axes[n, col]
                if column_revolute[col]:
                    _cross_into(offset, origins[n, col], axis)  # o x w: the linear part at the world origin
                    for r in range(3):
                        omega[col, r] = omega[parent, r] + axis[r] * rate
                        linear[col, r] = linear[parent, r] + offset[r] * rate
                else:
                    for r in range(3):
                        omega[col, r] = omega[parent, r]
                        linear[col, r] = linear[parent, r] + axis[r] * rate
                _cross_into(turning[col], omega[col], axis)
                _cross_into(offset, omega[col], origins[n, col])
                for r in range(3):
                    origin_velocity[col, r] = linear[col, r] + offset[r]
            for e in range(place.shape[0]):
                k, pair = source_component[e], source_pair[e]
                col, frame = pair_column[pair], pair_frame[pair]
                if not column_revolute[col]:
                    value = turning[col, k] if k < 3 else 0.0
                elif k >= 3:
                    value = turning[col, k - 3]
                else:
                    body = frame_column[frame]
                    _cross_into(frame_velocity, omega[body], positions[n, frame])
                    for r in range(3):
                        frame_velocity[r] += linear[body, r] - origin_velocity[col, r]
                        offset[r] = positions[n, frame, r] - origins[n, col, r]
                    value = (_cross_component(turning[col], offset, k)
                             + _cross_component(axes[n, col], frame_velocity, k))
                out[n, d, place[e]] = value
    return out
