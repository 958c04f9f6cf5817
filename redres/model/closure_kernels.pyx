# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""Compiled closure equations (kept loop rows and task rows) and the inverse kinematics' Newton on them.

A kept translation row is the difference of one row of two cut frames' positions (residual) and
LWA Jacobians; a revolute cut's rotation row is (R_p d) . ((R_p a_p) x (R_c a_c)), its Jacobian
row (R_p d)^T (J_c - J_p) (angular rows); a fixed cut's rotation row k is row k of
R_p log3(R_p^T R_c), its Jacobian row k of J_c - J_p (the formulas of
:class:`~redres.model.closure.LoopConstraint`). The task rows are frame 0's coordinates, those of
:class:`~redres.model.task_coordinates.TaskCoordinates` (positions in a reference frame, a planar
angle, a rotation vector log3 with J_log), the angles' errors wrapped to [-pi, pi) but the
rotation vector's. :func:`systems` builds them from
frame states at many configurations; :func:`newton` iterates the inverse kinematics of a tree of
natively supported joints without returning to Python between iterations, by the rules of
:func:`~redres.model.newton.solve` (whose :class:`~redres.model.newton.NewtonRules` it is passed),
which runs every other case in numpy. Built with the package (Cython).
"""

import numpy as np

from libc.math cimport INFINITY, M_PI, acos, atan2, cos, fmod, sin, sqrt, tan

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


cdef double _series_c(double angle) noexcept nogil:
    """c(phi) = 1/phi^2 - (1 + cos phi)/(2 phi sin phi) of J_log, by its series below 0.05 rad (as
    :func:`redres.model.task_coordinates._c_and_derivative`)."""
    cdef double a2 = angle * angle
    if angle < 0.05:
        return 1.0 / 12.0 + a2 / 720.0 + a2 * a2 / 30240.0 + a2 * a2 * a2 / 1209600.0
    return 1.0 / a2 - 1.0 / tan(0.5 * angle) / (2.0 * angle)


cdef double _series_dc(double angle) noexcept nogil:
    """c'(phi)/phi of :func:`_series_c`, by its series below 0.05 rad (as
    :func:`redres.model.task_coordinates._c_and_derivative`)."""
    cdef double a2 = angle * angle, half
    if angle < 0.05:
        return 1.0 / 360.0 + a2 / 7560.0 + a2 * a2 / 201600.0
    half = sin(0.5 * angle)
    return (-2.0 / (a2 * angle) + 1.0 / tan(0.5 * angle) / (2.0 * a2) + 1.0 / (4.0 * angle * half * half)) / angle


cdef void _skew_into(double out[3][3], const double* v) noexcept nogil:
    out[0][0], out[0][1], out[0][2] = 0.0, -v[2], v[1]
    out[1][0], out[1][1], out[1][2] = v[2], 0.0, -v[0]
    out[2][0], out[2][1], out[2][2] = -v[1], v[0], 0.0


cdef void _log3(const double relative[3][3], double* theta) noexcept nogil:
    """theta = log3(relative) [rad], |theta| < pi, by the formulas of
    :func:`redres.model.task_coordinates.log3` (the axis from the symmetric part near pi)."""
    cdef double cosine = min(1.0, max(-1.0, 0.5 * (relative[0][0] + relative[1][1] + relative[2][2] - 1.0)))
    cdef double angle = acos(cosine), sine = sin(angle), factor, size, best, dot
    cdef double vee[3]
    cdef double axis[3]
    cdef Py_ssize_t m, column = 0
    vee[0] = 0.5 * (relative[2][1] - relative[1][2])
    vee[1] = 0.5 * (relative[0][2] - relative[2][0])
    vee[2] = 0.5 * (relative[1][0] - relative[0][1])
    if cosine >= -0.9:
        factor = 1.0 + angle * angle / 6.0 if angle < 1e-6 else angle / sine
        for m in range(3):
            theta[m] = factor * vee[m]
        return
    best = -INFINITY  # R + R^T = 2 cos I + 2 (1 - cos) n n^T: n n^T's largest diagonal entry's column
    for m in range(3):
        if (relative[m][m] - cosine) / (1.0 - cosine) > best:
            best, column = (relative[m][m] - cosine) / (1.0 - cosine), m
    for m in range(3):
        axis[m] = (0.5 * (relative[m][column] + relative[column][m]) - (cosine if m == column else 0.0)) / (1.0 - cosine)
    size = sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
    dot = axis[0] * vee[0] + axis[1] * vee[1] + axis[2] * vee[2]
    for m in range(3):
        theta[m] = angle * axis[m] / size * (-1.0 if dot < 0.0 else 1.0)


cdef void _fill_task(const double[:] position, const double[:, :] rotation, const double[:, :] jacobian,
                     const double[:] pose, const Py_ssize_t[:] task_kind, const Py_ssize_t[:] task_component,
                     const double[:, :] reference, const Py_ssize_t[:] columns, double[:] residual,
                     double[:, ::1] matrix) noexcept nogil:
    """The task rows of one configuration: residuals (``pose.shape[0]`` of them) and Jacobian columns
    ``columns``, from the task frame's position (3,), rotation (3, 3) and LWA Jacobian (6, nv).

    Kinds (:attr:`~redres.model.equations.ClosureEquations.task_kinds`): 3 row ``task_component``
    of the LWA Jacobian itself (a world position, or 5: the angle about world z, atan2(R10, R00));
    0 position component k in the reference frame F, R_F^T (p - p_F); 1 the planar angle of
    R_F^T R; 2 component k of theta = log3(R_F^T R), its row (J_log(theta) R^T J_w)_k; angles'
    errors wrapped to [-pi, pi) but the rotation vector's. ``reference``: R_F's rows then p_F (4, 3).
    """
    cdef Py_ssize_t tasks = task_kind.shape[0], t, k, c, a, b, m
    cdef bint spatial = False
    cdef double relative[3][3]
    cdef double theta[3]
    cdef double jlog[3][3]
    cdef double skew[3][3]
    cdef double value, scale, along, across, weight, coefficient
    for t in range(tasks):
        spatial = spatial or task_kind[t] == 2
    for a in range(3):  # R_F^T R
        for b in range(3):
            relative[a][b] = (reference[0, a] * rotation[0, b] + reference[1, a] * rotation[1, b]
                              + reference[2, a] * rotation[2, b])
    if spatial:
        _log3(relative, theta)
        _skew_into(skew, theta)
        coefficient = _series_c(sqrt(theta[0] * theta[0] + theta[1] * theta[1] + theta[2] * theta[2]))
        for a in range(3):  # I + K / 2 + c K^2
            for b in range(3):
                value = skew[a][0] * skew[0][b] + skew[a][1] * skew[1][b] + skew[a][2] * skew[2][b]
                jlog[a][b] = (1.0 if a == b else 0.0) + 0.5 * skew[a][b] + coefficient * value
    for t in range(tasks):
        k = task_component[t]
        if task_kind[t] == 3:
            for c in range(columns.shape[0]):
                matrix[t, c] = jacobian[k, columns[c]]
            if t < pose.shape[0]:
                if k == 5:
                    residual[t] = _wrap(atan2(rotation[1, 0], rotation[0, 0]) - pose[t])
                else:
                    residual[t] = position[k] - pose[t]
        elif task_kind[t] == 0:
            for c in range(columns.shape[0]):
                matrix[t, c] = (reference[0, k] * jacobian[0, columns[c]] + reference[1, k] * jacobian[1, columns[c]]
                                + reference[2, k] * jacobian[2, columns[c]])
            if t < pose.shape[0]:
                residual[t] = (reference[0, k] * (position[0] - reference[3, 0])
                               + reference[1, k] * (position[1] - reference[3, 1])
                               + reference[2, k] * (position[2] - reference[3, 2])) - pose[t]
        elif task_kind[t] == 1:  # alpha' = w_z - c2 (b w_x + a w_y) / (a^2 + b^2), w = R_F^T J_w
            across, along = relative[1][0], relative[0][0]
            scale = relative[2][0] / (across * across + along * along)
            for c in range(columns.shape[0]):
                value = 0.0
                for m in range(3):
                    weight = -scale * along if m == 0 else (-scale * across if m == 1 else 1.0)
                    value += weight * (reference[0, m] * jacobian[3, columns[c]] + reference[1, m] * jacobian[4, columns[c]]
                                       + reference[2, m] * jacobian[5, columns[c]])
                matrix[t, c] = value
            if t < pose.shape[0]:
                residual[t] = _wrap(atan2(across, along) - pose[t])
        else:  # (J_log R^T J_w)_k
            for c in range(columns.shape[0]):
                value = 0.0
                for m in range(3):
                    value += jlog[k][m] * (rotation[0, m] * jacobian[3, columns[c]]
                                           + rotation[1, m] * jacobian[4, columns[c]]
                                           + rotation[2, m] * jacobian[5, columns[c]])
                matrix[t, c] = value
            if t < pose.shape[0]:
                residual[t] = theta[k] - pose[t]


cdef void _fill_system(const double[:, :] positions, const double[:, :, :] rotations, const double[:, :, :] jacobian,
                       const double[:] pose, const Py_ssize_t[:] child, const Py_ssize_t[:] parent,
                       const Py_ssize_t[:] component, const Py_ssize_t[:] row_kind, const double[:, :, :] row_vectors,
                       const Py_ssize_t[:] task_kind, const Py_ssize_t[:] task_component, const double[:, :] reference,
                       const Py_ssize_t[:] columns, double[::1] residual, double[:, ::1] matrix) noexcept nogil:
    """One configuration's residual (loop rows, then task errors: ``pose.shape[0]`` of them) and
    Jacobian columns ``columns`` (loop rows, then all task rows) from its frame states (F, 3),
    (F, 3, 3) and (F, 6, nv)."""
    cdef Py_ssize_t loops = child.shape[0], r, i, j, k, c, m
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
    if task_kind.shape[0]:
        _fill_task(positions[0], rotations[0], jacobian[0], pose, task_kind, task_component, reference, columns,
                   residual[loops:], matrix[loops:])


def task_variation(const double[:, :, :] rotations, const double[:, :, :] jacobians,
                   const double[:, :, :, :] variations, const double[:, :, :] velocity,
                   const Py_ssize_t[:] task_kind, const Py_ssize_t[:] task_component, const double[:, :] reference):
    """Derivatives of the task rows' Jacobian along velocities, for positions in a reference frame
    (kind 0), a planar angle in it (kind 1) and rotation-vector components (kind 2), as
    :meth:`~redres.model.task_coordinates.TaskCoordinates.jacobian_variation`:
    d(J_log R^T J_w) = J_log'(d theta) R^T J_w + J_log (-[w_l]x R^T J_w + R^T dJ_w), w_l = R^T J_w v,
    d theta = J_log w_l; the planar angle's row w_z - s (b w_x + a w_y), s = c2 / (a^2 + b^2), of
    w = R_F^T J_w and c = (b, a, c2) = R_F^T R e_x, turned by dc = w v x c.

    Args:
        rotations, jacobians: The task frame's orientations (N, 3, 3) and LWA Jacobians (N, 6, nv).
        variations: Those Jacobians' derivatives along ``velocity`` (N, D, 6, nv).
        velocity: (N, D, nv).
        task_kind, task_component, reference: As for :func:`systems` (kinds 0 and 2 only).

    Returns:
        Shape (N, D, m, nv).
    """
    cdef Py_ssize_t count = velocity.shape[0], directions = velocity.shape[1], nv = velocity.shape[2]
    cdef Py_ssize_t tasks = task_kind.shape[0], n, d, t, k, a, b, m, c
    result = np.empty((count, directions, tasks, nv))
    cdef double[:, :, :, ::1] out = result
    cdef double[:, ::1] local = np.empty((3, nv)), d_local = np.empty((3, nv))
    cdef double relative[3][3]
    cdef double skew[3][3]
    cdef double jlog[3][3]
    cdef double d_skew[3][3]
    cdef double d_jlog[3][3]
    cdef double square[3][3]
    cdef double theta[3]
    cdef double omega[3]
    cdef double d_theta[3]
    cdef double coefficient, derivative, along, value, scale, d_scale, size
    cdef double spin[3]
    cdef double d_column[3]
    cdef double[:, ::1] planar = np.empty((3, nv)), d_planar = np.empty((3, nv))
    cdef bint has_planar = False
    for t in range(tasks):
        has_planar = has_planar or task_kind[t] == 1
    with nogil:
        for n in range(count):
            for a in range(3):
                for b in range(3):
                    relative[a][b] = (reference[0, a] * rotations[n, 0, b] + reference[1, a] * rotations[n, 1, b]
                                      + reference[2, a] * rotations[n, 2, b])
            _log3(relative, theta)
            _skew_into(skew, theta)
            along = sqrt(theta[0] * theta[0] + theta[1] * theta[1] + theta[2] * theta[2])
            coefficient, derivative = _series_c(along), _series_dc(along)
            for a in range(3):
                for b in range(3):
                    square[a][b] = skew[a][0] * skew[0][b] + skew[a][1] * skew[1][b] + skew[a][2] * skew[2][b]
                    jlog[a][b] = (1.0 if a == b else 0.0) + 0.5 * skew[a][b] + coefficient * square[a][b]
            for m in range(3):  # R^T J_w
                for c in range(nv):
                    local[m, c] = (rotations[n, 0, m] * jacobians[n, 3, c] + rotations[n, 1, m] * jacobians[n, 4, c]
                                   + rotations[n, 2, m] * jacobians[n, 5, c])
            for d in range(directions):
                for m in range(3):
                    omega[m] = 0.0
                    for c in range(nv):
                        omega[m] += local[m, c] * velocity[n, d, c]
                for m in range(3):
                    d_theta[m] = jlog[m][0] * omega[0] + jlog[m][1] * omega[1] + jlog[m][2] * omega[2]
                _skew_into(d_skew, d_theta)
                along = theta[0] * d_theta[0] + theta[1] * d_theta[1] + theta[2] * d_theta[2]
                for a in range(3):  # J_log' = [dt]x / 2 + (c'/phi) (theta . dt) K^2 + c ([dt]x K + K [dt]x)
                    for b in range(3):
                        value = 0.0
                        for m in range(3):
                            value += d_skew[a][m] * skew[m][b] + skew[a][m] * d_skew[m][b]
                        d_jlog[a][b] = 0.5 * d_skew[a][b] + derivative * along * square[a][b] + coefficient * value
                for c in range(nv):  # -[w_l]x R^T J_w + R^T dJ_w
                    for m in range(3):
                        d_local[m, c] = (-(omega[(m + 1) % 3] * local[(m + 2) % 3, c]
                                           - omega[(m + 2) % 3] * local[(m + 1) % 3, c])
                                         + rotations[n, 0, m] * variations[n, d, 3, c]
                                         + rotations[n, 1, m] * variations[n, d, 4, c]
                                         + rotations[n, 2, m] * variations[n, d, 5, c])
                if has_planar:  # R_F^T J_w, R_F^T dJ_w, w_F = R_F^T J_w v and dc = w_F x c
                    for m in range(3):
                        spin[m] = 0.0
                        for c in range(nv):
                            planar[m, c] = (reference[0, m] * jacobians[n, 3, c] + reference[1, m] * jacobians[n, 4, c]
                                            + reference[2, m] * jacobians[n, 5, c])
                            d_planar[m, c] = (reference[0, m] * variations[n, d, 3, c]
                                              + reference[1, m] * variations[n, d, 4, c]
                                              + reference[2, m] * variations[n, d, 5, c])
                            spin[m] += planar[m, c] * velocity[n, d, c]
                    for m in range(3):
                        d_column[m] = (spin[(m + 1) % 3] * relative[(m + 2) % 3][0]
                                       - spin[(m + 2) % 3] * relative[(m + 1) % 3][0])
                    size = relative[1][0] * relative[1][0] + relative[0][0] * relative[0][0]
                    scale = relative[2][0] / size
                    d_scale = (d_column[2] / size - relative[2][0] * 2.0 * (relative[1][0] * d_column[1]
                                                                           + relative[0][0] * d_column[0]) / (size * size))
                for t in range(tasks):
                    k = task_component[t]
                    if task_kind[t] == 1:
                        for c in range(nv):
                            out[n, d, t, c] = (d_planar[2, c] - scale * (relative[0][0] * d_planar[0, c]
                                                                        + relative[1][0] * d_planar[1, c])
                                               - d_scale * (relative[0][0] * planar[0, c] + relative[1][0] * planar[1, c])
                                               - scale * (d_column[0] * planar[0, c] + d_column[1] * planar[1, c]))
                    elif task_kind[t] == 0:
                        for c in range(nv):
                            out[n, d, t, c] = (reference[0, k] * variations[n, d, 0, c]
                                               + reference[1, k] * variations[n, d, 1, c]
                                               + reference[2, k] * variations[n, d, 2, c])
                    else:
                        for c in range(nv):
                            value = 0.0
                            for m in range(3):
                                value += d_jlog[k][m] * local[m, c] + jlog[k][m] * d_local[m, c]
                            out[n, d, t, c] = value
    return result


def systems(const double[:, :, :] positions, const double[:, :, :, :] rotations, const double[:, :, :, :] jacobians,
            const double[:, :] poses, const Py_ssize_t[:] child, const Py_ssize_t[:] parent,
            const Py_ssize_t[:] component, const Py_ssize_t[:] row_kind, const double[:, :, :] row_vectors,
            const Py_ssize_t[:] task_kind, const Py_ssize_t[:] task_component, const double[:, :] reference):
    """Residuals and Jacobians of the closure equations at N configurations.

    Args:
        positions, rotations, jacobians: Frame states (N, F, 3), (N, F, 3, 3), (N, F, 6, nv).
        poses: Task poses (N, m), or (N, 0) for the loop rows' residual alone.
        child, parent, component: The kept loop rows: row ``component`` (0-5) of the cut between
            frames ``child`` and ``parent``.
        row_kind, row_vectors: Each one's kind (0 translation, 1 a revolute cut's rotation row, 2
            a fixed cut's) and its vectors (d, a_p, a_c), shape (rows, 3, 3)
            (:meth:`~redres.model.closure.LoopConstraint.kept_row_kinds`).
        task_kind, task_component, reference: The task rows of frame 0: each one's kind and
            component, and the reference frame (R_F's rows, then its origin; (4, 3)), as
            :func:`_fill_task` reads them.

    Returns:
        Residuals (N, rows + poses.shape[1]) [m, rad] and Jacobians (N, rows + m, nv), loop rows first.
    """
    cdef Py_ssize_t count = jacobians.shape[0], nv = jacobians.shape[3], n
    cdef Py_ssize_t loops = child.shape[0], tasks = task_kind.shape[0]
    residuals_array = np.empty((count, loops + poses.shape[1]))
    matrices_array = np.empty((count, loops + tasks, nv))
    cdef double[:, ::1] residuals = residuals_array
    cdef double[:, :, ::1] matrices = matrices_array
    cdef const Py_ssize_t[:] columns = np.arange(nv, dtype=np.intp)
    with nogil:
        for n in range(count):
            _fill_system(positions[n], rotations[n], jacobians[n], poses[n], child, parent, component, row_kind,
                         row_vectors, task_kind, task_component, reference, columns, residuals[n], matrices[n])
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
           const double[:, :, :] row_vectors, const Py_ssize_t[:] task_kind, const Py_ssize_t[:] task_component,
           const double[:, :] reference, double tolerance,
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
        child, parent, component, row_kind, row_vectors, task_kind, task_component, reference: As
            for :func:`systems`.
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
    cdef const Py_ssize_t[:] multiple = tree[13]
    cdef const Py_ssize_t[:] column_axis = tree[14]
    cdef const double[:] slide = tree[15]
    cdef const double[:, :, :] constants = tree[4], frame_constants = tree[6]
    cdef Py_ssize_t count = q.shape[0], nv = entry.shape[0], size = free.shape[0], joints = parents.shape[0]
    cdef Py_ssize_t frames = frame_joint.shape[0], rows = child.shape[0] + task_kind.shape[0]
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
                             row_vectors, task_kind, task_component, reference, free, residual, matrices[n])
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
