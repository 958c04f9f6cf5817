"""Redundant serial arms of example-robot-data (the Panda, the xArm 7) through the same pipeline.

Independent references: Pinocchio's forward kinematics of the arm's own URDF (read apart from
redres), finite differences of the new costs, and proxsuite's whole-horizon QP for the smoothing.
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import redres
from redres.costs import COSTS, KinematicPoints
from redres.exceptions import NotWithinLimits, PoseUnreachable
from redres.tasks import load_task

ARMS = {"panda": ("panda_description/urdf/panda.urdf", "panda_hand_tcp"),
        "xarm7": ("xarm_description/urdf/xarm7.urdf", "link_eef")}


def _pinocchio_arm(name: str) -> tuple[pin.Model, int]:
    root = importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots")
    model = pin.buildModelFromUrdf(str(Path(str(root)) / ARMS[name][0]))
    return model, model.getFrameId(ARMS[name][1])


def _poses_by_pinocchio(name: str, robot, actuated: np.ndarray) -> np.ndarray:
    """The end-effector's displacement from home (position, log3 of the rotation) by Pinocchio alone."""
    model, frame = _pinocchio_arm(name)
    data = model.createData()

    def placement(inputs: np.ndarray) -> pin.SE3:
        q = pin.neutral(model)
        for joint, value in zip(robot.actuated_names, inputs):
            q[model.joints[model.getJointId(joint)].idx_q] = value
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[frame].copy()

    home = placement(robot.actuated(robot.q_home))
    poses = []
    for inputs in actuated:
        now = placement(inputs)
        poses.append(np.concatenate([home.rotation.T @ (now.translation - home.translation),
                                     pin.log3(home.rotation.T @ now.rotation)]))
    return np.array(poses)


@pytest.mark.parametrize("name", ARMS)
def test_an_arm_loads_with_one_degree_of_redundancy(name):
    robot = redres.load(name)
    assert robot.name == name
    assert (robot.mobility.actuators, robot.mobility.end_effector, robot.mobility.redundancy) == (7, 6, 1)
    assert not robot.loops and robot.task_coordinates == ["x", "y", "z", "rx", "ry", "rz"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ARMS)
def test_a_planned_arm_follows_its_path_by_pinocchio_and_keeps_its_limits(name):
    robot = redres.load(name)
    plan = redres.plan(robot)
    task = load_task(Path(robot.description.source).parent / "tasks" / "reach.toml")
    poses = _poses_by_pinocchio(name, robot, plan.q[::25][:, robot.actuated_q])
    np.testing.assert_allclose(poses, task.poses[::25], atol=1e-6)
    actuated = plan.q[:, robot.actuated_q]
    assert np.all(actuated >= robot.lower[robot.actuated_q]) and np.all(actuated <= robot.upper[robot.actuated_q])
    assert np.all(np.isfinite(plan.zeta)) and np.abs(plan.zeta_vel).max() <= robot.velocity_limit[robot.redundant_v].min()


@pytest.mark.slow
def test_the_panda_plan_keeps_the_wrist_inside_where_zero_self_motion_leaves_it():
    robot = redres.load("panda")
    task = load_task(Path(robot.description.source).parent / "tasks" / "reach.toml")
    held = np.zeros((len(task.poses), 1))  # panda_joint3 held at its home value: no self-motion
    with pytest.raises(NotWithinLimits, match="panda_joint7"):
        robot.inverse_kinematics_path(task.poses, held, q_start=robot.q_home)
    plan = redres.plan(robot)
    wrist = plan.q[:, robot.model.joints[robot.model.getJointId("panda_joint7")].idx_q]
    assert wrist.max() < robot.upper[robot.model.joints[robot.model.getJointId("panda_joint7")].idx_q]


def test_an_arm_pose_out_of_reach_is_refused_naming_the_step():
    robot = redres.load("panda")
    far = np.linspace(0.0, 1.5, 40)[:, None] * np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(PoseUnreachable, match=r"step \d+.*out of reach"):
        robot.inverse_kinematics_path(far, np.zeros((40, 1)), q_start=robot.q_home)


@pytest.mark.parametrize("name", ["joint_limit_margin", "manipulability", "jacobian_isotropy", "stroke_barrier"])
def test_arm_cost_gradients_match_finite_differences(name):
    robot = redres.load("panda")
    cost = COSTS.get(name)(robot)
    generator = np.random.default_rng(3)
    for _ in range(4):
        pose = generator.uniform(-0.05, 0.05, 6)
        zeta = generator.uniform(-0.3, 0.3, 1)
        q = robot.inverse_kinematics(pose, zeta, q_guess=robot.q_home)
        gradient = cost.evaluate(KinematicPoints(robot, q))[1][0]
        step = 1e-6
        plus = robot.inverse_kinematics(pose, zeta + step, q_guess=q)
        minus = robot.inverse_kinematics(pose, zeta - step, q_guess=q)
        numeric = (cost.evaluate(KinematicPoints(robot, plus))[0][0]
                   - cost.evaluate(KinematicPoints(robot, minus))[0][0]) / (2 * step)
        np.testing.assert_allclose(gradient, [numeric], rtol=1e-5, atol=1e-7 * max(1.0, abs(numeric)))


def test_manipulability_is_yoshikawas_measure_of_the_weighted_jacobian():
    robot = redres.load("panda")
    q = robot.q_home
    model, frame = _pinocchio_arm("panda")
    data = model.createData()
    full = pin.neutral(model)
    for joint, value in zip(robot.actuated_names, robot.actuated(q)):
        full[model.joints[model.getJointId(joint)].idx_q] = value
    # the frame's spatial Jacobian in the world-aligned frame, rows (v, w), columns the 7 arm joints
    jacobian = pin.computeFrameJacobian(model, data, full, frame, pin.LOCAL_WORLD_ALIGNED)
    columns = [model.joints[model.getJointId(joint)].idx_v for joint in robot.actuated_names]
    weighted = jacobian[:, columns] * np.array([1, 1, 1, 0.5, 0.5, 0.5])[:, None]  # L = 0.5 m on the angles
    expected = 0.5 * np.log(np.linalg.det(weighted @ weighted.T))  # at home R_ref = R: log3's Jacobian is I
    value = COSTS.get("manipulability")(robot).evaluate(KinematicPoints(robot, q))[0][0]
    assert value == pytest.approx(expected, rel=1e-9)


def test_the_command_line_plans_an_arm(tmp_path):
    from redres.cli import main

    assert main(["plan", "panda", "--out", str(tmp_path / "plan.npz")]) == 0
    plan = redres.Plan.load(tmp_path / "plan.npz")
    assert plan.meta["robot"] == "panda" and plan.q.shape[0] == 1501


@pytest.mark.slow
def test_the_arm_smoothing_is_the_whole_horizon_qp_optimum():
    from redres.smoothing import Limits, SmoothingProblem, Weights, solve_horizon_qp

    robot = redres.load("panda")
    plan = redres.plan(robot)
    window = plan.zeta_ref[:201]  # 0.4 s: proxsuite's whole-horizon QP stays quick
    limits = Limits(jerk=50.0, acceleration=2.0, velocity=float(robot.velocity_limit[robot.redundant_v][0]))
    smoothed = redres.smooth(window, plan.meta["dt"], limits=limits)
    # No limit binds here (checked below), so the optimum is the unlimited QP's. proxsuite's
    # QP with the limits stops with a(n) ~ 7e-11, which c_fa = 1e16 prices at 4e-5 (3.5 %).
    assert np.abs(smoothed.jerk).max() < 0.5 * limits.jerk and np.abs(smoothed.acceleration).max() < 0.5 * limits.acceleration
    problem = SmoothingProblem.build(window, plan.meta["dt"], Weights(), Limits())
    qp = solve_horizon_qp(problem)
    j_plan = problem.cost(problem.integrate(smoothed.jerk))
    j_qp = problem.cost(problem.integrate(qp.jerk))
    assert abs(j_plan - j_qp) <= 1e-6 * j_qp


def test_a_plan_past_a_joints_velocity_limit_says_so(tmp_path, capsys):
    """The smoothing bounds the redundant joint only: a fast wrist roll takes panda_joint7 past its
    URDF velocity limit (read by Pinocchio), and `redres plan` says which joint, when and how far."""
    from redres import cli

    task = tmp_path / "roll.toml"
    task.write_text('name = "roll"\ncoordinates = ["x", "y", "z", "rx", "ry", "rz"]\ndt = 0.002\n'
                    'profile = "se3_line"\nposes = [[0, 0, 0, 0, 0, 0], [0.02, 0, 0, 0, 0, 2.0]]\ndurations = [1.0]\n')
    assert cli.main(["plan", "panda", "--task", str(task), "--out", str(tmp_path / "roll.npz")]) == 0
    out = capsys.readouterr().out
    plan = redres.Plan.load(tmp_path / "roll.npz")
    model, _ = _pinocchio_arm("panda")
    warned = []
    for column, name in enumerate(plan.actuated_names):
        joint = model.joints[model.getJointId(name)]
        speed = np.abs(np.gradient(plan.actuated[:, column], plan.t))
        if speed.max() > model.velocityLimit[joint.idx_v]:
            warned.append(name)
            ratio = speed.max() / model.velocityLimit[joint.idx_v]
            assert f"warning: {name} reaches {speed.max():.4g} rad/s" in out and f"{ratio:.3g}x" in out
    assert warned == ["panda_joint7"] and out.count(" reaches ") == 1


def test_a_singularity_of_the_joint_parametrisation_is_named_as_such(tmp_path):
    """An outside check's path, home -> a pose where the whole arm is singular (panda_joint4 = -0.467 at
    home's other joints) -> home: with panda_joint3 held, the other six joints meet a singularity of
    their own first (t = 0.824 s here); the error says so, and names the null-space form."""
    robot = redres.load("panda")
    q = robot.q_home.copy()
    q[robot.model.joints[robot.model.getJointId("panda_joint4")].idx_q] = -0.467002
    middle = robot.pose(q)
    poses = ", ".join("[" + ", ".join(f"{v:.12g}" for v in pose) + "]" for pose in (np.zeros(6), middle, np.zeros(6)))
    task = tmp_path / "through.toml"
    task.write_text(f'name = "through"\ncoordinates = ["x", "y", "z", "rx", "ry", "rz"]\ndt = 0.002\n'
                    f'profile = "se3_line"\nposes = [{poses}]\ndurations = [2.0, 2.0]\n')
    with pytest.raises(PoseUnreachable, match=r"singularity of the joint parametrisation") as caught:
        redres.plan(robot, task=task)
    assert caught.value.time is not None and caught.value.time < 2.0
