"""The compiled banded Cholesky against LAPACK's dpbtrf/dpbtrs and a dense solve."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import lapack

from redres.smoothing import band_kernels


def _dense(band: np.ndarray) -> np.ndarray:
    """The symmetric matrix of an upper band (kd + 1, n)."""
    kd, n = band.shape[0] - 1, band.shape[1]
    matrix = np.zeros((n, n))
    for j in range(n):
        for i in range(max(0, j - kd), j + 1):
            matrix[i, j] = matrix[j, i] = band[kd + i - j, j]
    return matrix


def _random_spd_band(rng: np.random.Generator, kd: int, n: int) -> np.ndarray:
    """The upper band of B^T B + I for a random upper-banded B (kd + 1, n)."""
    b = np.triu(np.tril(rng.standard_normal((n, n)), kd))
    matrix = b.T @ b + np.eye(n)
    band = np.zeros((kd + 1, n))
    for j in range(n):
        for i in range(max(0, j - kd), j + 1):
            band[kd + i - j, j] = matrix[i, j]
    return band


@pytest.mark.parametrize("kd, n", [(0, 5), (1, 7), (3, 40), (3, 2), (5, 33)])
def test_matches_lapack_and_a_dense_solve(kd: int, n: int) -> None:
    rng = np.random.default_rng(kd * 100 + n)
    band = _random_spd_band(rng, kd, n)
    rhs = rng.standard_normal(n)
    factor, info = band_kernels.cholesky(band)
    expected, expected_info = lapack.dpbtrf(band)
    assert info == expected_info == 0
    np.testing.assert_allclose(factor, expected, rtol=1e-12, atol=1e-12)
    x = band_kernels.solve(factor, rhs)
    np.testing.assert_allclose(x, np.linalg.solve(_dense(band), rhs), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(x, lapack.dpbtrs(expected, rhs)[0], rtol=1e-10, atol=1e-12)


def test_reports_the_first_minor_that_is_not_positive_definite() -> None:
    rng = np.random.default_rng(3)
    band = _random_spd_band(rng, 3, 30)
    band[3, 17] = -50.0  # the leading minor of order 18 is indefinite
    _, info = band_kernels.cholesky(band)
    assert info == lapack.dpbtrf(band)[1] == 18
    band[3, 17] = np.nan
    assert band_kernels.cholesky(band)[1] == 18


def _general_band(matrix: np.ndarray, kl: int, ku: int) -> np.ndarray:
    """LAPACK dgbsv's layout of a band matrix: (2 kl + ku + 1, n), the first kl rows left zero."""
    n = matrix.shape[0]
    band = np.zeros((2 * kl + ku + 1, n))
    for j in range(n):
        for i in range(max(0, j - ku), min(n, j + kl + 1)):
            band[kl + ku + i - j, j] = matrix[i, j]
    return band


@pytest.mark.parametrize("kl, ku, n", [(2, 1, 20), (6, 2, 30), (1, 1, 5), (3, 0, 10), (0, 2, 8), (4, 4, 1), (4, 4, 60)])
def test_general_band_lu_matches_lapack_and_a_dense_solve(kl: int, ku: int, n: int) -> None:
    rng = np.random.default_rng(kl * 100 + ku * 10 + n)
    matrix = np.triu(np.tril(rng.standard_normal((n, n)), ku), -kl)  # pivoting happens: no dominant diagonal
    band, rhs = _general_band(matrix, kl, ku), rng.standard_normal(n)
    band[:kl] = rng.standard_normal((kl, n))  # room for the fill-in: not read
    factors, pivots, info = band_kernels.lu_factor(band, kl, ku)
    expected, expected_pivots, expected_info = lapack.dgbtrf(band.copy(), kl, ku)
    assert info == expected_info == 0
    np.testing.assert_array_equal(pivots, expected_pivots)
    row, column = np.indices(band.shape)
    inside = (0 <= column + row - kl - ku) & (column + row - kl - ku < n)  # places of matrix entries
    np.testing.assert_allclose(factors[inside], expected[inside], rtol=1e-12, atol=1e-13)
    x = band_kernels.lu_solve(factors, pivots, kl, ku, rhs)
    np.testing.assert_allclose(x, np.linalg.solve(matrix, rhs), rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(x, lapack.dgbtrs(expected, kl, ku, rhs, expected_pivots)[0], rtol=1e-12, atol=1e-13)


def test_general_band_lu_reports_a_zero_pivot_as_lapack() -> None:
    matrix = np.diag([1.0, 2.0, 0.0, 3.0]) + np.diag([1.0, 0.0, 0.0], 1)
    band = _general_band(matrix, 1, 1)
    assert band_kernels.lu_factor(band, 1, 1)[2] == lapack.dgbtrf(band.copy(), 1, 1)[2] == 3
