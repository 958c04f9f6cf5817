"""The working mode's blocks: a spherical (Gepetto SPHERICAL) joint in a block, and the per-leg
signs of a block that holds several legs coupled through a platform."""

from __future__ import annotations

import numpy as np

import redres
from redres.model.loading import bundled_robots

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


