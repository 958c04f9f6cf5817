"""The generic closed-chain kinematics against the paper's closed forms (eqs. 13-18).

For every 3PRRR variant and 100+ random reachable poses: the generic inverse kinematics
and J = A^-1 B agree with the closed forms to 1e-9, J agrees with finite differences of
the inverse kinematics, and the loop residual after inverse and forward kinematics is
below 1e-10 m.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bundled import VARIANTS, load_variant
from reference import prrr_closed_form as cf

POSES_PER_VARIANT = 120


def _joint_values(robot, q, prefix: str) -> np.ndarray:
    return np.array([q[robot.model.joints[robot.model.getJointId(f"{prefix}_{i}")].idx_q] for i in (1, 2, 3)])


def _angle_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a - b wrapped to (-pi, pi] [rad]."""
    return np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b))))


def _closed_form_mode(robot) -> np.ndarray:
    theta = _joint_values(robot, robot.q_home, "theta")
    beta = theta + _joint_values(robot, robot.q_home, "beta")
    return cf.working_mode(theta, beta)


def _full_zeta(variant: str, redundant: np.ndarray) -> np.ndarray:
    zeta = np.zeros(3)
    zeta[list(VARIANTS[variant])] = redundant
    return zeta


def _random_cases(variant: str, count: int, seed: int):
    """Poses and carriages that the closed forms say are reachable and non-singular."""
    robot = load_variant(variant)
    mode = _closed_form_mode(robot)
    generator = np.random.default_rng(seed)
    cases = []
    while len(cases) < count:
        pose = generator.uniform([-0.08, -0.08, -0.35], [0.08, 0.08, 0.35])
        redundant = generator.uniform(-0.12, 0.12, len(VARIANTS[variant]))
        zeta = _full_zeta(variant, redundant)
        if np.min(cf.discriminant(pose, zeta)) < 1e-4:
            continue
        theta, beta = cf.inverse_kinematics(pose, zeta, mode)
        a_matrix, b_matrix = cf.singularity_matrices(pose, zeta, theta, beta, VARIANTS[variant])
        if cf.inverse_condition_number(a_matrix) < 0.02 or np.min(np.abs(np.diag(b_matrix[:, :3]))) < 1e-3:
            continue
        cases.append((pose, redundant, theta, beta, a_matrix, b_matrix))
    return robot, cases


def _solve_along(robot, pose, redundant):
    """Generic IK, reached by continuation from home so that Newton stays in the home mode."""
    q = robot.q_home
    start_pose, start_redundant = robot.pose(q), robot.redundant(q)
    for fraction in (0.5, 1.0):
        q = robot.inverse_kinematics(start_pose + fraction * (pose - start_pose),
                                     start_redundant + fraction * (redundant - start_redundant), q_guess=q,
                                     mode=robot.home_mode)
    return q


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_inverse_kinematics_and_jacobian_match_closed_forms(variant):
    robot, cases = _random_cases(variant, POSES_PER_VARIANT, seed=hash(variant) % 2**32)
    for pose, redundant, theta, beta, a_matrix, b_matrix in cases:
        q = _solve_along(robot, pose, redundant)
        generic_theta = _joint_values(robot, q, "theta")
        generic_beta = generic_theta + _joint_values(robot, q, "beta")
        np.testing.assert_allclose(_angle_difference(generic_theta, theta), 0.0, atol=1e-9)
        np.testing.assert_allclose(_angle_difference(generic_beta, beta), 0.0, atol=1e-9)
        np.testing.assert_allclose(robot.jacobian(q), np.linalg.solve(a_matrix, b_matrix), atol=1e-9, rtol=1e-9)
        assert np.abs(robot.loop_residual(q)).max() < 1e-10


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_singularity_matrices_are_the_closed_forms_up_to_row_operations(variant):
    """A, B span the same row space as the paper's: same J and same singular-value ratios of A."""
    robot, cases = _random_cases(variant, 20, seed=7)
    for pose, redundant, _, _, a_closed, b_closed in cases:
        q = _solve_along(robot, pose, redundant)
        a_matrix, b_matrix = robot.singularity_matrices(q)
        transform = a_closed @ np.linalg.inv(a_matrix)  # maps generic rows to the paper's
        np.testing.assert_allclose(transform @ b_matrix, b_closed, atol=1e-9)
        np.testing.assert_allclose(np.abs(np.linalg.svd(transform, compute_uv=False)), cf.GEOMETRY.l3, rtol=1e-9)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_jacobian_matches_finite_differences(variant):
    robot, cases = _random_cases(variant, 10, seed=3)
    step = 1e-6
    for pose, redundant, *_ in cases:
        q = _solve_along(robot, pose, redundant)
        actuated = robot.actuated(q)
        columns = []
        for j in range(len(actuated)):
            offset = np.zeros(len(actuated))
            offset[j] = step
            plus = robot.pose(robot.forward_kinematics(actuated + offset, q_guess=q))
            minus = robot.pose(robot.forward_kinematics(actuated - offset, q_guess=q))
            columns.append((plus - minus) / (2 * step))
        np.testing.assert_allclose(robot.jacobian(q), np.column_stack(columns), atol=1e-7, rtol=1e-6)


@pytest.mark.parametrize("variant", list(VARIANTS))
@given(data=st.data())
def test_loop_residual_after_inverse_and_forward_kinematics(variant, data):
    robot = load_variant(variant)
    pose = np.array([data.draw(st.floats(-0.06, 0.06)), data.draw(st.floats(-0.06, 0.06)),
                     data.draw(st.floats(-0.3, 0.3))])
    redundant = np.array([data.draw(st.floats(-0.1, 0.1)) for _ in robot.redundant_names])
    zeta = _full_zeta(variant, redundant)
    if np.min(cf.discriminant(pose, zeta)) < 1e-4:
        return
    q = _solve_along(robot, pose, redundant)
    assert np.abs(robot.loop_residual(q)).max() < 1e-10
    np.testing.assert_allclose(robot.pose(q), pose, atol=1e-10)
    # forward kinematics from the actuated values, started away from the answer
    start = robot.q_home + 0.01 * np.sin(np.arange(robot.model.nq))
    closed = robot.forward_kinematics(robot.actuated(q), q_guess=start)
    assert np.abs(robot.loop_residual(closed)).max() < 1e-10
    np.testing.assert_allclose(robot.actuated(closed), robot.actuated(q), atol=1e-12)
    np.testing.assert_allclose(robot.pose(closed), pose, atol=1e-9)


def test_three_rrr_equals_three_prrr_with_carriages_at_zero():
    locked, free = load_variant("3RRR"), load_variant("3PRRR")
    pose = np.array([0.02, -0.01, 0.1])
    q_locked = locked.inverse_kinematics(pose)
    q_free = free.inverse_kinematics(pose, np.zeros(3))
    np.testing.assert_allclose(free.jacobian(q_free)[:, :3], locked.jacobian(q_locked), atol=1e-12)
