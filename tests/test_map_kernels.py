"""The compiled tangent maps and redundancy derivatives: against their defining equations, A^-1 B
and central differences of the inverse kinematics; singular systems raise as numpy's inv does."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from redres.model import differential, map_kernels

from bundled import load_variant


@pytest.mark.parametrize("sparse", [False, True])
def test_tangent_maps_solve_their_defining_equations(sparse: bool) -> None:
    """Dense systems, and systems whose redundant columns have zeros (a carriage in its own leg's
    loop rows only), which the kernel's product skips."""
    rng = np.random.default_rng(5)
    count, rows, nv, m = 7, 6, 8, 2
    unknown_v, redundant_v = np.array([0, 2, 3, 4, 6, 7]), np.array([1, 5])
    systems = rng.standard_normal((count, rows, nv))
    if sparse:
        systems[:, [0, 2, 3, 5], 1] = 0.0
        systems[:, 1:, 5] = 0.0
    inverses, maps, regular = map_kernels.tangent_maps(systems, unknown_v, redundant_v, m)
    assert regular
    np.testing.assert_allclose(inverses, np.linalg.inv(systems[:, :, unknown_v]), rtol=1e-10, atol=1e-12)
    expected = np.zeros((count, rows, m + 2))
    expected[:, rows - m:, :m] = np.eye(m)  # C Phi = [0, 0; I, 0], task rows last
    np.testing.assert_allclose(systems @ maps, expected, atol=1e-12)
    np.testing.assert_array_equal(maps[:, redundant_v], np.broadcast_to(np.hstack([np.zeros((2, m)), np.eye(2)]),
                                                                         (count, 2, m + 2)))


def test_a_singular_system_is_reported() -> None:
    systems = np.random.default_rng(6).standard_normal((3, 4, 5))
    systems[1, :, 2] = 0.0  # an unknown column of zeros
    assert not map_kernels.tangent_maps(systems, np.array([0, 1, 2, 3]), np.array([4]), 1)[2]


@pytest.mark.parametrize("variant", ["PRRR+2RRR", "3PRRR"])
def test_jacobian_and_its_derivative_in_zeta(variant: str) -> None:
    """J against A^-1 B (another path through the model), dJ/dzeta_j against central
    differences of A^-1 B at the inverse kinematics of zeta +- h e_j (same pose)."""
    robot = load_variant(variant)
    nr = len(robot.redundant_names)
    pose, zeta = np.array([0.015, 0.01, -0.08]), np.linspace(0.04, -0.03, nr)
    q = robot.inverse_kinematics(pose, zeta, mode=robot.home_mode)
    maps = robot.redundancy_derivatives(q)
    jacobian, derivatives = maps.jacobian, maps.derivatives
    np.testing.assert_allclose(jacobian, robot.jacobian(q), rtol=1e-10, atol=1e-10)
    h = 1e-5
    for j in range(nr):
        step = h * np.eye(nr)[j]
        ahead = robot.jacobian(robot.inverse_kinematics(pose, zeta + step, q_guess=q))
        behind = robot.jacobian(robot.inverse_kinematics(pose, zeta - step, q_guess=q))
        central = (ahead - behind) / (2 * h)
        np.testing.assert_allclose(derivatives[j], central, atol=1e-6 * max(1.0, np.abs(central).max()))


def test_singular_maps_raise_like_numpy() -> None:
    """Where the inverse kinematics' system is singular (here: every Jacobian zeroed), the maps raise
    numpy's LinAlgError, which the gradient projection catches to find the singular step."""
    robot = load_variant("3PRRR")
    states = robot.data.states(robot.q_home[None])
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        differential.tangent_maps(robot, replace(states, jacobians=np.zeros_like(states.jacobians)))


def test_newton_steps_solve_each_system_and_mark_the_singular_ones() -> None:
    rng = np.random.default_rng(8)
    matrices, residuals = rng.standard_normal((6, 5, 5)), rng.standard_normal((6, 5))
    matrices[2, :, 1] = 0.0  # singular
    steps = map_kernels.newton_steps(matrices, residuals)
    regular = np.arange(6) != 2
    np.testing.assert_allclose(steps[regular], -np.linalg.solve(matrices[regular], residuals[regular][:, :, None])[:, :, 0],
                               rtol=1e-10, atol=1e-12)
    assert np.all(np.isinf(steps[2]))


def test_redundancy_derivatives_against_their_dense_formulas() -> None:
    """The kernel, which forms dC_j Phi from dC_j's nonzero rows only, against the dense products of
    its formulas in numpy, on random systems whose variations have zero rows and zero entries (as a
    leg's tangent leaves the other legs' loops unchanged) and on dense ones; curvatures for the first 3."""
    rng = np.random.default_rng(11)
    count, rows, nv, m = 5, 6, 8, 2
    unknown_v, redundant_v = np.array([0, 2, 3, 4, 6, 7]), np.array([1, 5])
    other_rows = np.array([2, 4])  # unknown_v[other_rows]: the non-redundant actuators' columns 3 and 6
    others, redundant = np.array([0, 1]), np.array([2, 3])
    systems = rng.standard_normal((count, rows, nv))
    inverses, maps, regular = map_kernels.tangent_maps(systems, unknown_v, redundant_v, m)
    assert regular
    variations = rng.standard_normal((count, 2, rows, nv))
    variations[:3, 0, [0, 3, 5]] = 0.0  # whole rows zero
    variations[:3, 1] *= rng.uniform(size=(3, rows, nv)) < 0.3  # scattered entries
    variations[:3, 1, -m:] = 0.0  # the task rows unchanged
    jacobian, derivatives, curvatures, regular = map_kernels.redundancy_derivatives(
        inverses, maps, np.ascontiguousarray(variations[:, :, :-m]), np.ascontiguousarray(variations[:, :, -m:]),
        unknown_v, other_rows, unknown_v[other_rows], others, redundant, 3)
    assert regular
    p_matrix, q_matrix = maps[:, unknown_v[other_rows], :m], maps[:, unknown_v[other_rows], m:]
    j_theta = np.linalg.inv(p_matrix)
    j_zeta = -j_theta @ q_matrix
    np.testing.assert_allclose(jacobian[:, :, others], j_theta, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(jacobian[:, :, redundant], j_zeta, rtol=1e-12, atol=1e-12)
    d_phi = -inverses[:, None] @ variations @ maps[:, None]  # (N, Nr, R, m + Nr): d Phi's unknown rows
    d_p, d_q = d_phi[:, :, other_rows, :m], d_phi[:, :, other_rows, m:]
    d_theta = -j_theta[:, None] @ d_p @ j_theta[:, None]
    d_zeta = -(d_theta @ q_matrix[:, None] + j_theta[:, None] @ d_q)
    np.testing.assert_allclose(derivatives[:, :, :, others], d_theta, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(derivatives[:, :, :, redundant], d_zeta, rtol=1e-10, atol=1e-12)
    expected = np.zeros((3, nv, 2, 2))
    expected[:, unknown_v] = np.transpose(d_phi[:3, :, :, m:], (0, 2, 3, 1))  # [k, r, i, j] = dPhi_j[r, m + i]
    expected = 0.5 * (expected + np.swapaxes(expected, 2, 3))
    np.testing.assert_allclose(curvatures, expected, rtol=1e-10, atol=1e-12)
