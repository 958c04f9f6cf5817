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
