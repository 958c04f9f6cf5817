"""The working mode's blocks: a spherical (Gepetto SPHERICAL) joint in a block, and the per-leg
signs of a block that holds several legs coupled through a platform."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import redres
from redres import cli
from redres.exceptions import WorkingModeChanged
from redres.model.loading import bundled_robots
from tests.reference import delta_closed_form as closed_form

FIVE_BAR_POSE = np.array([0.01, 0.24])
"""A pose of the five-bar's effector [m], near its home (0, 0.25)."""


def _five_bar_spherical_elbow(folder):
    """The bundled five-bar as a Gepetto robot folder with elbow1 SPHERICAL; returns its URDF path."""
    folder.mkdir()
    (folder / "robot.urdf").write_text(bundled_robots()["five_bar"].read_text())
    (folder / "robot.yaml").write_text(
        "closed_loop: [['closedloop_A', 'closedloop_B']]\ntype: ['3D']\nname_mot: ['mot1', 'mot2']\n"
        "joint_name: [elbow1]\njoint_type: [SPHERICAL]\ntask_frame: effector\ntask_coordinates: [x, y]\n"
        "home: {mot1: 2.274135, mot2: 0.867457, elbow2: 1.529118}\n")
    return folder / "robot.urdf"


def test_mode_blocks_with_a_spherical_elbow(tmp_path):
    """A spherical joint's three velocity columns are one joint of its block (this was an IndexError:
    velocity columns were read as joint indices); the robot then solves as the bundled five-bar."""
    robot = redres.load(_five_bar_spherical_elbow(tmp_path / "s"))
    reference = redres.load("five_bar")
    assert robot.model.joints[robot.model.getJointId("elbow1")].shortname() == "JointModelSpherical"
    assert [block.joints for block in robot.mode_blocks] == [("mot1", "elbow1"), ("mot2", "elbow2")]
    assert [f.joints for f in robot.idle_freedoms] == [("elbow1",)]  # the distal rod's spin
    q = robot.inverse_kinematics(FIVE_BAR_POSE)
    np.testing.assert_allclose(robot.actuated(q), reference.actuated(reference.inverse_kinematics(FIVE_BAR_POSE)),
                               rtol=0, atol=1e-9)
    assert len(robot.working_mode(q)) == 2
    assert robot.working_mode(q) == robot.home_mode




DELTA = Path(__file__).parent / "data" / "delta" / "delta.urdf.xacro"
SPHERICAL = DELTA.parent / "spherical"
POSE = np.array([0.03, -0.02, -0.43])
"""A platform centre of the Delta [m], near its home (0, 0, -0.40)."""


@pytest.fixture(scope="module", params=["floating", "leg"])
def delta(request):
    return redres.load(DELTA, trust_xacro=True, variant="3RUU", platform=request.param)


def _delta_configuration(robot, pose: np.ndarray, elbows: tuple[int, int, int]) -> np.ndarray:
    """The closed-form configuration with each leg's elbow outside (-1, home) or inside (+1)."""
    joints = closed_form.inverse_kinematics(pose, 0.0, elbow=np.array(elbows))
    q = robot.q_home.copy()
    values = {f"theta_{i + 1}": joints["theta"][i] for i in range(3)}
    for i in range(3):
        values.update({f"e{i + 1}_u": joints["e_u"][i], f"e{i + 1}_w": joints["e_w"][i],
                       f"p{i + 1}_w": joints["p_w"][i]})
    if robot.model.existJointName("platform_free"):  # translation from its origin at home, no turn
        start = robot.model.joints[robot.model.getJointId("platform_free")].idx_q
        q[start:start + 7] = np.concatenate([pose - [0.0, 0.0, -closed_form.Z0], [0.0, 0.0, 0.0, 1.0]])
    else:
        values["p1_u"] = joints["p_u"][0]
    for name, value in values.items():
        q[robot.model.joints[robot.model.getJointId(name)].idx_q] = value
    assert np.abs(robot.loop_residual(q)).max() < 1e-12 and np.allclose(robot.pose(q), pose, atol=1e-12)
    return q


def _changed(robot, q: np.ndarray) -> list[str | None]:
    """The cuts of the leg blocks (None for a diagonal block) whose sign at ``q`` is not the home's."""
    return [b.cut for b, s, h in zip(robot.mode_blocks, robot.working_mode(q), robot.home_mode) if s != h]


def test_a_leg_in_the_other_branch_is_refused_naming_it(delta):
    flipped = _delta_configuration(delta, POSE, (-1, +1, -1))
    assert "cut_2" in _changed(delta, flipped) and "cut_3" not in _changed(delta, flipped)
    with pytest.raises(WorkingModeChanged, match=r"the leg at cut 'cut_2' \(joints theta_2, e2_u, e2_w\)"):
        delta.inverse_kinematics(POSE, q_guess=flipped, mode=delta.home_mode)
    # from home the inverse kinematics gives the elbow-outside branch of every leg
    np.testing.assert_allclose(delta.inverse_kinematics(POSE), _delta_configuration(delta, POSE, (-1, -1, -1)),
                               rtol=0, atol=1e-9)


def _spherical_configuration(robot, pose: np.ndarray, elbows: tuple[int, int, int]) -> np.ndarray:
    """The spherical Delta's closed-form configuration, each leg's elbow outside (-1) or inside (+1):
    both rods of leg i turned by R_y(e_u - e_u(home)) R_z(e_w) from their home direction."""
    joints = closed_form.inverse_kinematics(pose, 0.0, elbow=np.array(elbows))
    home_e_u = closed_form.inverse_kinematics(np.array([0.0, 0.0, -closed_form.Z0]))["e_u"][0]
    model, q = robot.model, robot.q_home.copy()
    start = model.joints[model.getJointId("platform_free")].idx_q
    q[start:start + 7] = np.concatenate([pose - [0.0, 0.0, -closed_form.Z0], [0.0, 0.0, 0.0, 1.0]])
    for i in range(3):
        q[model.joints[model.getJointId(f"theta_{i + 1}")].idx_q] = joints["theta"][i]
        turn = pin.rpy.rpyToMatrix(0.0, joints["e_u"][i] - home_e_u, 0.0) @ pin.rpy.rpyToMatrix(0.0, 0.0,
                                                                                              joints["e_w"][i])
        for side in "ab":
            start = model.joints[model.getJointId(f"s{i + 1}{side}")].idx_q
            q[start:start + 4] = pin.Quaternion(turn).coeffs()
    assert np.abs(robot.loop_residual(q)).max() < 1e-11 and np.allclose(robot.pose(q), pose, atol=1e-11)
    return q


def test_two_legs_flipped_keep_the_block_sign_and_are_refused():
    """The issue's case, on the Delta with S-S rods (one block couples the three legs and the
    platform): with two legs in the other branch that block's determinant keeps its sign, which
    one sign per block accepted; the rods' point blocks refuse it, naming the legs."""
    robot = redres.load(SPHERICAL)
    flipped = _spherical_configuration(robot, POSE, (-1, +1, +1))
    rods = [f"rod_{i}{side}_tip-platform_{i}{side}" for i in (2, 3) for side in "ab"]
    assert _changed(robot, flipped) == rods  # and no diagonal block (None)
    with pytest.raises(WorkingModeChanged, match="the leg at cut 'rod_2a_tip-platform_2a' \\(joints theta_2, s2a\\)"
                       ".*cut 'rod_3b_tip-platform_3b'"):
        robot.inverse_kinematics(POSE, q_guess=flipped, mode=robot.home_mode)
    np.testing.assert_allclose(robot.actuated(robot.inverse_kinematics(POSE)),
                               closed_form.inverse_kinematics(POSE)["theta"], rtol=0, atol=1e-9)


def test_a_path_keeps_every_leg_in_its_branch(delta):
    """Steps warm-started in another branch are solved again from the step before (the right branch);
    a path that starts in another branch is refused, naming the leg and the time."""
    times = np.linspace(0.0, 1.2, 61)
    poses = POSE + np.column_stack([0.04 * np.sin(times), 0.03 * (1 - np.cos(times)), 0.02 * times])
    none = np.zeros((len(poses), 0))
    right = np.array([_delta_configuration(delta, pose, (-1, -1, -1)) for pose in poses])
    guesses = right.copy()
    guesses[20:40] = [_delta_configuration(delta, pose, (-1, -1, +1)) for pose in poses[20:40]]
    np.testing.assert_allclose(delta.inverse_kinematics_path(poses, none, q_guess=guesses, times=times), right,
                               rtol=0, atol=1e-9)
    with pytest.raises(WorkingModeChanged, match=r"t = 0\.0000 s: .*the leg at cut 'cut_3'"):
        delta.inverse_kinematics_path(poses, none, q_start=guesses[20], times=times)


def test_inspect_names_the_legs_blocks(capsys):
    assert cli.main(["inspect", str(DELTA), "--trust-xacro"]) == 0  # revolute only: leg 1 carries the platform
    text = capsys.readouterr().out
    for i in (2, 3):
        assert f"leg at cut_{i}: [theta_{i} e{i}_u e{i}_w]=+1" in text
    assert "leg at cut_1" not in text


@pytest.mark.parametrize("name, variant", [("3prrr", "3PRRR"), ("hexapod", "6-PUPS"), ("five_bar", None)])
def test_legs_that_are_blocks_of_their_own_get_no_point_block(name, variant):
    """Where every leg is a diagonal block already (the bundled robots), the mode is as before:
    one sign per block, no leg block added."""
    robot = redres.load(name, **({"variant": variant} if variant else {}))
    assert robot.mode_blocks and all(block.cut is None for block in robot.mode_blocks)
    assert len(robot.home_mode) == len(robot.mode_blocks)
    if name == "3prrr":
        assert [block.joints for block in robot.mode_blocks] == [(f"theta_{i}", f"beta_{i}") for i in (1, 2, 3)]


def test_each_legs_sign_is_its_elbow_side(delta):
    """At random poses and every choice of elbows (closed form), each leg's point-block sign is its
    home sign exactly when that leg's elbow is outside, as at home, whatever the other legs do."""
    rng = np.random.default_rng(5)
    legs = {block.cut: k for k, block in enumerate(delta.mode_blocks) if block.cut}
    for pose in np.array([0.0, 0.0, -0.42]) + rng.uniform(-1, 1, (4, 3)) * np.array([0.06, 0.06, 0.03]):
        for elbows in itertools.product((-1, 1), repeat=3):
            mode = delta.working_mode(_delta_configuration(delta, pose, elbows))
            for cut, k in legs.items():
                assert (mode[k] == delta.home_mode[k]) == (elbows[int(cut[-1]) - 1] == -1)
