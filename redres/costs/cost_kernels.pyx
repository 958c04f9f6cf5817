# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""Compiled loops of the costs H1 (:mod:`~redres.costs.jacobian_isotropy`) and H2
(:mod:`~redres.costs.link_distance`), one configuration at a time; built with the package (Cython).

H1's eigen-decomposition of G = J J^T is by Jacobi rotations: numpy's batched ``eigh`` costs
~1 us per small matrix, more than the whole loop here.
"""

import numpy as np

from libc.math cimport INFINITY, fabs, sqrt

cdef double _EPSILON = np.finfo(float).eps


cdef void _symmetric_eigen(double[:, ::1] matrix, double[::1] eigenvalues, double[:, ::1] vectors) noexcept nogil:
    """See :func:`symmetric_eigen`."""
    cdef Py_ssize_t m = matrix.shape[0], i, j, k, p, q, smallest, sweep
    cdef double off, theta, tangent, cosine, sine, kp, kq, swap
    cdef bint rotated
    for i in range(m):
        for j in range(m):
            vectors[i, j] = 1.0 if i == j else 0.0
    for sweep in range(60):
        rotated = False
        for p in range(m - 1):
            for q in range(p + 1, m):
                off = matrix[p, q]
                # negligible against both diagonal entries (Demmel and Veselic's test, which keeps each
                # eigenvalue to rounding relative to its own size); a smaller bound would chase rounding
                if fabs(off) <= _EPSILON * sqrt(fabs(matrix[p, p] * matrix[q, q])) or off == 0.0:
                    matrix[p, q] = 0.0
                    matrix[q, p] = 0.0
                    continue
                rotated = True
                theta = (matrix[q, q] - matrix[p, p]) / (2.0 * off)
                tangent = (1.0 if theta >= 0.0 else -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0))
                cosine = 1.0 / sqrt(tangent * tangent + 1.0)
                sine = tangent * cosine
                matrix[p, p] -= tangent * off  # the rotation that zeroes (p, q), kept symmetric
                matrix[q, q] += tangent * off
                matrix[p, q] = 0.0
                matrix[q, p] = 0.0
                for k in range(m):
                    if k != p and k != q:
                        kp, kq = matrix[k, p], matrix[k, q]
                        matrix[k, p] = cosine * kp - sine * kq
                        matrix[p, k] = matrix[k, p]
                        matrix[k, q] = sine * kp + cosine * kq
                        matrix[q, k] = matrix[k, q]
                for k in range(m):
                    kp, kq = vectors[k, p], vectors[k, q]
                    vectors[k, p] = cosine * kp - sine * kq
                    vectors[k, q] = sine * kp + cosine * kq
        if not rotated:
            break
    for i in range(m):
        eigenvalues[i] = matrix[i, i]
    for i in range(m):  # sort ascending, the vectors along
        smallest = i
        for j in range(i + 1, m):
            if eigenvalues[j] < eigenvalues[smallest]:
                smallest = j
        if smallest != i:
            swap = eigenvalues[i]
            eigenvalues[i] = eigenvalues[smallest]
            eigenvalues[smallest] = swap
            for k in range(m):
                swap = vectors[k, i]
                vectors[k, i] = vectors[k, smallest]
                vectors[k, smallest] = swap


def symmetric_eigen(double[:, ::1] matrix, double[::1] eigenvalues, double[:, ::1] vectors) -> None:
    """Eigenvalues (ascending) and orthonormal eigenvectors (columns) of a small symmetric matrix,
    by cyclic Jacobi rotations (``matrix`` is overwritten). Jacobi is accurate to rounding relative
    to each eigenvalue's size; a 3 x 3 takes 3-5 sweeps (the 3PRRR's: 3-4, counting the last,
    which finds nothing left to rotate)."""
    _symmetric_eigen(matrix, eigenvalues, vectors)


def isotropy(const double[:, :, :] jacobians, const double[:, :, :, :] derivatives):
    """H1 (N,) and its gradient (N, Nr) from J (N, m, actuators) and dJ/dzeta (N, Nr, m, actuators);
    -inf (gradient 0) where J J^T is singular. With W = u1 (J^T u1)^T / lambda_1 - G^-1 J / 2,
    dH1/dzeta_j = 2 H1 sum_ab dJ_j[a, b] W[a, b]."""
    cdef Py_ssize_t count = derivatives.shape[0], nr = derivatives.shape[1], m = derivatives.shape[2]
    cdef Py_ssize_t actuators = derivatives.shape[3], k, a, b, e, j
    cdef double value, product, inverse, total
    values_array, gradients_array = np.empty(count), np.zeros((count, nr))
    cdef double[::1] values = values_array
    cdef double[:, ::1] gradients = gradients_array
    cdef double[:, ::1] weights = np.empty((m, actuators)), projected = np.empty((m, actuators))  # W and U^T J
    cdef double[:, ::1] gram = np.empty((m, m)), vectors = np.empty((m, m))
    cdef double[::1] eigenvalues = np.empty(m)
    with nogil:
        for k in range(count):
            for a in range(m):  # G = J J^T
                for b in range(m):
                    total = 0.0
                    for e in range(actuators):
                        total += jacobians[k, a, e] * jacobians[k, b, e]
                    gram[a, b] = total
            _symmetric_eigen(gram, eigenvalues, vectors)
            if not eigenvalues[0] > 0.0:
                values[k] = -INFINITY
                continue
            product = 1.0
            for e in range(m):
                product *= eigenvalues[e]
            value = -eigenvalues[m - 1] / sqrt(product)
            values[k] = value
            for a in range(m):  # U^T J
                for b in range(actuators):
                    total = 0.0
                    for e in range(m):
                        total += vectors[e, a] * jacobians[k, e, b]
                    projected[a, b] = total
            for a in range(m):
                for b in range(actuators):
                    inverse = 0.0  # (G^-1 J)[a, b] = sum_e U[a, e] (U^T J)[e, b] / lambda_e
                    for e in range(m):
                        inverse += vectors[a, e] * projected[e, b] / eigenvalues[e]
                    # u1 (J^T u1)^T, with (J^T u1)[b] = (U^T J)[m - 1, b]
                    weights[a, b] = vectors[a, m - 1] * projected[m - 1, b] / eigenvalues[m - 1] - 0.5 * inverse
            for j in range(nr):
                total = 0.0
                for a in range(m):
                    for b in range(actuators):
                        total += derivatives[k, j, a, b] * weights[a, b]
                gradients[k, j] = 2.0 * value * total
    return values_array, gradients_array


def distance_deviations(const double[:, :, :] positions, const double[:, :, :, :] jacobians,
                        const double[:, :, :] tangents, const double[:] references):
    """H2 (N,) and its gradient (N, Nr) from the pairs' frame positions (N, 2 P, 3) [m], their
    Jacobians (N, 2 P, 3, nv) and dq/dzeta (N, nv, Nr): d(l - |r|)/dzeta_j = -(r / |r|) . dr/dzeta_j
    with dr/dzeta_j = (J_b - J_a) dq/dzeta_j."""
    cdef Py_ssize_t count = tangents.shape[0], nv = tangents.shape[1], nr = tangents.shape[2]
    cdef Py_ssize_t k, pair, a, b, r, v, j
    cdef double distance, deviation, rate
    values_array, gradients_array = np.zeros(count), np.zeros((count, nr))
    cdef double[::1] values = values_array
    cdef double[:, ::1] gradients = gradients_array
    cdef double[::1] along = np.empty(nv)  # d|r|/dq = (r / |r|)^T (J_b - J_a)
    cdef double offset[3]
    with nogil:
        for k in range(count):
            for pair in range(references.shape[0]):
                a, b = 2 * pair, 2 * pair + 1
                for r in range(3):
                    offset[r] = positions[k, b, r] - positions[k, a, r]
                distance = sqrt(offset[0] * offset[0] + offset[1] * offset[1] + offset[2] * offset[2])
                deviation = references[pair] - distance
                values[k] -= deviation * deviation
                for v in range(nv):
                    along[v] = 0.0
                    for r in range(3):
                        along[v] += offset[r] / distance * (jacobians[k, b, r, v] - jacobians[k, a, r, v])
                for j in range(nr):
                    rate = 0.0  # d|r|/dzeta_j
                    for v in range(nv):
                        rate += along[v] * tangents[k, v, j]
                    gradients[k, j] += 2.0 * deviation * rate
    return values_array, gradients_array
