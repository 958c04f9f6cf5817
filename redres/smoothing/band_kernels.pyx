# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""Banded Cholesky factorisation and solves for narrow bands, compiled.

LAPACK's ``dpbtrf``/``dpbtrs`` make BLAS calls per column, which for a bandwidth of 3 cost
more than the arithmetic (0.2-0.4 ms at n = 3000 here, against 0.1 ms); these loops do the same
factorisation A = U^T U without them. Storage is LAPACK's upper band form:
``band[kd + i - j, j] = A[i, j]`` for ``max(0, j - kd) <= i <= j``. Built with the package (Cython).
"""

import numpy as np

from libc.math cimport sqrt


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
