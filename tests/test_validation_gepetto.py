"""Descriptions in the format of Gepetto's example-parallel-robots (robot.urdf + robot.yaml): their
keys as their loader reads them (type in any case, joint_name / joint_type substitutions), the
task frame given on the command line, and the mobility of what is loaded. The descriptions are
our own (the bundled five-bar, edited), written in their format."""

from __future__ import annotations

import shutil

import numpy as np
import pinocchio as pin
import pytest

import redres
from redres import cli
from redres.exceptions import DescriptionError, MobilityMismatch
from redres.model.joint_substitution import substitute_joints
from redres.model.loading import bundled_robots

POSE = np.array([0.01, 0.24])
"""A pose of the five-bar's effector [m], near its home (0, 0.25)."""

YAML_TASK = "task_frame: effector\ntask_coordinates: [x, y]\n"
HOME = "home: {mot1: 2.274135, elbow1: -1.529118, mot2: 0.867457, elbow2: 1.529118}\n"


def gepetto_five_bar(folder, loop_type: str = "3D", joint_name: str = "", joint_type: str = "",
                     task: str = YAML_TASK, home: str = HOME, urdf_edit=None):
    """The bundled five-bar written as a Gepetto robot folder; returns its URDF path."""
    folder.mkdir()
    urdf = bundled_robots()["five_bar"].read_text()
    (folder / "robot.urdf").write_text(urdf_edit(urdf) if urdf_edit else urdf)
    text = (f"closed_loop: [['closedloop_A', 'closedloop_B']]\ntype: ['{loop_type}']\nname_mot: ['mot1', 'mot2']\n"
            + (f"joint_name: [{joint_name}]\njoint_type: [{joint_type}]\n" if joint_name else "") + task + home)
    (folder / "robot.yaml").write_text(text)
    return folder / "robot.urdf"


@pytest.fixture(scope="module")
def reference():
    return redres.load("five_bar")


def _with_slack_joint(urdf: str) -> str:
    """Leg 1 with a revolute joint half-way along its distal rod (a freedom too many)."""
    slack = ('<joint name="slack" type="revolute"><parent link="link1b"/><child link="link1c"/>'
             '<origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>'
             '<limit lower="-6.3" upper="6.3" effort="0" velocity="10"/></joint><link name="link1c"/>')
    for child in ("effector", "closedloop_A"):
        old = f'<parent link="link1b"/>\n    <child link="{child}"/>\n    <origin xyz="0.2 0 0"'
        assert old in urdf
        urdf = urdf.replace(old, f'<parent link="link1c"/>\n    <child link="{child}"/>\n    <origin xyz="0.1 0 0"')
    return urdf.replace("</robot>", slack + "</robot>")


@pytest.mark.parametrize("loop_type", ["3d", "3D"])
def test_loop_type_in_any_case(tmp_path, reference, loop_type):
    robot = redres.load(gepetto_five_bar(tmp_path / "r", loop_type))
    assert robot.loops[0].type == "spherical" and robot.mobility.mechanism == 2
    np.testing.assert_allclose(robot.actuated(robot.inverse_kinematics(POSE)),
                               reference.actuated(reference.inverse_kinematics(POSE)), atol=1e-9)


def test_fixed_substitution_freezes_the_joint(tmp_path, reference):
    """The slack joint makes 3 freedoms for 2 actuators (refused); frozen (FIXED), the five-bar is back."""
    with pytest.raises(DescriptionError):
        redres.load(gepetto_five_bar(tmp_path / "slack", urdf_edit=_with_slack_joint))
    robot = redres.load(gepetto_five_bar(tmp_path / "fixed", joint_name="slack", joint_type="FIXED",
                                         urdf_edit=_with_slack_joint))
    assert "slack" not in robot.joint_names and robot.mobility.mechanism == 2
    np.testing.assert_allclose(robot.actuated(robot.inverse_kinematics(POSE)),
                               reference.actuated(reference.inverse_kinematics(POSE)), atol=1e-9)


def test_ujoint_substitution(tmp_path, reference):
    """elbow1 as UJOINT_ZY: about z as before, then about the link's y, which tilts leg 1 out of the
    plane that leg 2 holds the effector in: still 2 freedoms; elbow1_Y stays 0, elbow1_Z is elbow1."""
    home = HOME.replace("elbow1:", "elbow1_Z:")
    robot = redres.load(gepetto_five_bar(tmp_path / "u", joint_name="elbow1", joint_type="UJOINT_ZY", home=home))
    kinds = {name: robot.model.joints[robot.model.getJointId(name)].shortname() for name in robot.joint_names}
    assert kinds["elbow1_Z"] == "JointModelRZ" and kinds["elbow1_Y"] == "JointModelRY" and "elbow1" not in kinds
    assert robot.mobility.mechanism == 2
    q = robot.inverse_kinematics(POSE)
    q_reference = reference.inverse_kinematics(POSE)
    np.testing.assert_allclose(robot.actuated(q), reference.actuated(q_reference), atol=1e-9)
    value = {name: q[robot.model.joints[robot.model.getJointId(name)].idx_q] for name in ("elbow1_Z", "elbow1_Y")}
    elbow1 = q_reference[reference.model.joints[reference.model.getJointId("elbow1")].idx_q]
    assert abs(value["elbow1_Y"]) < 1e-9 and value["elbow1_Z"] == pytest.approx(elbow1, abs=1e-9)


def test_spherical_substitution_on_the_command_line(tmp_path, capsys):
    """elbow1 SPHERICAL with a point cut at the effector: the distal rod spins freely about itself
    (an idle freedom). Whatever the model makes of it, the command line says one line, no trace."""
    home = "home: {mot1: 2.274135, mot2: 0.867457, elbow2: 1.529118}\n"
    path = gepetto_five_bar(tmp_path / "s", joint_name="elbow1", joint_type="SPHERICAL", home=home)
    status = cli.main(["inspect", str(path)])
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    if status:
        assert captured.err.count("\n") == 1 and captured.err.startswith("redres: error: ")
    else:
        assert "elbow1" in captured.out


def test_substituted_trees_against_pinocchio():
    """Placements of every frame kept, at zero and at random joint values, against a tree built by
    hand with Pinocchio (a spherical joint: same frames as the composition of its rotation)."""
    urdf = bundled_robots()["five_bar"].read_text()
    model = pin.buildModelFromXML(urdf)
    substituted = substitute_joints(model, {"elbow1": "UJOINT_ZY", "elbow2": "SPHERICAL"})
    assert substituted.nq == model.nq + 1 + 3  # one joint more, a quaternion for an angle
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = pin.randomConfiguration(model, -np.pi * np.ones(model.nq), np.pi * np.ones(model.nq))
        elbow1 = q[model.joints[model.getJointId("elbow1")].idx_q]
        elbow2 = q[model.joints[model.getJointId("elbow2")].idx_q]
        tilt = rng.uniform(-1, 1)
        s = pin.neutral(substituted)
        for name in ("mot1", "mot2"):
            s[substituted.joints[substituted.getJointId(name)].idx_q] = q[model.joints[model.getJointId(name)].idx_q]
        s[substituted.joints[substituted.getJointId("elbow1_Z")].idx_q] = elbow1
        s[substituted.joints[substituted.getJointId("elbow1_Y")].idx_q] = tilt
        quaternion = pin.Quaternion(pin.rpy.rpyToMatrix(0.0, 0.0, elbow2))
        s[substituted.joints[substituted.getJointId("elbow2")].idx_q:][:4] = quaternion.coeffs()
        data, sdata = model.createData(), substituted.createData()
        pin.framesForwardKinematics(model, data, q)
        pin.framesForwardKinematics(substituted, sdata, s)
        for frame in ("closedloop_B", "link2b", "link1"):
            a = data.oMf[model.getFrameId(frame)]
            b = sdata.oMf[substituted.getFrameId(frame)]
            np.testing.assert_allclose(b.homogeneous, a.homogeneous, atol=1e-12)
        # leg 1's end: the elbow's placement, then Rz(elbow1) Ry(tilt), then 0.2 m along x
        elbow = data.oMi[model.getJointId("mot1")] * model.jointPlacements[model.getJointId("elbow1")]
        rotation = elbow.rotation @ pin.rpy.rpyToMatrix(0.0, 0.0, elbow1) @ pin.rpy.rpyToMatrix(0.0, tilt, 0.0)
        expected = elbow.translation + rotation @ np.array([0.2, 0.0, 0.0])
        np.testing.assert_allclose(sdata.oMf[substituted.getFrameId("closedloop_A")].translation, expected,
                                   atol=1e-12)


@pytest.mark.parametrize("joint_name, joint_type, message", [
    ("elbow1", "HINGE", "'HINGE' for joint 'elbow1': expected one of SPHERICAL, FIXED"),
    ("elbow1, elbow2", "SPHERICAL", "'joint_type' has 1 entries but 'joint_name' has 2"),
])
def test_bad_substitutions(tmp_path, joint_name, joint_type, message):
    with pytest.raises(DescriptionError, match=message):
        redres.load(gepetto_five_bar(tmp_path / "r", joint_name=joint_name, joint_type=joint_type))


def test_a_substitution_of_no_joint_is_said_and_passed_over(tmp_path, reference):
    """As Gepetto's loader does (one of their robots names such a joint), but with a warning."""
    path = gepetto_five_bar(tmp_path / "r", joint_name="elbow9", joint_type="SPHERICAL")
    with pytest.warns(UserWarning, match=r"joint_name \['elbow9'\] name no joint of the URDF: not substituted"):
        robot = redres.load(path)
    assert robot.model.nq == reference.model.nq


def test_task_frame_from_the_command_line_and_the_api(tmp_path, capsys, reference):
    """Gepetto's files name no task frame: without one, one line; with --task-frame, the robot."""
    path = gepetto_five_bar(tmp_path / "r", task="")
    assert cli.main(["inspect", str(path)]) == 2
    assert "no end-effector task declared" in capsys.readouterr().err
    assert cli.main(["inspect", str(path), "--task-frame", "effector", "--task-coordinates", "x y", "--json"]) == 0
    assert '"frame": "effector"' in capsys.readouterr().out
    robot = redres.load(path, task_frame="effector", task_coordinates=["x", "y"])
    np.testing.assert_allclose(robot.actuated(robot.inverse_kinematics(POSE)),
                               reference.actuated(reference.inverse_kinematics(POSE)), atol=1e-9)
    with pytest.raises(DescriptionError, match="go together: .* missing"):
        redres.load(path, task_frame="effector")


def test_motors_without_position_limits_as_gepetto_writes_them(tmp_path, capsys, reference):
    """Gepetto's five-bar gives its motors <limit effort velocity> only: unbounded motors (URDF
    would read [0, 0]); made redundant, such a joint is a load error naming it."""
    def no_limits(urdf: str) -> str:
        for motor in ("mot1", "mot2"):
            start = urdf.index(f'<joint name="{motor}"')
            limit = urdf.index("<limit", start)
            urdf = urdf[:limit] + '<limit effort="1" velocity="20"/>' + urdf[urdf.index("/>", limit) + 2:]
        return urdf

    robot = redres.load(gepetto_five_bar(tmp_path / "r", urdf_edit=no_limits))
    motors = [robot.model.joints[robot.model.getJointId(m)].idx_q for m in ("mot1", "mot2")]
    assert np.all(robot.lower[motors] == -np.inf) and np.all(robot.upper[motors] == np.inf)
    np.testing.assert_allclose(robot.actuated(robot.inverse_kinematics(POSE)),
                               reference.actuated(reference.inverse_kinematics(POSE)), atol=1e-9)
    assert cli.main(["inspect", str(tmp_path / "r" / "robot.urdf"), "--json"]) == 0
    assert "Infinity" not in capsys.readouterr().out  # JSON has no infinity: unbounded is null
    with pytest.raises(DescriptionError, match=r"redundant joint 'mot1' needs position limits: its <limit> has no "
                                               r"lower and upper"):
        redres.load(gepetto_five_bar(tmp_path / "red", urdf_edit=no_limits, task=YAML_TASK + "redundant: [mot1]\n"))


def test_untrusted_xacro_is_not_expanded(tmp_path, capsys):
    marker = tmp_path / "ran"
    path = tmp_path / "evil.urdf.xacro"
    path.write_text(f'<?xml version="1.0"?><robot name="evil" xmlns:xacro="http://www.ros.org/wiki/xacro">'
                    f'<xacro:property name="x" value="${{python.os.system(\'touch {marker}\')}}"/>'
                    f'<link name="base_$(eval 1 + 1)_${{x}}"/></robot>')
    status = cli.main(["inspect", str(path)])
    stderr = capsys.readouterr().err
    assert status == 2 and stderr.count("\n") == 1
    assert "--trust-xacro" in stderr and "a xacro file is a program" in stderr
    with pytest.raises(DescriptionError, match="trust_xacro=True"):
        redres.load(path)
    assert not marker.exists()


def test_trusted_xacro_is_expanded(tmp_path):
    folder = tmp_path / "xacro_five_bar"
    shutil.copytree(bundled_robots()["five_bar"].parent, folder)
    text = (folder / "five_bar.urdf").read_text().replace('<robot name="five_bar">',
                                                          '<robot name="five_bar" xmlns:xacro="http://www.ros.org/wiki/xacro">'
                                                          '<xacro:property name="reach" value="${0.1 + 0.1}"/>')
    text = text.replace('<origin xyz="0.2 0 0" rpy="0 0 0"/>', '<origin xyz="${reach} 0 0" rpy="0 0 0"/>')
    (folder / "five_bar.urdf").unlink()
    (folder / "five_bar.urdf.xacro").write_text(text)
    with pytest.raises(DescriptionError, match="not expanded"):
        redres.load(folder / "five_bar.urdf.xacro")
    robot = redres.load(folder / "five_bar.urdf.xacro", trust_xacro=True)
    reference = redres.load("five_bar")
    np.testing.assert_allclose(robot.actuated(robot.inverse_kinematics(POSE)),
                               reference.actuated(reference.inverse_kinematics(POSE)), atol=1e-9)


def test_a_misspelt_substitution_names_the_nearest_joint(tmp_path):
    """One of their robots spells a joint of its yaml differently in the URDF: the warning says which."""
    path = gepetto_five_bar(tmp_path / "r", joint_name="elbw1", joint_type="SPHERICAL")
    with pytest.warns(UserWarning, match=r"'elbw1': did you mean 'elbow1'\?"):
        redres.load(path)
