"""Bad descriptions and bad requests get clear errors that name what and where."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import redres
from redres.exceptions import (DescriptionError, FrameNotFound, JointNotFound, MobilityMismatch,
                               PoseUnreachable, WorkingModeChanged)
from redres.model.description import expand_xacro
from redres.model.loading import bundled_robots

from bundled import load_variant
from reference import prrr_closed_form as cf


@pytest.fixture(scope="module")
def urdf_text() -> str:
    return expand_xacro(bundled_robots()["3prrr"], {"variant": "3PRRR"})


def _write(tmp_path, text: str):
    path = tmp_path / "robot.urdf"
    path.write_text(text)
    return path


def test_constraint_naming_a_missing_link(tmp_path, urdf_text):
    bad = urdf_text.replace('<parent link="distal_2"/>', '<parent link="distal_9"/>', 1)
    assert bad != urdf_text
    with pytest.raises(FrameNotFound, match=r"distal_9.*does not exist") as error:
        redres.load(_write(tmp_path, bad))
    assert "loop_2" in str(error.value) and "line" in str(error.value)


def test_urdf_with_a_cycle(tmp_path, urdf_text):
    cycle = ('<joint name="closing" type="revolute"><parent link="distal_1"/><child link="platform"/>'
             '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>')
    bad = urdf_text.replace("</robot>", cycle)
    with pytest.raises(DescriptionError, match=r"platform.*child of joints.*<constraint>") as error:
        redres.load(_write(tmp_path, bad))
    assert str(tmp_path / "robot.urdf") in str(error.value)


@pytest.mark.parametrize("old, new, error, message", [
    ('<joint name="theta_2">', '<joint name="theta_7">', JointNotFound, r"theta_7.*does not exist"),
    ('coordinates="x y rz"', 'coordinates="x y z rz"', MobilityMismatch,
     r"4 coordinates but the closed chain moves that frame in 3"),
    ('joints="zeta_1 zeta_2 zeta_3"', 'joints="zeta_1 zeta_2"', MobilityMismatch, r"degree of redundancy is 3"),
], ids=["missing actuated joint", "task not matching the mobility", "wrong redundant joints"])
def test_description_edits_that_are_errors(tmp_path, urdf_text, old, new, error, message):
    bad = urdf_text.replace(old, new, 1)
    assert bad != urdf_text
    with pytest.raises(error, match=message):
        redres.load(_write(tmp_path, bad))


def test_loops_that_cannot_be_closed_near_home(tmp_path, urdf_text):
    # the cut of leg 3 is moved 1 m away along the distal link: that leg cannot reach
    start = urdf_text.index('<constraint name="loop_3"')
    origin = urdf_text.index("<parent_origin", start)
    end = urdf_text.index("/>", origin)
    bad = urdf_text[:origin] + '<parent_origin xyz="1.0 0 0" rpy="0 0 0"' + urdf_text[end:]
    with pytest.raises(DescriptionError, match=r"cannot be closed near the home configuration.*loop_3"):
        redres.load(_write(tmp_path, bad))


def test_pose_out_of_reach_names_the_leg_and_the_gap():
    robot = load_variant("3RRR")
    pose = np.array([0.0, -0.27, 0.0])
    distances = cf.distances_AC(pose, np.zeros(3))
    gap = distances - (cf.GEOMETRY.l2 + cf.GEOMETRY.l3)
    leg = int(np.argmax(gap))
    assert gap[leg] > 0.01 and np.sum(gap > 0) == 1
    with pytest.raises(PoseUnreachable) as error:
        robot.inverse_kinematics(pose)
    message = str(error.value)
    assert f"loop_{leg + 1}" in message
    reported = float(message.split("by at least ")[1].split()[0])
    assert reported == pytest.approx(gap[leg], rel=1e-4)


def test_pose_with_wrong_shape():
    robot = load_variant("3PRRR")
    with pytest.raises(ValueError, match=r"pose \(3 values: x y rz\): expected shape \(3,\), found \(2,\)"):
        robot.inverse_kinematics([0.0, 0.0], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"redundant \(3 values per pose: zeta_1 zeta_2 zeta_3\): expected shape \(3,\)"):
        robot.inverse_kinematics([0.0, 0.0, 0.0], [0.0])


def test_working_mode_change_is_an_error_not_a_jump():
    robot = load_variant("3RRR")
    q = robot.inverse_kinematics([0.0, 0.0, 0.0])
    flipped = tuple(-s for s in robot.home_mode)
    with pytest.raises(WorkingModeChanged, match="theta_1"):
        robot.inverse_kinematics([0.0, 0.0, 0.0], q_guess=q, mode=flipped)


def test_unknown_variant_fails_in_xacro():
    with pytest.raises(DescriptionError, match="variant"):
        redres.load("3prrr", variant="4PRRR")


def test_command_line_prints_one_line_and_exits_non_zero(tmp_path):
    result = subprocess.run([sys.executable, "-m", "redres.cli", "inspect", str(tmp_path / "missing.urdf")],
                            capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("redres: error:")
    assert "Traceback" not in result.stderr


def test_command_line_inspect_reports_mobility():
    result = subprocess.run([sys.executable, "-m", "redres.cli", "inspect", "3prrr", "--variant", "2PRRR+RRR",
                             "--json"], capture_output=True, text=True, check=True)
    import json

    data = json.loads(result.stdout)
    assert data["mobility"] == {"mechanism": 5, "end_effector": 3, "actuators": 5, "redundancy": 2, "idle": 0}
    assert data["idle_freedoms"] == []
    assert data["actuated"] == ["theta_1", "theta_2", "theta_3", "zeta_1", "zeta_2"]
    assert data["redundant"] == ["zeta_1", "zeta_2"]
    assert {j["name"] for j in data["joints"] if j["role"] == "locked"} == {"zeta_3"}


def test_a_misspelt_xacro_argument_is_refused_naming_the_nearest(tmp_path):
    """xacro passes an argument that no <xacro:arg> declares over in silence: redres refuses it."""
    from pathlib import Path

    delta = Path(__file__).parent / "data" / "delta" / "delta.urdf.xacro"
    with pytest.raises(DescriptionError, match=r"unknown xacro argument 'platfrom'; did you mean 'platform'\?"):
        redres.load(delta, trust_xacro=True, platfrom="leg")
    assert redres.load(delta, trust_xacro=True, platform="floating").model.nq > redres.load(
        delta, trust_xacro=True, platform="leg").model.nq  # the declared one is taken: a free-flyer's 7 more
