# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""Compiled loops of :mod:`redres.model.tree_kinematics`: one pass over configurations and joints.

The formulas are those of :mod:`~redres.model.tree_kinematics`; the index arrays that say which
Jacobian entries to fill come from :class:`~redres.model.tree_kinematics.TreeKinematics`, which
builds them once per model (and per row request). Built with the package (Cython).
"""

import numpy as np

from libc.math cimport atan2, cos, sin


cdef inline double _cross_component(const double* a, const double* b, Py_ssize_t k) noexcept nogil:
    """Component k of a x b."""
    cdef Py_ssize_t k1 = (k + 1) % 3, k2 = (k + 2) % 3
    return a[k1] * b[k2] - a[k2] * b[k1]


cdef inline void _cross_into(double* out, const double* a, const double* b) noexcept nogil:
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


cdef const unsigned char[:] flags(object mask):
    """A boolean array as bytes (no copy where it is already one)."""
    return np.ascontiguousarray(mask, dtype=np.bool_).view(np.uint8)


cdef void configuration_states(const double[:] q, const Py_ssize_t[:] parents, const Py_ssize_t[:] idx_q,
                               const unsigned char[:] revolute, const unsigned char[:] unbounded,
                               const double[:, :, :] constants, const Py_ssize_t[:] frame_joint,
                               const double[:, :, :] frame_constants, const Py_ssize_t[:] column_joint,
                               const Py_ssize_t[:] pair_frame, const Py_ssize_t[:] pair_column,
                               const Py_ssize_t[:] fill_component, const Py_ssize_t[:] fill_pair,
                               const Py_ssize_t[:] fill_place, double[:, ::1] joint_rotations,
                               double[:, ::1] joint_origins, double[:, ::1] joint_axes, double[:, ::1] positions,
                               double[:, :, ::1] rotations, double[::1] jacobian, double[:, ::1] axes,
                               double[:, ::1] origins, const Py_ssize_t[:] multiple,
                               const Py_ssize_t[:] column_axis, const double[:] slide) noexcept nogil:
    """One configuration's frame states (see :func:`frame_states`); ``joint_rotations`` (joints, 9),
    ``joint_origins`` and ``joint_axes`` (joints, 3) are scratch whose row 0 (the universe) holds
    I, 0, 0. Only the ``fill_place`` entries of ``jacobian`` are written. A step shifts by
    ``slide`` times q along its axis (prismatic 1, helical the pitch [m/rad]); one of several
    velocities is placed at R_p R0 (R(q), t(q)) and its columns' axes are the columns
    ``column_axis`` of its rotation."""
    cdef Py_ssize_t joints = parents.shape[0], frames = frame_joint.shape[0], nv = column_joint.shape[0]
    cdef Py_ssize_t i, r, col, s, e, k, pair, parent, joint, frame
    cdef double angle, sine, versine, value, x, y, z, w, scale, shifting
    cdef bint turning
    cdef double shift[3]
    cdef double moved[11]
    cdef double local[9]
    cdef double placed[9]
    cdef double offset[3]
    for i in range(1, joints):
        parent = parents[i]
        if unbounded[i]:
            angle = atan2(q[idx_q[i] + 1], q[idx_q[i]])
        else:
            angle = q[idx_q[i]]
        if revolute[i]:
            sine, versine = sin(angle), 1.0 - cos(angle)
        else:
            sine, versine = 0.0, 0.0
        for r in range(3):  # row r of R_p [R0, R0 K, R0 K^2, R0 a, t0], then of R_i
            for col in range(11):
                moved[col] = (joint_rotations[parent, 3 * r] * constants[i, col, 0]
                              + joint_rotations[parent, 3 * r + 1] * constants[i, col, 1]
                              + joint_rotations[parent, 3 * r + 2] * constants[i, col, 2])
            for col in range(3):
                placed[3 * r + col] = moved[col]
                joint_rotations[i, 3 * r + col] = moved[col] + sine * moved[3 + col] + versine * moved[6 + col]
            joint_axes[i, r] = moved[9]
            joint_origins[i, r] = joint_origins[parent, r] + moved[10] + moved[9] * angle * slide[i]
        if multiple[i]:  # R_p R0 R(q) and t_p + R_p t0 + R_p R0 t(q)
            if multiple[i] == 1 or multiple[i] == 2:  # q = [(t), x, y, z, w]
                k = idx_q[i] + (3 if multiple[i] == 2 else 0)
                x, y, z, w = q[k], q[k + 1], q[k + 2], q[k + 3]
                scale = 2.0 / (x * x + y * y + z * z + w * w)
                local[0], local[1] = 1.0 - scale * (y * y + z * z), scale * (x * y - z * w)
                local[2], local[3] = scale * (x * z + y * w), scale * (x * y + z * w)
                local[4], local[5] = 1.0 - scale * (x * x + z * z), scale * (y * z - x * w)
                local[6], local[7] = scale * (x * z - y * w), scale * (y * z + x * w)
                local[8] = 1.0 - scale * (x * x + y * y)
            else:  # planar: q = (x, y, cos, sin)
                x, y = q[idx_q[i] + 2], q[idx_q[i] + 3]
                local[0], local[1], local[2], local[3], local[4] = x, -y, 0.0, y, x
                local[5], local[6], local[7], local[8] = 0.0, 0.0, 0.0, 1.0
            for k in range(3):
                shift[k] = 0.0 if multiple[i] == 1 or (multiple[i] == 3 and k == 2) else q[idx_q[i] + k]
            for r in range(3):
                joint_origins[i, r] += (placed[3 * r] * shift[0] + placed[3 * r + 1] * shift[1]
                                        + placed[3 * r + 2] * shift[2])
                for col in range(3):
                    joint_rotations[i, 3 * r + col] = (placed[3 * r] * local[col] + placed[3 * r + 1] * local[3 + col]
                                                       + placed[3 * r + 2] * local[6 + col])
    for s in range(frames):
        joint = frame_joint[s]
        for r in range(3):
            for col in range(3):
                rotations[s, r, col] = (joint_rotations[joint, 3 * r] * frame_constants[s, col, 0]
                                        + joint_rotations[joint, 3 * r + 1] * frame_constants[s, col, 1]
                                        + joint_rotations[joint, 3 * r + 2] * frame_constants[s, col, 2])
            positions[s, r] = (joint_origins[joint, r] + joint_rotations[joint, 3 * r] * frame_constants[s, 3, 0]
                               + joint_rotations[joint, 3 * r + 1] * frame_constants[s, 3, 1]
                               + joint_rotations[joint, 3 * r + 2] * frame_constants[s, 3, 2])
    for col in range(nv):
        for r in range(3):
            if column_axis[col] < 0:
                axes[col, r] = joint_axes[column_joint[col], r]
            else:
                axes[col, r] = joint_rotations[column_joint[col], 3 * r + column_axis[col] % 3]
            origins[col, r] = joint_origins[column_joint[col], r]
    for e in range(fill_place.shape[0]):
        k, pair = fill_component[e], fill_pair[e]
        col, frame = pair_column[pair], pair_frame[pair]
        if column_axis[col] >= 0:  # [w x (p - o) + slide w; w] (turning), [w; 0] (sliding)
            turning = column_axis[col] < 3
            shifting = 0.0 if turning else 1.0
        else:
            turning, shifting = revolute[column_joint[col]], slide[column_joint[col]]
        if k >= 3:
            value = axes[col, k - 3] if turning else 0.0
        else:
            value = shifting * axes[col, k]
            if turning:
                for r in range(3):
                    offset[r] = positions[frame, r] - origins[col, r]
                value += _cross_component(&axes[col, 0], offset, k)
        jacobian[fill_place[e]] = value


def frame_states(const double[:, :] q, const Py_ssize_t[:] parents, const Py_ssize_t[:] idx_q, revolute,
                 unbounded, const double[:, :, :] constants, const Py_ssize_t[:] frame_joint,
                 const double[:, :, :] frame_constants, const Py_ssize_t[:] column_joint,
                 const Py_ssize_t[:] pair_frame, const Py_ssize_t[:] pair_column,
                 const Py_ssize_t[:] fill_component, const Py_ssize_t[:] fill_pair, const Py_ssize_t[:] fill_place,
                 const Py_ssize_t[:] multiple, const Py_ssize_t[:] column_axis, const double[:] slide,
                 Py_ssize_t jacobian_size):
    """Frame placements and LWA Jacobians at configurations q (N, nq).

    Args:
        parents, idx_q, revolute, unbounded: Per step of the chain (a joint, or one of the steps
            of a universal, ZYX, translation or composite joint; index 0: the universe): parent
            step, configuration entry, whether it turns (else it slides) and is unbounded (its
            configuration (cos, sin) of the angle).
        constants: Per joint, the columns of [R0, R0 K, R0 K^2, R0 a, t0] (K: the axis' cross
            matrix), shape (njoints, 11, 3).
        frame_joint, frame_constants: Per frame, its joint and the columns of [R0 | t0] (F, 4, 3).
        column_joint: The joint of each velocity column (nv,).
        pair_frame, pair_column: (frame, supporting column) pairs.
        fill_component, fill_pair, fill_place: Jacobian entries to fill: row component 0-5, pair,
            and place in the flat (F * 6 * nv) Jacobian of a configuration.
        multiple: Per joint, 0 (one velocity), 1 spherical (q a unit quaternion (x, y, z, w)), 2
            free-flyer (q = (t, quaternion)), 3 planar (q = (x, y, cos, sin)); their constants'
            axis is zero.
        column_axis: Per velocity column, -1 (the joint's axis), k = 0-2 a rotation about axis k
            of the joint's moved frame, k = 3-5 a translation along its axis k - 3.
        slide: Per step, its shift along its axis per unit of q (1 prismatic, the pitch [m/rad]
            of a helical joint, 0 revolute).

    Returns:
        Frame positions (N, F, 3), rotations (N, F, 3, 3), Jacobians (N, F * 6 * nv), world axes
        and origins of the velocity columns' joints (N, nv, 3).
    """
    cdef Py_ssize_t count = q.shape[0], joints = parents.shape[0], frames = frame_joint.shape[0]
    cdef Py_ssize_t nv = column_joint.shape[0], n
    cdef const unsigned char[:] is_revolute = flags(revolute), is_unbounded = flags(unbounded)
    result = (np.empty((count, frames, 3)), np.empty((count, frames, 3, 3)), np.zeros((count, jacobian_size)),
              np.empty((count, nv, 3)), np.empty((count, nv, 3)))
    cdef double[:, :, ::1] positions = result[0], axes = result[3], origins = result[4]
    cdef double[:, :, :, ::1] rotations = result[1]
    cdef double[:, ::1] jacobians = result[2]
    cdef double[:, ::1] joint_rotations = np.zeros((joints, 9)), joint_origins = np.zeros((joints, 3))
    cdef double[:, ::1] joint_axes = np.zeros((joints, 3))
    joint_rotations[0, 0] = joint_rotations[0, 4] = joint_rotations[0, 8] = 1.0
    with nogil:
        for n in range(count):
            configuration_states(q[n], parents, idx_q, is_revolute, is_unbounded, constants, frame_joint,
                                 frame_constants, column_joint, pair_frame, pair_column, fill_component, fill_pair,
                                 fill_place, joint_rotations, joint_origins, joint_axes, positions[n], rotations[n],
                                 jacobians[n], axes[n], origins[n], multiple, column_axis, slide)
    return result


def jacobian_variation(const double[:, :, :] positions, const double[:, :, :] axes, const double[:, :, :] origins,
                       const double[:, :, :] velocity, const Py_ssize_t[:] column_order,
                       const Py_ssize_t[:] column_parent, const Py_ssize_t[:] column_body, column_revolute,
                       const double[:] column_slide, const Py_ssize_t[:] frame_column,
                       const Py_ssize_t[:] pair_frame, const Py_ssize_t[:] pair_column,
                       const Py_ssize_t[:] source_component, const Py_ssize_t[:] source_pair,
                       const Py_ssize_t[:] place, const Py_ssize_t[:] used_pairs, Py_ssize_t size):
    """Time derivatives of LWA Jacobian entries along joint velocities (N, D, nv), shape (N, D, size).

    Args:
        positions, axes, origins: From :func:`frame_states`.
        column_order, column_parent: The velocity columns, parents first, and each one's parent
            column (nv: the universe, at rest); the columns of a spherical joint are a chain.
        column_body: The column whose body each column's axis is fixed in (its joint's last).
        column_revolute, column_slide: Whether each column turns, and its shift per unit (nv,):
            the columns [w x (p - o) + slide w; w] (turning) or [slide w; 0].
        frame_column: The column of each frame's joint (nv for the universe).
        source_component, source_pair, place: Entries to fill: component 0-5, (frame, column) pair
            and place in the flat output of a configuration and velocity.
        used_pairs: The pairs that ``source_pair`` names, each once.
    """
    cdef Py_ssize_t count = velocity.shape[0], directions = velocity.shape[1], nv = velocity.shape[2]
    cdef Py_ssize_t n, d, a, col, parent, r, e, k, pair, frame, body
    cdef double rate, value
    cdef const unsigned char[:] revolute = flags(column_revolute)
    result = np.zeros((count, directions, size))
    cdef double[:, :, ::1] out = result
    # angular velocity of each column's body and its linear velocity at the world origin; the last: the universe
    cdef double[:, ::1] omega = np.zeros((nv + 1, 3)), linear = np.zeros((nv + 1, 3))
    cdef double[:, ::1] turning = np.zeros((nv, 3)), origin_velocity = np.zeros((nv, 3))
    cdef double[:, ::1] pair_linear = np.zeros((pair_frame.shape[0], 3))  # a turning pair's linear rows
    cdef double frame_velocity[3]
    cdef double offset[3]
    cdef double axis[3]
    cdef double origin[3]
    cdef double point[3]
    with nogil:
        for n in range(count):
            for d in range(directions):
                for a in range(column_order.shape[0]):
                    col = column_order[a]
                    parent, rate = column_parent[col], velocity[n, d, col]
                    for r in range(3):
                        axis[r], origin[r] = axes[n, col, r], origins[n, col, r]
                    if revolute[col]:
                        _cross_into(offset, origin, axis)  # o x w + slide w: the linear part at the world origin
                        for r in range(3):
                            omega[col, r] = omega[parent, r] + axis[r] * rate
                            linear[col, r] = linear[parent, r] + (offset[r] + column_slide[col] * axis[r]) * rate
                    else:
                        for r in range(3):
                            omega[col, r] = omega[parent, r]
                            linear[col, r] = linear[parent, r] + column_slide[col] * axis[r] * rate
                    _cross_into(offset, &omega[col, 0], origin)
                    for r in range(3):
                        origin_velocity[col, r] = linear[col, r] + offset[r]
                for col in range(nv):
                    for r in range(3):
                        axis[r] = axes[n, col, r]
                    _cross_into(&turning[col, 0], &omega[column_body[col], 0], axis)
                for a in range(used_pairs.shape[0]):  # (w' x (p - o) + w x (v_p - v_o) + slide w'), turning pairs
                    pair = used_pairs[a]
                    col, frame = pair_column[pair], pair_frame[pair]
                    if not revolute[col]:
                        continue
                    body = frame_column[frame]
                    for r in range(3):
                        point[r], axis[r] = positions[n, frame, r], axes[n, col, r]
                    _cross_into(frame_velocity, &omega[body, 0], point)
                    for r in range(3):
                        frame_velocity[r] += linear[body, r] - origin_velocity[col, r]
                        offset[r] = positions[n, frame, r] - origins[n, col, r]
                    for k in range(3):
                        pair_linear[pair, k] = (_cross_component(&turning[col, 0], offset, k)
                                                + _cross_component(axis, frame_velocity, k)
                                                + column_slide[col] * turning[col, k])
                for e in range(place.shape[0]):
                    k, pair = source_component[e], source_pair[e]
                    col = pair_column[pair]
                    if k >= 3:
                        value = turning[col, k - 3] if revolute[col] else 0.0
                    elif not revolute[col]:
                        value = column_slide[col] * turning[col, k]
                    else:
                        value = pair_linear[pair, k]
                    out[n, d, place[e]] = value
    return result
