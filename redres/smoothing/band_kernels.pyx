# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""Banded Cholesky factorisation and solves for narrow bands, compiled.

LAPACK's ``dpbtrf``/``dpbtrs`` make BLAS calls per column, which for a bandwidth of 3 cost
more than the arithmetic (0.2-0.4 ms at n = 3000 here, against 0.1 ms); these loops do the same
factorisation A = U^T U without them. Storage is LAPACK's upper band form:
``band[kd + i - j, j] = A[i, j]`` for ``max(0, j - kd) <= i <= j``. Built with the package (Cython).
"""

import numpy as np

from libc.math cimport fabs, sqrt


def cholesky(const double[:, :] band):
    """U with A = U^T U, in the same band form, and LAPACK's ``info``: 0, or the order k >= 1 of
    the first leading minor that is not positive definite (U is then incomplete)."""
    cdef Py_ssize_t kd = band.shape[0] - 1, n = band.shape[1], i, j, k, first
    cdef double value, pivot
    cdef int info = 0
    result = np.array(band, dtype=float, order="C")
    cdef double[:, ::1] factor = result
    with nogil:
        for j in range(n):
            first = max(0, j - kd)
            for i in range(first, j):  # U[i, j] = (A[i, j] - sum_k U[k, i] U[k, j]) / U[i, i]
                value = factor[kd + i - j, j]
                for k in range(max(first, i - kd), i):
                    value -= factor[kd + k - i, i] * factor[kd + k - j, j]
                factor[kd + i - j, j] = value / factor[kd, i]
            pivot = factor[kd, j]
            for k in range(first, j):
                pivot -= factor[kd + k - j, j] * factor[kd + k - j, j]
            if not pivot > 0.0:  # also NaN
                info = j + 1
                break
            factor[kd, j] = sqrt(pivot)
    return result, info


def solve(const double[:, :] factor, const double[:] rhs):
    """x with U^T U x = rhs for the ``factor`` U of :func:`cholesky`, rhs of shape (n,)."""
    cdef Py_ssize_t kd = factor.shape[0] - 1, n = factor.shape[1], i, j, k
    cdef double value
    result = np.array(rhs, dtype=float, order="C")
    cdef double[::1] x = result
    cdef double[::1] reciprocal = np.empty(n)  # off the recurrences' critical path
    with nogil:
        for j in range(n):
            reciprocal[j] = 1.0 / factor[kd, j]
        for j in range(n):  # U^T y = rhs
            value = x[j]
            for k in range(max(0, j - kd), j):
                value -= factor[kd + k - j, j] * x[k]
            x[j] = value * reciprocal[j]
        for j in range(n - 1, -1, -1):  # U x = y
            value = x[j]
            for i in range(j + 1, min(n, j + kd + 1)):
                value -= factor[kd + j - i, i] * x[i]
            x[j] = value * reciprocal[j]
    return result



def lu_factor(const double[:, :] band, Py_ssize_t kl, Py_ssize_t ku):
    """LU with partial pivoting of a general band matrix A with ``kl`` sub- and ``ku``
    superdiagonals (LAPACK's ``dgbtrf``, whose layout ``band`` has: (2 kl + ku + 1, n),
    ``band[kl + ku + i - j, j] = A[i, j]``, its first kl rows room for the fill-in, not read).

    Returns:
        The factors in the same layout, the pivot rows (n,) and ``info``: 0, or the order
        k >= 1 of the first zero pivot (the factors then cannot solve).
    """
    cdef Py_ssize_t n = band.shape[1], kv = kl + ku, i, j, c, p, km, last = 0
    cdef double best, scale, factor, swap
    cdef int info = 0
    factors = np.array(band, dtype=float, order="C")
    pivot_rows = np.empty(n, dtype=np.intp)
    cdef double[:, ::1] a = factors  # A[i, c] is a[kv + i - c, c]
    cdef Py_ssize_t[::1] pivots = pivot_rows
    with nogil:
        for i in range(kl):
            for c in range(n):
                a[i, c] = 0.0
        for j in range(n):
            km = min(kl, n - 1 - j)
            p, best = j, fabs(a[kv, j])
            for i in range(j + 1, j + km + 1):
                if fabs(a[kv + i - j, j]) > best:
                    p, best = i, fabs(a[kv + i - j, j])
            pivots[j] = p
            if a[kv + p - j, j] == 0.0:
                if info == 0:
                    info = j + 1
                continue
            last = max(last, min(j + ku + p - j, n - 1))
            if p != j:
                for c in range(j, last + 1):
                    swap = a[kv + p - c, c]
                    a[kv + p - c, c] = a[kv + j - c, c]
                    a[kv + j - c, c] = swap
            scale = 1.0 / a[kv, j]
            for i in range(j + 1, j + km + 1):
                a[kv + i - j, j] *= scale
            for c in range(j + 1, last + 1):
                factor = a[kv + j - c, c]
                if factor != 0.0:
                    for i in range(j + 1, j + km + 1):
                        a[kv + i - c, c] -= a[kv + i - j, j] * factor
    return factors, pivot_rows, info


def lu_solve(const double[:, :] factors, const Py_ssize_t[:] pivots, Py_ssize_t kl, Py_ssize_t ku,
             const double[:] rhs):
    """x with A x = rhs from the factors and pivots of :func:`lu_factor` (LAPACK's ``dgbtrs``)."""
    cdef Py_ssize_t n = factors.shape[1], kv = kl + ku, i, j, p
    cdef double swap
    result = np.array(rhs, dtype=float, order="C")
    cdef double[::1] x = result
    with nogil:
        for j in range(n - 1):  # L y = P rhs
            p = pivots[j]
            if p != j:
                swap = x[p]
                x[p] = x[j]
                x[j] = swap
            for i in range(j + 1, min(n, j + kl + 1)):
                x[i] -= factors[kv + i - j, j] * x[j]
        for j in range(n - 1, -1, -1):  # U x = y
            x[j] /= factors[kv, j]
            for i in range(max(0, j - kv), j):
                x[i] -= factors[kv + i - j, j] * x[j]
    return result
