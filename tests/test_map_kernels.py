"""The compiled tangent maps and redundancy derivatives: against their defining equations, A^-1 B
and central differences of the inverse kinematics; singular systems raise as numpy's inv does."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from redres.model import differential, map_kernels

from bundled import load_variant


def test_tangent_maps_solve_their_defining_equations() -> None:
    rng = np.random.default_rng(5)
    count, rows, nv, m = 7, 6, 8, 2
    unknown_v, redundant_v = np.array([0, 2, 3, 4, 6, 7]), np.array([1, 5])
    systems = rng.standard_normal((count, rows, nv))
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
