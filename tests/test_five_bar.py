"""A Gepetto-format robot (URDF tree + robot.yaml sidecar): the bundled five-bar.

Checked against its own closed forms: two 2-link inverse kinematics, and
J = A^-1 B from d/dt |P - E_i|^2 = 0 (P effector, E_i elbows).
"""

from __future__ import annotations

import numpy as np
import pytest

import redres

BASES = np.array([[-0.05, 0.0], [0.05, 0.0]])
PROXIMAL, DISTAL = 0.15, 0.2


@pytest.fixture(scope="module")
def robot():
    return redres.load("five_bar")


def _joint(robot, q, name):
    return q[robot.model.joints[robot.model.getJointId(name)].idx_q]


def _cross(a, b) -> float:
    """z component of the planar cross product."""
    return float(a[0] * b[1] - a[1] * b[0])


def _u(angle):
    return np.array([np.cos(angle), np.sin(angle)])


def test_loads_with_the_mobility_of_a_five_bar(robot):
    assert robot.mobility.__dict__ == {"mechanism": 2, "end_effector": 2, "actuators": 2, "redundancy": 0, "idle": 0}
    assert robot.actuated_names == ["mot1", "mot2"]
    assert robot.structural_rank == 2  # a 3d cut in the plane: the z row vanishes
    assert len(robot.mode_blocks) == 2  # one per leg (the task pins leg 1, the loop leg 2)


@pytest.mark.parametrize("target", [[0.0, 0.25], [0.03, 0.22], [-0.04, 0.27], [0.02, 0.3]])
def test_inverse_kinematics_and_jacobian_against_closed_forms(robot, target):
    target = np.array(target)
    q = robot.inverse_kinematics(target)
    assert np.abs(robot.loop_residual(q)).max() < 1e-10
    np.testing.assert_allclose(robot.pose(q), target, atol=1e-12)
    rows, diagonal = [], []
    for leg, base in enumerate(BASES, start=1):
        motor = _joint(robot, q, f"mot{leg}")
        elbow = base + PROXIMAL * _u(motor)
        # the elbow is at the two-circle intersection: |E - base| = l_p, |P - E| = l_d
        assert np.linalg.norm(target - elbow) == pytest.approx(DISTAL, abs=1e-12)
        # and on the home side of the base-to-target line (the working mode)
        home_elbow = base + PROXIMAL * _u(_joint(robot, robot.q_home, f"mot{leg}"))
        side = _cross(target - base, elbow - base)
        home_side = _cross(robot.pose(robot.q_home) - base, home_elbow - base)
        assert np.sign(side) == np.sign(home_side)
        rows.append(target - elbow)
        diagonal.append((target - elbow) @ (PROXIMAL * _u(motor + np.pi / 2)))
    jacobian = np.linalg.solve(np.array(rows), np.diag(diagonal))
    np.testing.assert_allclose(robot.jacobian(q), jacobian, atol=1e-10)


def test_forward_kinematics_round_trip(robot):
    q = robot.inverse_kinematics([0.01, 0.24])
    closed = robot.forward_kinematics(robot.actuated(q), q_guess=robot.q_home)
    np.testing.assert_allclose(robot.pose(closed), [0.01, 0.24], atol=1e-10)
