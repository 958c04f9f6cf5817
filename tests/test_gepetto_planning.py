"""Robots written as Gepetto's example-parallel-robots are: loops open at the neutral
configuration (the home is mounted, as their tools do), 6D cuts between two revolute joints,
no task in the files (given on the command line), no redundancy (the plan is the inverse
kinematics along the task). The description is our own: tests/data/gepetto_five_bar."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import minimize

import redres
from redres import cli
from redres.exceptions import DescriptionError, MobilityMismatch
from redres.planning.plan_file import Plan
from redres.plots import plot_plan

FOLDER = Path(__file__).parent / "data" / "gepetto_five_bar"
TASK = FOLDER / "task.toml"
BASES = (np.array([-0.1, 0.0]), np.array([0.1, 0.0]))
"""The motors' axes in the plane [m]; proximal links 0.15 m, distal 0.2 m (robot.urdf)."""
PROXIMAL, DISTAL = 0.15, 0.2
MOTOR_OFFSET = (np.pi, 0.0)
"""Angle of each proximal link from x at motor 0 [rad] (mot1's origin is turned by pi)."""


def load(folder: Path = FOLDER) -> redres.RobotModel:
    return redres.load(folder, task_frame="effector", task_coordinates=["x", "y"])


@pytest.fixture(scope="module")
def robot():
    return load()


def pinocchio_cut(q: np.ndarray, model: pin.Model | None = None) -> np.ndarray:
    """The weld's residual, from the URDF alone: p2 - p1 [m] and log3(R1^T R2) [rad]."""
    model = model or pin.buildModelFromUrdf(str(FOLDER / "robot.urdf"))
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    first, second = (data.oMf[model.getFrameId(name)] for name in ("cut1", "cut2"))
    return np.concatenate([second.translation - first.translation, pin.log3(first.rotation.T @ second.rotation)])


def to_urdf_order(robot: redres.RobotModel, q: np.ndarray) -> np.ndarray:
    """A redres configuration in the order of the URDF's own Pinocchio model (same joint names)."""
    model = pin.buildModelFromUrdf(str(FOLDER / "robot.urdf"))
    out = np.zeros(model.nq)
    for name in list(model.names)[1:]:
        out[model.joints[model.getJointId(name)].idx_q] = q[robot.model.joints[robot.model.getJointId(name)].idx_q]
    return out


def test_the_open_home_is_mounted_as_gepetto_does(robot):
    """Motors at 0 put the elbows 0.5 m apart, beyond two distal links (0.4 m): the loop cannot close
    there. The home is the closed configuration nearest the neutral one, every joint free: the
    same as Gepetto's closedLoopMountScipy's problem (min |q|^2 s.t. the weld), solved by SLSQP."""
    elbows = [base + PROXIMAL * np.array([np.cos(a), np.sin(a)]) for base, a in zip(BASES, MOTOR_OFFSET)]
    assert np.linalg.norm(elbows[1] - elbows[0]) > 2 * DISTAL
    home = to_urdf_order(robot, robot.q_home)
    np.testing.assert_allclose(pinocchio_cut(home), 0.0, atol=1e-12)
    model = pin.buildModelFromUrdf(str(FOLDER / "robot.urdf"))
    rows = [0, 1, 5]  # the planar weld's independent rows (x, y, rz)
    start = np.array([-1.5, -0.5, 0.5, 1.5, 0.5, -0.5])  # in the basin of the answer (from 0, SLSQP diverges here)
    best = minimize(lambda q: q @ q, start, jac=lambda q: 2 * q, method="SLSQP",
                    constraints={"type": "eq", "fun": lambda q: pinocchio_cut(q, model)[rows]},
                    options={"ftol": 1e-14, "maxiter": 500})
    assert best.success
    np.testing.assert_allclose(home, best.x, atol=1e-6)


def test_a_half_turned_weld_is_not_taken_for_closed(tmp_path):
    """cut2 turned half a turn about x: its frame can never meet cut1's. The rotation rows of a weld
    vanish at a half-turn as well as at closure; the load must not stop there as if assembled."""
    folder = tmp_path / "half_turn"
    folder.mkdir()
    urdf = (FOLDER / "robot.urdf").read_text()
    old = '<origin xyz="0.2 0 0" rpy="0 0 0"/>\n    <parent link="distal2"/>\n    <child link="cut2"/>'
    assert old in urdf
    (folder / "robot.urdf").write_text(urdf.replace(old, old.replace('rpy="0 0 0"', 'rpy="3.141592653589793 0 0"')))
    # motors where the intact robot's home has them: Newton on the passive joints closes the
    # translation rows there, and the rotation rows, zero at a half-turn, with them
    (folder / "robot.yaml").write_text((FOLDER / "robot.yaml").read_text() + "home: {mot1: -1.546, mot2: 1.546}\n")
    with pytest.raises(DescriptionError, match=r"loops cannot be closed near the home configuration .* 'cut1-cut2'"):
        load(folder)


def circle_intersection(pose: np.ndarray, leg: int, branch: float) -> float:
    """Motor angle of leg ``leg`` putting the distal end at ``pose`` [m]: the elbow on the circles
    about the base (proximal) and about the pose (distal), on side ``branch`` (+1 or -1) of the base-pose line."""
    base = BASES[leg]
    chord = pose - base
    distance = np.linalg.norm(chord)
    along = (distance**2 + PROXIMAL**2 - DISTAL**2) / (2 * distance)
    across = np.sqrt(PROXIMAL**2 - along**2)
    unit = chord / distance
    elbow = base + along * unit + branch * across * np.array([-unit[1], unit[0]])
    return float(np.arctan2(elbow[1] - base[1], elbow[0] - base[0]) - MOTOR_OFFSET[leg])


def wrapped(angle: np.ndarray) -> np.ndarray:
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


@pytest.fixture(scope="module")
def planned(robot):
    return redres.plan(robot, TASK)


def test_zero_redundancy_plan_is_the_inverse_kinematics_against_circle_intersection(robot, planned):
    """Nothing to resolve: an empty redundancy, no gradient projection, no smoothing; the motors
    are the closed form along the task (1e-9), the weld closed (1e-9), the gauge joint held."""
    n = len(planned.t)
    assert planned.zeta.shape == (n, 0) and planned.zeta_ref.shape == (n, 0) and planned.jerk.shape == (n - 1, 0)
    assert planned.meta["gradient_projection"] is None and planned.meta["smoothing"] == {"method": None}
    assert planned.meta["redundant_names"] == [] and planned.actuated_names == ["mot1", "mot2"]
    for leg in range(2):
        branches = [np.abs(wrapped(planned.actuated[0, leg] - circle_intersection(planned.pose[0], leg, b)))
                    for b in (1.0, -1.0)]
        branch = (1.0, -1.0)[int(np.argmin(branches))]  # the working mode the plan keeps, from its start
        expected = [circle_intersection(pose, leg, branch) for pose in planned.pose]
        np.testing.assert_allclose(wrapped(planned.actuated[:, leg] - expected), 0.0, atol=1e-9)
    cuts = np.array([pinocchio_cut(to_urdf_order(robot, q)) for q in planned.q])
    assert np.abs(cuts).max() < 1e-9
    closing1 = robot.model.joints[robot.model.getJointId("closing1")].idx_q
    np.testing.assert_array_equal(planned.q[:, closing1], robot.q_home[closing1])  # the idle freedom, held


def test_zero_redundancy_plan_file_and_plots(planned, tmp_path):
    path = planned.save(tmp_path / "plan.npz")
    loaded = Plan.load(path)
    np.testing.assert_array_equal(loaded.actuated, planned.actuated)
    assert loaded.zeta.shape == planned.zeta.shape and loaded.meta["redundant_names"] == []
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # e.g. matplotlib's "No artists with labels found" on an empty legend
        written = plot_plan(loaded, tmp_path / "plots", units={"mot1": "rad", "mot2": "rad"},
                            limits={"mot1": (-np.inf, np.inf), "mot2": (-np.inf, np.inf)})
    assert sorted(p.name for p in written) == ["actuators.png", "joint_limits.png", "singularity.png"]


def test_command_line_plans_a_gepetto_folder(tmp_path, capsys):
    out = tmp_path / "plan.npz"
    status = cli.main(["plan", str(FOLDER), "--task-frame", "effector", "--task-coordinates", "x y",
                       "--task", str(TASK), "--out", str(out), "--plots", str(tmp_path / "plots")])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert "warning" not in captured.err and out.is_file()
    assert "no redundancy: the plan is the inverse kinematics along the task" in captured.out
    assert cli.main(["inspect", str(FOLDER), "--task-frame", "effector", "--task-coordinates", "x y"]) == 0
    text = capsys.readouterr().out
    assert "redundancy 0, 1 idle freedoms" in text and "resolved by holding closing1" in text
    assert cli.main(["inspect", str(FOLDER), "--task-frame", "effector", "--task-coordinates", "x y", "--json"]) == 0
    home = json.loads(capsys.readouterr().out)["home"]
    robot = load()
    model = pin.buildModelFromUrdf(str(FOLDER / "robot.urdf"))
    data = model.createData()
    pin.framesForwardKinematics(model, data, to_urdf_order(robot, robot.q_home))
    np.testing.assert_allclose(home["pose"], data.oMf[model.getFrameId("effector")].translation[:2], atol=1e-12)
    np.testing.assert_allclose(home["actuated"], robot.actuated(robot.q_home), atol=0)


def test_name_mot_names_the_actuators_in_place_of_the_urdf_transmissions(tmp_path):
    """As Gepetto's loader reads them (their Talos URDF carries ROS transmissions for joints the
    yaml does not actuate): a transmission on elbow1 does not make it an actuator."""
    folder = tmp_path / "transmissions"
    folder.mkdir()
    transmission = ('<transmission name="elbow1_transmission"><type>transmission_interface/SimpleTransmission</type>'
                    '<joint name="elbow1"/><actuator name="elbow1_motor"/></transmission>')
    urdf = (FOLDER / "robot.urdf").read_text()
    (folder / "robot.urdf").write_text(urdf.replace("</robot>", transmission + "</robot>"))
    (folder / "robot.yaml").write_text((FOLDER / "robot.yaml").read_text())
    robot = load(folder)
    assert robot.actuated_names == ["mot1", "mot2"] and robot.mobility.actuators == 2


@pytest.mark.parametrize("yaml, idle", [
    ("type: ['3d']\njoint_name: ['closing1', 'closing2']\njoint_type: ['FIXED', 'FIXED']\n", 0),
    ("type: ['6d']\njoint_name: ['closing1']\njoint_type: ['SPHERICAL']\n", 1),
], ids=["point cut, closing joints FIXED", "weld, closing1 SPHERICAL"])
def test_the_same_five_bar_written_otherwise_plans_the_same_motors(tmp_path, yaml, idle):
    """The same five-bar as Gepetto's other files write it: the closing joints FIXED and a point cut
    (as their 3d variants; this one stalls at neutral, legs along one line), or a spherical joint in
    the weld (a quaternion to mount). Mounted too, and the motors along the task are the closed form
    again (1e-9), in the plan's working mode."""
    folder = tmp_path / "variant"
    folder.mkdir()
    (folder / "robot.urdf").write_text((FOLDER / "robot.urdf").read_text())
    (folder / "robot.yaml").write_text("closed_loop: [['cut1', 'cut2']]\nname_mot: ['mot1', 'mot2']\n" + yaml)
    robot = load(folder)
    assert robot.mobility.idle == idle and robot.mobility.mechanism == 2 + idle
    plan = redres.plan(robot, TASK)
    assert plan.meta["loop_residual"] < 1e-9
    for leg in range(2):
        branch = min((1.0, -1.0), key=lambda b: abs(wrapped(plan.actuated[0, leg]
                                                            - circle_intersection(plan.pose[0], leg, b))))
        expected = [circle_intersection(pose, leg, branch) for pose in plan.pose]
        np.testing.assert_allclose(wrapped(plan.actuated[:, leg] - expected), 0.0, atol=1e-9)


def test_assembly_rows_and_their_jacobian_against_finite_differences(tmp_path):
    """The mount's exact rows far from closure (a weld, a hinge on tilted axes, a point), against
    central differences along random tangents, on the five-bar with a spherical closing1 (so that
    the cut frames turn out of the plane), 1e-6 relative."""
    import copy

    from redres.model import assembly

    folder = tmp_path / "spherical"
    folder.mkdir()
    (folder / "robot.urdf").write_text((FOLDER / "robot.urdf").read_text())
    (folder / "robot.yaml").write_text((FOLDER / "robot.yaml").read_text()
                                       + "joint_name: ['closing1']\njoint_type: ['SPHERICAL']\n")
    robot = load(folder)
    weld = robot.equations.loops[0]
    hinge, point = copy.copy(weld), copy.copy(weld)
    hinge.type, point.type = "revolute", "spherical"
    hinge.parent_axis, hinge.child_axis = np.array([0.6, 0.0, 0.8]), np.array([0.0, 0.8, 0.6])
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(1)
    for loops in ([weld], [hinge], [point]):
        q = pin.integrate(model, pin.neutral(model), rng.uniform(-1, 1, model.nv))
        jacobian = assembly.loop_terms(model, data, loops, q)[1]
        for _ in range(3):
            v = rng.standard_normal(model.nv)
            ahead = assembly.loop_terms(model, data, loops, pin.integrate(model, q, 1e-6 * v))[0]
            behind = assembly.loop_terms(model, data, loops, pin.integrate(model, q, -1e-6 * v))[0]
            np.testing.assert_allclose(jacobian @ v, (ahead - behind) / 2e-6, rtol=1e-6, atol=1e-8)


def test_a_revolute_cut_with_opposite_axes_is_the_same_hinge(tmp_path):
    """A hinge whose child axis is written -z closes as the +z one (its rows are those of a line)."""
    source = Path(__file__).parent / "data" / "idle" / "five_bar_revolute_cut" / "five_bar_revolute_cut.urdf"
    text = source.read_text()
    assert text.count('<child_axis xyz="0 0 1"/>') == 1
    (tmp_path / "flipped.urdf").write_text(text.replace('<child_axis xyz="0 0 1"/>', '<child_axis xyz="0 0 -1"/>'))
    reference, flipped = redres.load(source), redres.load(tmp_path / "flipped.urdf")
    pose = reference.pose(reference.q_home) + 0.01
    np.testing.assert_allclose(flipped.actuated(flipped.inverse_kinematics(pose)),
                               reference.actuated(reference.inverse_kinematics(pose)), atol=1e-9)


def two_five_bars(folder: Path) -> Path:
    """A "biped" of two five-bars on one base, in Gepetto's format: ours, and a copy (names _b)
    whose motors' zero is our mounted home's shape; 4 motors, one effector task: redundancy 2."""
    import re

    folder.mkdir()
    urdf = (FOLDER / "robot.urdf").read_text()
    body = urdf[urdf.index("<robot"):].split(">", 1)[1].rsplit("</robot>", 1)[0]
    copy = re.sub(r'(name|link)="(?!base")([a-z_0-9]+)"', r'\1="\2_b"', body.replace('<link name="base"/>', ""))
    copy = copy.replace('rpy="0 0 3.141592653589793"/>\n    <parent link="base"/>\n    <child link="proximal1_b"/>',
                        'rpy="0 0 1.5956"/>\n    <parent link="base"/>\n    <child link="proximal1_b"/>')
    old = '<origin xyz="0.1 0 0" rpy="0 0 0"/>\n    <parent link="base"/>\n    <child link="proximal2_b"/>'
    assert old in copy and "1.5956" in copy
    copy = copy.replace(old, old.replace('rpy="0 0 0"', 'rpy="0 0 1.546"'))
    (folder / "robot.urdf").write_text(urdf.replace("</robot>", copy + "</robot>"))
    (folder / "robot.yaml").write_text("closed_loop: [['cut1', 'cut2'], ['cut1_b', 'cut2_b']]\ntype: ['6D', '6D']\n"
                                       "name_mot: ['mot1', 'mot2', 'mot1_b', 'mot2_b']\n")
    return folder


def test_fixed_joints_freeze_one_leg_to_plan_the_other(tmp_path, capsys, planned):
    """A biped's second leg is a redundancy of its own (and Gepetto's motors have no position
    limits to plan it with); --fixed-joints freezes it at its motors' zero, as robot.yaml's FIXED:
    the first leg then plans its foot as the five-bar alone does (1e-9)."""
    folder = two_five_bars(tmp_path / "biped")
    with pytest.raises(MobilityMismatch, match=r"degree of redundancy is 2 \(4 actuators, 2 task coordinates"):
        load(folder)
    robot = redres.load(folder, task_frame="effector", task_coordinates=["x", "y"], fixed_joints=["mot1_b", "mot2_b"])
    assert robot.actuated_names == ["mot1", "mot2"] and robot.mobility.idle == 2
    assert "mot1_b" not in robot.joint_names and "elbow1_b" in robot.joint_names
    np.testing.assert_allclose(redres.plan(robot, TASK).actuated, planned.actuated, atol=1e-9)
    arguments = ["inspect", str(folder), "--task-frame", "effector", "--task-coordinates", "x y"]
    assert cli.main(arguments + ["--fixed-joints", "mot1_b mot2_b"]) == 0
    assert "2 actuators, redundancy 0, 2 idle freedoms" in capsys.readouterr().out
    assert cli.main(arguments + ["--fixed-joints", "mot9"]) == 2
    assert "--fixed-joints: joint 'mot9' does not exist in the URDF" in capsys.readouterr().err
