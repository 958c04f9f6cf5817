# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""Compiled closure equations (kept loop rows and task rows) and the inverse kinematics' Newton on them.

A kept translation row is the difference of one row of two cut frames' positions (residual) and
LWA Jacobians; a revolute cut's rotation row is (R_p d) . ((R_p a_p) x (R_c a_c)), its Jacobian
row (R_p d)^T (J_c - J_p) (angular rows); a fixed cut's rotation row k is row k of
R_p log3(R_p^T R_c), its Jacobian row k of J_c - J_p (the formulas of
:class:`~redres.model.closure.LoopConstraint`). The task rows are frame 0's (the angle about z as
atan2(R[1, 0], R[0, 0]), its error wrapped to [-pi, pi)). :func:`systems` builds them from
frame states at many configurations; :func:`newton` iterates the inverse kinematics of a tree of
natively supported joints without returning to Python between iterations, by the rules of
:func:`~redres.model.newton.solve` (whose :class:`~redres.model.newton.NewtonRules` it is passed),
which runs every other case in numpy. Built with the package (Cython).
"""

import numpy as np

from libc.math cimport INFINITY, M_PI, acos, atan2, cos, fmod, sin, sqrt

from redres.model.map_kernels cimport solve_in_place
from redres.model.tree_kernels cimport configuration_states, flags


cdef inline double _wrap(double angle) noexcept nogil:
    """angle wrapped to [-pi, pi) [rad]."""
    cdef double turned = fmod(angle + M_PI, 2.0 * M_PI)
    if turned < 0.0:
        turned += 2.0 * M_PI
    return turned - M_PI


cdef inline void _cross(double* out, const double* a, const double* b) noexcept nogil:
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


cdef double _world_log_component(const double[:, :] parent, const double[:, :] child, Py_ssize_t k) noexcept nogil:
    """Component k of R_p log3(R_p^T R_c) [rad], by the formula of :func:`redres.model.closure._log3`."""
    cdef double relative[3][3]
    cdef double vee[3]
    cdef double cosine, angle, sine, scale, value = 0.0
    cdef Py_ssize_t a, b, m
    for a in range(3):
        for b in range(3):
            relative[a][b] = parent[0, a] * child[0, b] + parent[1, a] * child[1, b] + parent[2, a] * child[2, b]
    vee[0] = 0.5 * (relative[2][1] - relative[1][2])
    vee[1] = 0.5 * (relative[0][2] - relative[2][0])
    vee[2] = 0.5 * (relative[1][0] - relative[0][1])
    cosine = min(1.0, max(-1.0, 0.5 * (relative[0][0] + relative[1][1] + relative[2][2] - 1.0)))
    angle = acos(cosine)
    sine = sin(angle)
    scale = angle / sine if sine > 1e-8 else 1.0 + angle * angle / 6.0
    for m in range(3):
        value += parent[k, m] * vee[m] * scale
    return value


cdef void _fill_system(const double[:, :] positions, const double[:, :, :] rotations, const double[:, :, :] jacobian,
                       const double[:] pose, const Py_ssize_t[:] child, const Py_ssize_t[:] parent,
                       const Py_ssize_t[:] component, const Py_ssize_t[:] row_kind, const double[:, :, :] row_vectors,
                       const Py_ssize_t[:] task_rows, const unsigned char[:] angular,
                       const Py_ssize_t[:] columns, double[::1] residual, double[:, ::1] matrix) noexcept nogil:
    """One configuration's residual (loop rows, then task errors: ``pose.shape[0]`` of them) and
    Jacobian columns ``columns`` (loop rows, then all task rows) from its frame states (F, 3),
    (F, 3, 3) and (F, 6, nv)."""
    cdef Py_ssize_t loops = child.shape[0], r, i, j, k, c, t, m
    cdef double direction[3]
    cdef double first[3]
    cdef double second[3]
    cdef double normal[3]
    for r in range(loops):
        i, j, k = child[r], parent[r], component[r]
        if row_kind[r] == 1:  # (R_p d) . ((R_p a_p) x (R_c a_c)), Jacobian (R_p d)^T (J_c - J_p)[3:]
            for m in range(3):
                direction[m] = (rotations[j, m, 0] * row_vectors[r, 0, 0] + rotations[j, m, 1] * row_vectors[r, 0, 1]
                                + rotations[j, m, 2] * row_vectors[r, 0, 2])
                first[m] = (rotations[j, m, 0] * row_vectors[r, 1, 0] + rotations[j, m, 1] * row_vectors[r, 1, 1]
                            + rotations[j, m, 2] * row_vectors[r, 1, 2])
                second[m] = (rotations[i, m, 0] * row_vectors[r, 2, 0] + rotations[i, m, 1] * row_vectors[r, 2, 1]
                             + rotations[i, m, 2] * row_vectors[r, 2, 2])
            _cross(normal, first, second)
            residual[r] = direction[0] * normal[0] + direction[1] * normal[1] + direction[2] * normal[2]
            for c in range(columns.shape[0]):
                matrix[r, c] = 0.0
                for m in range(3):
                    matrix[r, c] += direction[m] * (jacobian[i, 3 + m, columns[c]] - jacobian[j, 3 + m, columns[c]])
            continue
        if row_kind[r] == 2:
            residual[r] = _world_log_component(rotations[j], rotations[i], k - 3)
        else:
            residual[r] = positions[i, k] - positions[j, k]
        for c in range(columns.shape[0]):
            matrix[r, c] = jacobian[i, k, columns[c]] - jacobian[j, k, columns[c]]
    for t in range(task_rows.shape[0]):
        k = task_rows[t]
        for c in range(columns.shape[0]):
            matrix[loops + t, c] = jacobian[0, k, columns[c]]
        if t < pose.shape[0]:
            if angular[t]:
                residual[loops + t] = _wrap(atan2(rotations[0, 1, 0], rotations[0, 0, 0]) - pose[t])
            else:
                residual[loops + t] = positions[0, min(k, 2)] - pose[t]


def systems(const double[:, :, :] positions, const double[:, :, :, :] rotations, const double[:, :, :, :] jacobians,
            const double[:, :] poses, const Py_ssize_t[:] child, const Py_ssize_t[:] parent,
            const Py_ssize_t[:] component, const Py_ssize_t[:] row_kind, const double[:, :, :] row_vectors,
            const Py_ssize_t[:] task_rows, angular):
    """Residuals and Jacobians of the closure equations at N configurations.

    Args:
        positions, rotations, jacobians: Frame states (N, F, 3), (N, F, 3, 3), (N, F, 6, nv).
        poses: Task poses (N, m), or (N, 0) for the loop rows' residual alone.
        child, parent, component: The kept loop rows: row ``component`` (0-5) of the cut between
            frames ``child`` and ``parent``.
        row_kind, row_vectors: Each one's kind (0 translation, 1 a revolute cut's rotation row, 2
            a fixed cut's) and its vectors (d, a_p, a_c), shape (rows, 3, 3)
            (:meth:`~redres.model.closure.LoopConstraint.kept_row_kinds`).
        task_rows, angular: The task rows of frame 0 (0-5) and which is the angle about z.

    Returns:
        Residuals (N, rows + poses.shape[1]) [m, rad] and Jacobians (N, rows + m, nv), loop rows first.
    """
    cdef Py_ssize_t count = jacobians.shape[0], nv = jacobians.shape[3], n
    cdef Py_ssize_t loops = child.shape[0], tasks = task_rows.shape[0]
    cdef const unsigned char[:] is_angular = flags(angular)
    residuals_array = np.empty((count, loops + poses.shape[1]))
    matrices_array = np.empty((count, loops + tasks, nv))
    cdef double[:, ::1] residuals = residuals_array
    cdef double[:, :, ::1] matrices = matrices_array
    cdef const Py_ssize_t[:] columns = np.arange(nv, dtype=np.intp)
    with nogil:
        for n in range(count):
            _fill_system(positions[n], rotations[n], jacobians[n], poses[n], child, parent, component, row_kind,
                         row_vectors, task_rows, is_angular, columns, residuals[n], matrices[n])
    return residuals_array, matrices_array


cdef double _largest(const double[:] values) noexcept nogil:
    """max |values| (0 for none); NaN if one is NaN."""
    cdef double largest = 0.0, size
    cdef Py_ssize_t r
    for r in range(values.shape[0]):
        size = abs(values[r])
        if size != size:
            return size
        largest = max(largest, size)
    return largest


cdef void _integrate_quaternion(double[:] q, Py_ssize_t i, double a, double b, double c,
                                bint hemisphere) noexcept nogil:
    """q[i:i + 4] (x, y, z, w) times exp3 of the local rotation vector (a, b, c) [rad], renormalised
    and if ``hemisphere`` in that of q (Pinocchio's SE(3) integrate does so, its SO(3) one not)."""
    cdef double angle = sqrt(a * a + b * b + c * c), half_sine, half_cosine, x, y, z, w, ex, ey, ez, ew, size
    half_cosine = cos(0.5 * angle)
    half_sine = sin(0.5 * angle) / angle if angle > 1e-12 else 0.5
    ex, ey, ez, ew = a * half_sine, b * half_sine, c * half_sine, half_cosine
    x, y, z, w = q[i], q[i + 1], q[i + 2], q[i + 3]
    q[i] = w * ex + x * ew + y * ez - z * ey
    q[i + 1] = w * ey - x * ez + y * ew + z * ex
    q[i + 2] = w * ez + x * ey - y * ex + z * ew
    q[i + 3] = w * ew - x * ex - y * ey - z * ez
    size = sqrt(q[i] * q[i] + q[i + 1] * q[i + 1] + q[i + 2] * q[i + 2] + q[i + 3] * q[i + 3])
    if hemisphere and q[i] * x + q[i + 1] * y + q[i + 2] * z + q[i + 3] * w < 0.0:
        size = -size
    q[i] /= size
    q[i + 1] /= size
    q[i + 2] /= size
    q[i + 3] /= size


cdef void _integrate_free_flyer(double[:] q, Py_ssize_t i, const double* v) noexcept nogil:
    """q[i:i + 7] (t, x, y, z, w) times exp6 of the local twist v = (linear [m], angular [rad])."""
    cdef double a = v[3], b = v[4], c = v[5], angle = sqrt(a * a + b * b + c * c), first, second
    cdef double shift[3]
    cdef double turned[3]
    cdef double twice[3]
    cdef double x = q[i + 3], y = q[i + 4], z = q[i + 5], w = q[i + 6], scale
    cdef Py_ssize_t k
    if angle > 1e-6:
        first, second = (1.0 - cos(angle)) / (angle * angle), (angle - sin(angle)) / (angle * angle * angle)
    else:
        first, second = 0.5 - angle * angle / 24.0, 1.0 / 6.0 - angle * angle / 120.0
    shift[0] = b * v[2] - c * v[1]  # V v = v + first w x v + second w x (w x v)
    shift[1] = c * v[0] - a * v[2]
    shift[2] = a * v[1] - b * v[0]
    twice[0] = b * shift[2] - c * shift[1]
    twice[1] = c * shift[0] - a * shift[2]
    twice[2] = a * shift[1] - b * shift[0]
    for k in range(3):
        turned[k] = v[k] + first * shift[k] + second * twice[k]
    scale = 2.0 / (x * x + y * y + z * z + w * w)  # t += R(q) V v
    q[i] += ((1.0 - scale * (y * y + z * z)) * turned[0] + scale * (x * y - z * w) * turned[1]
             + scale * (x * z + y * w) * turned[2])
    q[i + 1] += (scale * (x * y + z * w) * turned[0] + (1.0 - scale * (x * x + z * z)) * turned[1]
                 + scale * (y * z - x * w) * turned[2])
    q[i + 2] += (scale * (x * z - y * w) * turned[0] + scale * (y * z + x * w) * turned[1]
                 + (1.0 - scale * (x * x + y * y)) * turned[2])
    _integrate_quaternion(q, i + 3, a, b, c, True)


cdef void _integrate_planar(double[:] q, Py_ssize_t i, double vx, double vy, double rate) noexcept nogil:
    """q[i:i + 4] (x, y, cos, sin) times SE(2)'s exp of the local twist (vx, vy [m], rate [rad])."""
    cdef double sine = sin(rate), cosine = cos(rate), along, across, dx, dy, c = q[i + 2], s = q[i + 3], size
    if abs(rate) > 1e-6:
        along, across = sine / rate, (1.0 - cosine) / rate
    else:
        along, across = 1.0 - rate * rate / 6.0, 0.5 * rate
    dx, dy = along * vx - across * vy, across * vx + along * vy
    q[i] += c * dx - s * dy
    q[i + 1] += s * dx + c * dy
    q[i + 2], q[i + 3] = c * cosine - s * sine, s * cosine + c * sine
    size = sqrt(q[i + 2] * q[i + 2] + q[i + 3] * q[i + 3])
    q[i + 2] /= size
    q[i + 3] /= size


def newton(const double[:, :] q, const double[:, :] poses, const Py_ssize_t[:] free, const Py_ssize_t[:] entry,
           const Py_ssize_t[:] layout, tuple tree, Py_ssize_t jacobian_size, const Py_ssize_t[:] child,
           const Py_ssize_t[:] parent, const Py_ssize_t[:] component, const Py_ssize_t[:] row_kind,
           const double[:, :, :] row_vectors, const Py_ssize_t[:] task_rows, angular, double tolerance,
           double accept_step, double largest_step, Py_ssize_t iterations):
    """Newton on the loop rows (and the task rows, if ``poses`` has columns) for the ``free`` entries of q.

    Args:
        q: Starting configurations (N, nq).
        poses: Task poses (N, m), or (N, 0) to close the loops alone.
        free: The velocity columns solved for; as many as the equations.
        entry, layout: Per velocity column, its joint's configuration entry and its kind: 0 a
            vector entry, 1 an unbounded revolute joint (q = (cos, sin), turned by the step), 2 the
            first column of a spherical joint (its quaternion times exp3 of the three columns'
            step), 4 of a free-flyer (times exp6), 5 of a planar joint (times SE(2)'s exp), 3 the
            other columns of these.
        tree: The arguments of :func:`~redres.model.tree_kernels.frame_states` after q, without
            ``jacobian_size``; jacobian_size: F * 6 * nv.
        child, parent, component, row_kind, row_vectors, task_rows, angular: As for :func:`systems`.
        tolerance: Residual max-norm at which a configuration has converged [m, rad].
        accept_step: A step smaller than this (max-norm) converges without a new evaluation.
        largest_step: A step larger than this (or not finite, from a singular system) fails.
        iterations: Evaluations per configuration at most.

    Returns:
        Configurations (N, nq), whether each converged (N,), its system's Jacobian (free
        columns) at its last evaluation (N, equations, free) and its final residual max-norm (N,).
    """
    cdef const Py_ssize_t[:] parents = tree[0], idx_q = tree[1], frame_joint = tree[5], column_joint = tree[7]
    cdef const Py_ssize_t[:] pair_frame = tree[8], pair_column = tree[9], fill_component = tree[10]
    cdef const Py_ssize_t[:] fill_pair = tree[11], fill_place = tree[12]
    cdef const unsigned char[:] revolute = flags(tree[2]), joint_unbounded = flags(tree[3])
    cdef const unsigned char[:] is_angular = flags(angular)
    cdef const Py_ssize_t[:] multiple = tree[13]
    cdef const Py_ssize_t[:] column_axis = tree[14]
    cdef const double[:] slide = tree[15]
    cdef const double[:, :, :] constants = tree[4], frame_constants = tree[6]
    cdef Py_ssize_t count = q.shape[0], nv = entry.shape[0], size = free.shape[0], joints = parents.shape[0]
    cdef Py_ssize_t frames = frame_joint.shape[0], rows = child.shape[0] + task_rows.shape[0]
    cdef Py_ssize_t equations = child.shape[0] + poses.shape[1], n, r, c, i, iteration
    cdef double cosine, sine, first, second, largest
    cdef bint any_active
    moved_array = np.array(q, dtype=float, order="C")
    converged_array = np.zeros(count, dtype=np.bool_)
    norms_array = np.full(count, np.inf)
    matrices_array = np.zeros((count, rows, size))
    cdef double[:, ::1] moved = moved_array
    cdef unsigned char[::1] converged = converged_array.view(np.uint8)
    cdef unsigned char[::1] active = np.ones(count, dtype=np.uint8)
    cdef double[::1] norms = norms_array
    cdef double[:, :, ::1] matrices = matrices_array
    cdef double[::1] residual = np.empty(equations)
    cdef double[:, ::1] work = np.empty((size, size)), step = np.empty((size, 1))
    cdef double[::1] full = np.zeros(nv)
    cdef double[:, ::1] joint_rotations = np.zeros((joints, 9)), joint_origins = np.zeros((joints, 3))
    cdef double[:, ::1] joint_axes = np.zeros((joints, 3)), positions = np.empty((frames, 3))
    cdef double[:, :, ::1] rotations = np.empty((frames, 3, 3))
    cdef double[::1] jacobian = np.zeros(jacobian_size)
    cdef double[:, ::1] axes = np.empty((nv, 3)), origins = np.empty((nv, 3))
    cdef const double[:, :, :] jacobian_rows = np.asarray(jacobian).reshape((-1, 6, nv))
    joint_rotations[0, 0] = joint_rotations[0, 4] = joint_rotations[0, 8] = 1.0
    with nogil:
        for iteration in range(iterations):
            any_active = False
            for n in range(count):
                if not active[n]:
                    continue
                any_active = True
                configuration_states(moved[n], parents, idx_q, revolute, joint_unbounded, constants, frame_joint,
                                     frame_constants, column_joint, pair_frame, pair_column, fill_component,
                                     fill_pair, fill_place, joint_rotations, joint_origins, joint_axes, positions,
                                     rotations, jacobian, axes, origins, multiple, column_axis, slide)
                _fill_system(positions, rotations, jacobian_rows, poses[n], child, parent, component, row_kind,
                             row_vectors, task_rows, is_angular, free, residual, matrices[n])
                norms[n] = _largest(residual)
                active[n] = False
                if norms[n] < tolerance:
                    converged[n] = True
                    continue
                for r in range(size):
                    step[r, 0] = -residual[r]
                    for c in range(size):
                        work[r, c] = matrices[n, r, c]
                if not solve_in_place(work, step):
                    continue  # singular: failed
                largest = _largest(step[:, 0])
                if not largest <= largest_step:  # also NaN
                    continue
                for c in range(size):
                    full[free[c]] = step[c, 0]
                for c in range(nv):
                    i = entry[c]
                    if layout[c] == 1:
                        cosine, sine = cos(full[c]), sin(full[c])
                        first, second = moved[n, i], moved[n, i + 1]
                        moved[n, i] = cosine * first - sine * second
                        moved[n, i + 1] = sine * first + cosine * second
                    elif layout[c] == 2:
                        _integrate_quaternion(moved[n], i, full[c], full[c + 1], full[c + 2], False)
                    elif layout[c] == 4:
                        _integrate_free_flyer(moved[n], i, &full[c])
                    elif layout[c] == 5:
                        _integrate_planar(moved[n], i, full[c], full[c + 1], full[c + 2])
                    elif layout[c] == 0:
                        moved[n, i] += full[c]
                for c in range(size):
                    full[free[c]] = 0.0
                if largest < accept_step:
                    converged[n] = True
                else:
                    active[n] = True
            if not any_active:
                break
    return moved_array, converged_array, matrices_array[:, :equations], norms_array
