"""Idle freedoms: per family, a description with idle freedoms and the same mechanism without them
give the same actuated joints, task frame positions and Jacobians J along a trajectory, with the
idle joints continuous and the held ones held.

Families (tests/data/idle/):
- spatial: three arms whose rods meet at one point; S-S rods (each elbow a gimbal of three
  revolute joints x, z, y, so each rod spins about its axis: 3 idle freedoms) against U-S rods
  (elbows z, y: none);
- planar: the five-bar written as Gepetto writes it (a revolute joint at each distal tip, a 6D
  cut between the tip bodies: 1 idle freedom, Gepetto's robot.yaml) against a revolute cut.
"""

from __future__ import annotations

import io
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest

import redres
from redres.cli import _inspect_data, _print_inspect
from redres.exceptions import MobilityMismatch
from redres.model.description import parse_urdf
from redres.model.robot_model import RobotModel

DATA = Path(__file__).parent / "data" / "idle"
FAMILIES = {
    "three_leg": (DATA / "three_leg_ss.urdf", DATA / "three_leg_us.urdf", 0.03),
    "five_bar": (DATA / "five_bar_6d_cut", DATA / "five_bar_revolute_cut", 0.02),
}


@pytest.fixture(scope="module", params=sorted(FAMILIES))
def family(request):
    idle, plain, radius = FAMILIES[request.param]
    return request.param, redres.load(idle), redres.load(plain), radius


def _circle(robot: RobotModel, radius: float, samples: int = 121) -> np.ndarray:
    """Task poses on a circle in the first two task coordinates around home (and a rise in z if any) [m]."""
    home = robot.pose(robot.q_home)
    angle = np.linspace(0.0, 2 * np.pi, samples)
    poses = np.repeat(home[None], samples, axis=0)
    poses[:, 0] += radius * (np.cos(angle) - 1.0)
    poses[:, 1] += radius * np.sin(angle)
    if len(home) > 2:
        poses[:, 2] += 0.5 * radius * np.sin(2 * angle)
    return poses


def _held_q(robot: RobotModel) -> np.ndarray:
    """Configuration entries of the held joints (1-DOF here)."""
    return np.array([robot.model.joints[robot.model.getJointId(f.held)].idx_q for f in robot.idle_freedoms])


def test_idle_freedoms_are_found_and_reported(family) -> None:
    name, idle, plain, _ = family
    expected = {"three_leg": [("e1_x", "e1_z"), ("e2_x", "e2_z"), ("e3_x", "e3_z")],
                "five_bar": [("tip1", "tip2")]}[name]
    assert plain.idle_freedoms == [] and plain.mobility.idle == 0
    assert [f.joints for f in idle.idle_freedoms] == expected  # a rod's spin moves its x and z elbow joints
    assert idle.mobility.idle == len(expected)
    assert idle.mobility.mechanism == idle.mobility.actuators + idle.mobility.idle
    assert (idle.mobility.actuators, idle.mobility.end_effector) == (plain.mobility.actuators,
                                                                      plain.mobility.end_effector)
    for freedom in idle.idle_freedoms:  # each motion keeps the loops closed, the actuators and the task still
        assert freedom.held in freedom.joints and freedom.motion[freedom.held_v] == pytest.approx(1.0)
        state = idle.data.states(idle.q_home[None])
        assert np.abs(idle.constraint_jacobian(idle.q_home) @ freedom.motion).max() < 1e-9
        assert np.abs(freedom.motion[idle.actuated_v]).max() < 1e-12
        assert np.abs(idle.equations.task_terms(state)[1][0] @ freedom.motion).max() < 1e-9
    text = io.StringIO()
    with redirect_stdout(text):
        _print_inspect(_inspect_data(idle))
    assert f"{len(expected)} idle freedoms" in text.getvalue()
    for freedom in idle.idle_freedoms:
        assert f"moves {', '.join(freedom.joints)}; resolved by holding {freedom.held}" in text.getvalue()


def test_the_same_mechanism_along_a_trajectory(family) -> None:
    _, idle, plain, radius = family
    poses = _circle(plain, radius)
    none = np.zeros((len(poses), 0))
    q_idle, q_plain = idle.inverse_kinematics_path(poses, none), plain.inverse_kinematics_path(poses, none)
    np.testing.assert_allclose(idle.actuated(q_idle), plain.actuated(q_plain), rtol=0, atol=1e-9)
    np.testing.assert_allclose(idle.pose(q_idle), poses, rtol=0, atol=1e-9)
    position = lambda robot, q: robot.frame_positions(q, [robot.task_frame])[0][:, 0]  # noqa: E731
    np.testing.assert_allclose(position(idle, q_idle), position(plain, q_plain), rtol=0, atol=1e-9)
    np.testing.assert_allclose(idle.jacobian(q_idle), plain.jacobian(q_plain), rtol=0, atol=1e-9)
    assert np.abs(idle.loop_residual(q_idle)).max() < 1e-9
    held = _held_q(idle)
    np.testing.assert_array_equal(q_idle[:, held], np.broadcast_to(idle.q_home[held], (len(poses), len(held))))
    # the idle joints move continuously: no step larger than a few times the actuators' largest
    idle_q = np.array([idle.model.joints[idle.model.getJointId(n)].idx_q
                       for f in idle.idle_freedoms for n in f.joints])
    steps = np.abs(np.diff(q_idle, axis=0))
    assert steps[:, idle_q].max() < 5 * steps[:, idle.actuated_q].max() + 1e-9
    assert steps[:, idle_q].max() > 0.0 or len(idle.idle_freedoms) == 0


def test_inverse_kinematics_is_unique_given_the_held_joints(family) -> None:
    """From a start off the solution in every unheld idle joint, Newton ends at the same configuration."""
    _, idle, _, radius = family
    pose = _circle(idle, radius, samples=5)[1]
    rng = np.random.default_rng(3)
    reference = idle.inverse_kinematics(pose)
    for _ in range(3):
        guess = idle.q_home.copy()
        moving = [idle.model.joints[idle.model.getJointId(n)].idx_q
                  for f in idle.idle_freedoms for n in f.joints if n != f.held]
        guess[moving] += 0.1 * rng.standard_normal(len(moving))
        np.testing.assert_allclose(idle.inverse_kinematics(pose, q_guess=guess), reference, rtol=0, atol=1e-9)


def test_forward_kinematics_matches_the_plain_mechanism(family) -> None:
    _, idle, plain, radius = family
    poses = _circle(plain, radius, samples=13)
    q_plain = plain.inverse_kinematics_path(poses, np.zeros((len(poses), 0)))
    q = idle.q_home
    for k, actuated in enumerate(plain.actuated(q_plain)):
        q = idle.forward_kinematics(actuated, q_guess=q)  # each from the one before
        np.testing.assert_allclose(idle.pose(q), poses[k], rtol=0, atol=1e-9)
        np.testing.assert_array_equal(q[_held_q(idle)], idle.q_home[_held_q(idle)])


def test_unactuated_motion_that_moves_the_task_is_refused() -> None:
    """Without theta_3's transmission the free motion moves the task point: not an idle freedom."""
    path = DATA / "three_leg_us.urdf"
    text = path.read_text()
    start = text.index('<transmission name="theta_3_transmission">')
    text = text[:start] + text[text.index("</transmission>", start) + len("</transmission>"):]
    with pytest.raises(MobilityMismatch, match="do not determine the task"):
        RobotModel(parse_urdf(text, source=path))
