"""The load-time analysis' numpy/Python algorithms against scipy's (QR with column pivoting,
null space, maximum bipartite matching, strongly connected components)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse
from scipy.sparse.csgraph import connected_components, maximum_bipartite_matching

from redres.model.structure import maximum_matching, null_space, pivoted_columns, strong_components


@pytest.mark.parametrize("seed", range(6))
def test_pivoted_columns_are_lapacks_on_generic_matrices(seed: int) -> None:
    rng = np.random.default_rng(seed)
    matrix = rng.standard_normal((rng.integers(3, 12), rng.integers(3, 12)))
    expected = scipy.linalg.qr(matrix, pivoting=True, mode="r")[1]
    np.testing.assert_array_equal(pivoted_columns(matrix)[:min(matrix.shape)], expected[:min(matrix.shape)])


def test_pivoted_columns_lead_with_an_independent_set_on_a_rank_deficient_matrix() -> None:
    rng = np.random.default_rng(7)
    matrix = rng.standard_normal((9, 4)) @ rng.standard_normal((4, 12))  # rank 4
    matrix[:, 3] = matrix[:, 0]  # a repeated column
    leading = pivoted_columns(matrix)[:4]
    assert np.linalg.matrix_rank(matrix[:, leading]) == 4


@pytest.mark.parametrize("shape", [(5, 8), (8, 5), (6, 6), (3, 3)])
def test_null_space_is_scipys(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(shape[0] * 10 + shape[1])
    matrix = rng.standard_normal((shape[0], 2)) @ rng.standard_normal((2, shape[1]))  # rank 2
    basis, expected = null_space(matrix), scipy.linalg.null_space(matrix)
    assert basis.shape == expected.shape
    np.testing.assert_allclose(matrix @ basis, 0.0, atol=1e-12)
    np.testing.assert_allclose(basis.T @ basis, np.eye(basis.shape[1]), atol=1e-12)
    np.testing.assert_allclose(basis @ basis.T, expected @ expected.T, atol=1e-12)  # the same subspace
    nearly = matrix + 1e-11 * rng.standard_normal(matrix.shape)  # rank 2 to a relative 1e-9
    assert null_space(nearly, rcond=1e-9).shape == scipy.linalg.null_space(nearly, rcond=1e-9).shape == basis.shape


@pytest.mark.parametrize("seed", range(20))
def test_matching_is_maximum_and_components_are_scipys(seed: int) -> None:
    rng = np.random.default_rng(seed)
    size = int(rng.integers(2, 14))
    pattern = rng.random((size, size)) < rng.uniform(0.1, 0.5)
    column_of = maximum_matching(pattern)
    matched = column_of >= 0
    assert pattern[np.flatnonzero(matched), column_of[matched]].all()  # edges of the pattern
    assert len(set(column_of[matched].tolist())) == matched.sum()  # each column once
    expected = maximum_bipartite_matching(scipy.sparse.csr_matrix(pattern), perm_type="column")
    assert matched.sum() == (expected >= 0).sum()
    graph = rng.random((size, size)) < rng.uniform(0.05, 0.4)
    count, labels = connected_components(scipy.sparse.csr_matrix(graph.astype(int)), directed=True,
                                         connection="strong")
    components = strong_components(graph)
    assert sorted(tuple(c.tolist()) for c in components) == sorted(
        tuple(np.flatnonzero(labels == label).tolist()) for label in range(count))
    assert [int(c[0]) for c in components] == sorted(int(c[0]) for c in components)
