# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""Compiled loops of the inverse kinematics' linear algebra: Newton steps, tangent maps and
their derivatives in zeta.

The formulas are those of :meth:`~redres.model.robot_model.RobotModel.redundancy_derivatives`;
each configuration's small dense systems (9 x 9 for the 3PRRR) are solved in one loop
instead of one LAPACK call each. A matrix that is exactly singular (a zero pivot, as
LAPACK's ``getrf`` reports it) is reported, not raised: :func:`newton_steps` gives it an
infinite step, the others return ``False`` and their callers raise :class:`numpy.linalg.LinAlgError`, as
numpy's ``inv`` would. Built with the package (Cython); ``solve_in_place`` and ``multiply`` are
C-level helpers of the other compiled modules (``map_kernels.pxd``).
"""

import numpy as np

from libc.math cimport INFINITY


cdef bint solve_in_place(double[:, ::1] work, double[:, ::1] right) noexcept nogil:
    """Gauss-Jordan elimination with partial pivoting: ``work`` (n, n) becomes I and ``right``
    (n, r) becomes work^-1 right; False (both then partly reduced) if work is singular."""
    cdef Py_ssize_t n = work.shape[0], columns = right.shape[1], i, j, c, pivot
    cdef double scale, factor, swap
    for j in range(n):
        pivot = j
        for i in range(j + 1, n):
            if abs(work[i, j]) > abs(work[pivot, j]):
                pivot = i
        if work[pivot, j] == 0.0:
            return False
        if pivot != j:
            for c in range(n):
                swap = work[j, c]
                work[j, c] = work[pivot, c]
                work[pivot, c] = swap
            for c in range(columns):
                swap = right[j, c]
                right[j, c] = right[pivot, c]
                right[pivot, c] = swap
        scale = 1.0 / work[j, j]
        for c in range(j, n):  # the pivot row's columns before j are eliminated: exact zeros
            work[j, c] *= scale
        for c in range(columns):
            right[j, c] *= scale
        for i in range(n):
            factor = work[i, j]
            if i != j and factor != 0.0:
                for c in range(j, n):
                    work[i, c] -= factor * work[j, c]
                for c in range(columns):
                    right[i, c] -= factor * right[j, c]
    return True


cdef bint _invert(const double[:, :] matrix, double[:, ::1] out, double[:, ::1] work) noexcept nogil:
    """``out`` = the inverse of a square ``matrix`` (``work``: scratch of its shape); False if it is singular."""
    cdef Py_ssize_t n = matrix.shape[0], i, j
    for i in range(n):
        for j in range(n):
            work[i, j] = matrix[i, j]
            out[i, j] = 1.0 if i == j else 0.0
    return solve_in_place(work, out)


cdef void multiply(const double[:, :] a, const double[:, :] b, double scale, double[:, ::1] out) noexcept nogil:
    """out = scale a b for matrices a (r, s) and b (s, c)."""
    cdef Py_ssize_t i, j, k
    cdef double value
    for i in range(a.shape[0]):
        for j in range(b.shape[1]):
            value = 0.0
            for k in range(a.shape[1]):
                value += a[i, k] * b[k, j]
            out[i, j] = scale * value


cdef void _gather_rows(const double[:, :] matrix, const Py_ssize_t[:] rows, double[:, ::1] first,
                       double[:, ::1] rest) noexcept nogil:
    """The ``rows`` of ``matrix``, split into its first ``first.shape[1]`` columns and the rest."""
    cdef Py_ssize_t split = first.shape[1], a, c
    for a in range(rows.shape[0]):
        for c in range(split):
            first[a, c] = matrix[rows[a], c]
        for c in range(rest.shape[1]):
            rest[a, c] = matrix[rows[a], split + c]


def newton_steps(const double[:, :, :] matrices, const double[:, :] residuals):
    """Steps -A^-1 r for square systems A (N, n, n) and residuals r (N, n), shape (N, n); all inf
    where A is singular."""
    cdef Py_ssize_t count = residuals.shape[0], n = residuals.shape[1], k, r, c
    result = np.empty((count, n))
    cdef double[:, ::1] steps = result
    cdef double[:, ::1] work = np.empty((n, n)), step = np.empty((n, 1))
    with nogil:
        for k in range(count):
            for r in range(n):
                step[r, 0] = -residuals[k, r]
                for c in range(n):
                    work[r, c] = matrices[k, r, c]
            if solve_in_place(work, step):
                for r in range(n):
                    steps[k, r] = step[r, 0]
            else:
                for r in range(n):
                    steps[k, r] = INFINITY
    return result


def tangent_maps(const double[:, :, ::1] systems, const Py_ssize_t[:] unknown_v, const Py_ssize_t[:] redundant_v,
                 Py_ssize_t m):
    r"""S^-1 and :math:`\Phi = dq/d(X, \zeta)` of constraint systems C = [K; T] (N, R, nv), task rows last.

    S is C's unknown columns (R of them); :math:`C \Phi = [0, 0; I, 0]` with the redundant rows
    of :math:`\Phi` equal to [0, I].

    Returns:
        S^-1 (N, R, R), :math:`\Phi` (N, nv, m + Nr), and False if some S is singular.
    """
    cdef Py_ssize_t count = systems.shape[0], rows = systems.shape[1], nv = systems.shape[2]
    cdef Py_ssize_t nr = redundant_v.shape[0], k, r, c, j, entries
    cdef double value
    inverses_array, maps_array = np.empty((count, rows, rows)), np.zeros((count, nv, m + nr))
    cdef Py_ssize_t[::1] nonzero = np.empty(rows, dtype=np.intp)
    cdef double[:, :, ::1] inverses = inverses_array, maps = maps_array
    cdef double[:, ::1] unknown = np.empty((rows, rows)), work = np.empty((rows, rows))
    cdef double[:, ::1] right = np.zeros((rows, m + nr)), product = np.empty((rows, m + nr))
    cdef bint regular = True
    with nogil:
        for k in range(count):
            for r in range(rows):
                for c in range(rows):
                    unknown[r, c] = systems[k, r, unknown_v[c]]
                for c in range(m):
                    right[r, c] = 1.0 if r == rows - m + c else 0.0
                for j in range(nr):
                    right[r, m + j] = -systems[k, r, redundant_v[j]]
            if not _invert(unknown, inverses[k], work):
                regular = False
                break
            for c in range(m + nr):  # product = S^-1 right from right's nonzero rows (a carriage's column: its leg's)
                entries = 0
                for r in range(rows):
                    if right[r, c] != 0.0:
                        nonzero[entries] = r
                        entries += 1
                for r in range(rows):
                    value = 0.0
                    for j in range(entries):
                        value += inverses[k, r, nonzero[j]] * right[nonzero[j], c]
                    product[r, c] = value
            for r in range(rows):
                for c in range(m + nr):
                    maps[k, unknown_v[r], c] = product[r, c]
            for j in range(nr):
                maps[k, redundant_v[j], m + j] = 1.0
    return inverses_array, maps_array, regular


def redundancy_derivatives(const double[:, :, ::1] inverses, const double[:, :, ::1] maps,
                           const double[:, :, :, ::1] loop_variations, const double[:, :, :, ::1] task_variations,
                           const Py_ssize_t[:] unknown_v, const Py_ssize_t[:] other_rows, const Py_ssize_t[:] other_v,
                           const Py_ssize_t[:] others, const Py_ssize_t[:] redundant, Py_ssize_t curved):
    r"""J, dJ/dzeta and the curvatures W from :func:`tangent_maps` and the variations of C.

    Each :math:`dC_j \Phi` is formed from dC_j's nonzero entries and rows only, and
    :math:`d\Phi_j = -S^{-1} dC_j \Phi` on the rows that J needs (all rows, for the curvatures'
    configurations): a redundant joint moves its own leg at fixed pose, so dC_j is zero outside
    the rows of the loops it closes. The sums run in the order of the dense products, so the
    results are theirs to the last bit.

    Args:
        inverses, maps: S^-1 (N, R, R) and :math:`\Phi` (N, nv, m + Nr).
        loop_variations, task_variations: dC along each tangent :math:`v_j`, the loop rows
            (N, Nr, R - m, nv) and the task rows (N, Nr, m, nv).
        unknown_v: The unknown velocity columns (R,); other_rows: the non-redundant actuators'
            places among them (m,); other_v: those actuators' velocity columns (m,).
        others, redundant: Actuator-order columns of the non-redundant and redundant actuators.
        curved: W for the first ``curved`` configurations.

    Returns:
        J (N, m, actuators), dJ (N, Nr, m, actuators), W (curved, nv, Nr, Nr) and False if some
        :math:`P = \partial\theta/\partial X` is singular.
    """
    cdef Py_ssize_t count = maps.shape[0], nv = maps.shape[1], columns = maps.shape[2], rows = inverses.shape[1]
    cdef Py_ssize_t m = others.shape[0], nr = redundant.shape[0], actuators = m + nr
    cdef Py_ssize_t loop_rows = loop_variations.shape[2]
    cdef Py_ssize_t k, a, b, i, j, r, v, c, active, place
    cdef double value, entry
    cdef const double* row
    cdef bint touched
    jacobians_array = np.zeros((count, m, actuators))
    derivatives_array = np.zeros((count, nr, m, actuators))
    curvatures_array = np.zeros((curved, nv, nr, nr))
    cdef double[:, :, ::1] jacobians = jacobians_array
    cdef double[:, :, :, ::1] derivatives = derivatives_array, curvatures = curvatures_array
    # P and Q: Phi's rows of the other actuators; d_p, d_q: their derivatives (d Phi's rows)
    cdef double[:, ::1] p_matrix = np.empty((m, m)), q_matrix = np.empty((m, nr)), work = np.empty((m, m))
    cdef double[:, ::1] j_theta = np.empty((m, m)), j_zeta = np.empty((m, nr))
    cdef double[:, ::1] moved = np.empty((rows, columns)), d_phi = np.empty((rows, columns))
    cdef double[:, ::1] d_p = np.empty((m, m)), d_q = np.empty((m, nr))
    cdef double[:, ::1] half = np.empty((m, m)), d_theta = np.empty((m, m))
    cdef double[:, ::1] d_zeta = np.empty((m, nr)), d_zeta_part = np.empty((m, nr))
    cdef Py_ssize_t[::1] moved_rows = np.empty(rows, dtype=np.intp)
    cdef Py_ssize_t[::1] every_row = np.arange(rows, dtype=np.intp)
    cdef Py_ssize_t wanted_count
    cdef bint regular = True
    with nogil:
        for k in range(count):
            _gather_rows(maps[k], other_v, p_matrix, q_matrix)
            if not _invert(p_matrix, j_theta, work):
                regular = False
                break
            multiply(j_theta, q_matrix, -1.0, j_zeta)  # J_zeta = -J_theta Q
            for a in range(m):
                for b in range(m):
                    jacobians[k, a, others[b]] = j_theta[a, b]
                for i in range(nr):
                    jacobians[k, a, redundant[i]] = j_zeta[a, i]
            wanted_count = rows if k < curved else m
            for j in range(nr):
                active = 0  # moved = dC_j Phi on the rows where dC_j has entries
                for r in range(rows):
                    if r < loop_rows:
                        row = &loop_variations[k, j, r, 0]
                    else:
                        row = &task_variations[k, j, r - loop_rows, 0]
                    touched = False
                    for v in range(nv):
                        entry = row[v]
                        if entry != 0.0:
                            if not touched:
                                for c in range(columns):
                                    moved[active, c] = 0.0
                                touched = True
                            for c in range(columns):
                                moved[active, c] += entry * maps[k, v, c]
                    if touched:
                        moved_rows[active] = r
                        active += 1
                for i in range(wanted_count):  # d Phi (unknown rows) = -S^-1 dC_j Phi
                    place = every_row[i] if k < curved else other_rows[i]
                    for c in range(columns):
                        value = 0.0
                        for a in range(active):
                            value += inverses[k, place, moved_rows[a]] * moved[a, c]
                        d_phi[i, c] = -value
                if k < curved:
                    _gather_rows(d_phi, other_rows, d_p, d_q)
                else:
                    for a in range(m):
                        for c in range(m):
                            d_p[a, c] = d_phi[a, c]
                        for c in range(nr):
                            d_q[a, c] = d_phi[a, m + c]
                multiply(d_p, j_theta, 1.0, half)  # dJ_theta = -J_theta dP J_theta
                multiply(j_theta, half, -1.0, d_theta)
                multiply(d_theta, q_matrix, -1.0, d_zeta)  # dJ_zeta = -(dJ_theta Q + J_theta dQ)
                multiply(j_theta, d_q, -1.0, d_zeta_part)
                for a in range(m):
                    for b in range(m):
                        derivatives[k, j, a, others[b]] = d_theta[a, b]
                    for i in range(nr):
                        derivatives[k, j, a, redundant[i]] = d_zeta[a, i] + d_zeta_part[a, i]
                if k < curved:  # d V[., i] / dzeta_j on the unknown rows
                    for r in range(rows):
                        for i in range(nr):
                            curvatures[k, unknown_v[r], i, j] = d_phi[r, m + i]
        if regular:
            for k in range(curved):  # symmetric in (i, j) up to rounding: symmetrised
                for v in range(nv):
                    for i in range(nr):
                        for j in range(i + 1, nr):
                            value = 0.5 * (curvatures[k, v, i, j] + curvatures[k, v, j, i])
                            curvatures[k, v, i, j] = value
                            curvatures[k, v, j, i] = value
    return jacobians_array, derivatives_array, curvatures_array, regular
