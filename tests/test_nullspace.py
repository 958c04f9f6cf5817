"""The null-space form of the paper's eq. 2 for serial arms (``parametrisation = "null_space"``).

Independent references: Pinocchio's forward kinematics of the arm's own URDF (read apart from
redres, tests/test_arms.py), the joints' rates by finite differences written here, and the
limits read from the URDF by Pinocchio.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import proxsuite
import pytest
from test_arms import _pinocchio_arm, _poses_by_pinocchio

import redres
from redres.cli import main
from redres.costs import build_cost
from redres.exceptions import ConfigError, NotWithinLimits, PoseUnreachable
from redres.null_space.kinematics import null_bases, project_onto_task
from redres.null_space.reference import null_space_reference
from redres.null_space.row_qp import solve_row_qp
from redres.null_space.smoothing import JointLimits, self_motion_qp, smooth_self_motion
from redres.planning import load_config
from redres.planning.pipeline import default_config, default_task
from redres.tasks import Task, quintic_segments


def _null_space_config(robot):
    return replace(default_config(robot), parametrisation="null_space")


def _rates_resting_before_and_after(q: np.ndarray, dt: float) -> list[np.ndarray]:
    """Velocity, acceleration and jerk of every joint, the arm at rest before t = 0 and after the end."""
    padded = np.vstack([q[:1], q[:1], q, q[-1:], q[-1:]])
    return [np.diff(padded, order, axis=0) / dt ** order for order in (1, 2, 3)]


@pytest.mark.parametrize("name", ["panda", "xarm7"])
def test_the_null_space_plan_follows_the_path_by_pinocchio_and_holds_every_joints_limits(name):
    robot = redres.load(name)
    config = _null_space_config(robot)
    plan = redres.plan(robot, config=config)
    task = default_task(robot)
    actuated = plan.q[:, robot.actuated_q]
    np.testing.assert_allclose(_poses_by_pinocchio(name, robot, actuated[::20]), task.poses[::20], atol=1e-6)
    model, _ = _pinocchio_arm(name)
    index = [model.joints[model.getJointId(joint)].idx_q for joint in robot.actuated_names]
    lower, upper = model.lowerPositionLimit[index], model.upperPositionLimit[index]
    assert np.all(actuated >= lower) and np.all(actuated <= upper)
    velocity, acceleration, jerk = _rates_resting_before_and_after(actuated, task.dt)
    slack = 1 + 1e-6
    assert np.all(np.abs(velocity) <= model.velocityLimit[index] * slack)
    assert np.abs(acceleration).max() <= config.limits["acceleration"] * slack
    assert np.abs(jerk).max() <= config.limits["jerk"] * slack
    assert plan.meta["parametrisation"] == "null_space"
    np.testing.assert_array_equal(plan.zeta, plan.q[:, robot.redundant_q])


# ---------------------------------------------------------------- the smoothing QP against proxsuite
def _short_task() -> Task:
    """0.2 s rest to rest (quintic), 0.1 mm sideways and a 0.001 rad roll: short enough for a dense QP."""
    times, poses = quintic_segments(np.array([np.zeros(6), [0.0, 0.0001, 0.00005, 0.0, 0.0, 0.001]]),
                                    np.array([0.2]), 0.002)
    return Task("short", ("x", "y", "z", "rx", "ry", "rz"), times, poses, 0.002)


def _null_bases_by_pinocchio(name: str, robot, q: np.ndarray) -> np.ndarray:
    """Unit null vectors of the hand's frame Jacobian (Pinocchio), signs kept continuous, (n+1, 7)."""
    model, frame = _pinocchio_arm(name)
    data = model.createData()
    columns = [model.joints[model.getJointId(joint)].idx_v for joint in robot.actuated_names]
    bases = []
    for values in q[:, robot.actuated_q]:
        full = pin.neutral(model)
        full[columns] = values
        jacobian = pin.computeFrameJacobian(model, data, full, frame, pin.ReferenceFrame.LOCAL)[:, columns]
        vector = np.linalg.svd(jacobian)[2][-1]
        bases.append(vector if not bases or vector @ bases[-1] > 0 else -vector)
    return np.array(bases)


def _dense_qp_by_proxsuite(base, bases, reference, dt, cr, ca, lower, upper, velocity, acceleration, jerk):
    """The self-motion QP of docs/arms.md written out densely, solved by proxsuite: N_k w_k, (n+1, 7)."""
    n, joints = len(base) - 1, base.shape[1]
    select = np.zeros((n + 5, n + 1))  # the positions resting before and after: q_0, q_0, q_0..q_n, q_n, q_n
    select[np.arange(n + 5), np.clip(np.arange(n + 5) - 2, 0, n)] = 1.0
    hessian, gradient, rows, lows, highs = np.zeros((n, n)), np.zeros(n), [], [], []
    for i in range(joints):
        moved = np.zeros((n + 1, n))
        moved[np.arange(1, n + 1), np.arange(n)] = bases[1:, i]  # q_i = base_i + moved w
        hessian += 2 * cr * moved.T @ moved
        gradient += 2 * cr * moved.T @ (base[:, i] - reference[:, i])
        for order, bound in ((1, velocity[i]), (2, acceleration), (3, jerk)):
            difference = np.diff(np.eye(n + 5), order, axis=0) / dt ** order @ select
            matrix, constant = difference @ moved, difference @ base[:, i]
            if order == 2:
                hessian += 2 * ca * matrix.T @ matrix
                gradient += 2 * ca * matrix.T @ constant
            keep = np.abs(matrix).max(1) > 0
            rows.append(matrix[keep] / bound)
            lows.append((-bound - constant[keep]) / bound)
            highs.append((bound - constant[keep]) / bound)
        span = upper[i] - lower[i]
        rows.append(moved[1:] / span)
        lows.append((lower[i] - base[1:, i]) / span)
        highs.append((upper[i] - base[1:, i]) / span)
    solver = proxsuite.proxqp.dense.QP(n, 0, sum(len(r) for r in rows))
    solver.settings.eps_abs, solver.settings.eps_rel, solver.settings.max_iter = 1e-7, 0.0, 20000
    solver.init(hessian, gradient, None, None, np.vstack(rows), np.concatenate(lows), np.concatenate(highs))
    solver.solve()
    assert solver.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED, solver.results.info.status
    w = np.concatenate([[0.0], solver.results.x])
    return bases * w[:, None], np.vstack(rows) @ solver.results.x - np.concatenate(highs)


@pytest.mark.slow
def test_the_self_motion_qp_is_proxsuites_whole_horizon_optimum():
    robot = redres.load("panda")
    config = _null_space_config(robot)
    task = _short_task()
    cost = build_cost(robot, config.costs)
    both = null_space_reference(robot, cost, task)
    reference, base = both.q, both.least_motion  # the first base: the task's least joint motion (eq. 1)
    model, _ = _pinocchio_arm("panda")
    index = [model.joints[model.getJointId(joint)].idx_q for joint in robot.actuated_names]
    lower, upper, velocity = (model.lowerPositionLimit[index], model.upperPositionLimit[index],
                              model.velocityLimit[index])
    acceleration, jerk, cr, ca = 0.5, 6.0, 2000.0, 0.1
    limits = JointLimits(lower, upper, velocity, np.full(7, acceleration), np.full(7, jerk))
    # the first QP: redres's banded interior point against proxsuite's dense QP
    expected, slack = _dense_qp_by_proxsuite(base, _null_bases_by_pinocchio("panda", robot, base), reference,
                                             task.dt, cr, ca, lower, upper, velocity, acceleration, jerk)
    assert slack.max() > -1e-6  # a jerk limit binds: the self-motion must start from rest
    ours = null_bases(robot.equations.task_terms(robot.data.states(base))[1])
    qp, _ = self_motion_qp(base, ours, reference, task.dt, cr, ca, limits)
    solved = solve_row_qp(qp)
    w = np.concatenate([np.zeros((1, 1)), solved.x.reshape(-1, 1)])
    np.testing.assert_allclose((ours @ w[:, :, None])[:, :, 0], expected, atol=1e-6)
    # the settled plan: its last QP moved it by less than 1e-8 rad, and it holds the limits the QP held
    smoothed = smooth_self_motion(robot, reference, base, task.poses, task.time, cr, ca, limits)
    assert smoothed.step <= 1e-8 and smoothed.qps >= 2
    assert np.abs(np.diff(np.vstack([smoothed.q[:1]] * 2 + [smoothed.q] + [smoothed.q[-1:]] * 2), 3, axis=0)).max() \
        <= jerk * task.dt ** 3 * (1 + 1e-6)


# ---------------------------------------------------------------- the reference: eq. 2's self-motion
def _panda_cost_by_pinocchio(robot, model, frame, columns, q: np.ndarray) -> float:
    """The Panda's plan.toml cost at q, written from Pinocchio alone: 20 x Liegeois' criterion +
    0.5 x log Yoshikawa manipulability of the task coordinates' Jacobian (rotation vector from
    home, angular rows times L = 0.5 m)."""
    data = model.createData()
    lower, upper = model.lowerPositionLimit[columns], model.upperPositionLimit[columns]
    margin = -np.mean(((q - (lower + upper) / 2) / (upper - lower)) ** 2)
    full = pin.neutral(model)
    full[columns] = robot.actuated(robot.q_home)
    pin.framesForwardKinematics(model, data, full)
    home = data.oMf[frame].rotation.copy()
    full[columns] = q
    jacobian = pin.computeFrameJacobian(model, data, full, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:, columns]
    relative = home.T @ data.oMf[frame].rotation
    weighted = np.diag([1.0, 1.0, 1.0, 0.5, 0.5, 0.5]) @ jacobian
    manipulability = (np.log(abs(np.linalg.det(pin.Jlog3(relative))))
                      + 0.5 * np.linalg.slogdet(weighted @ weighted.T)[1])
    return 20.0 * margin + 0.5 * manipulability


def test_the_references_self_motion_is_the_null_space_projection_of_the_costs_gradient():
    robot = redres.load("panda")
    config = _null_space_config(robot)
    assert config.costs == {"joint_limit_margin": 20.0, "manipulability": 0.5}  # as written above
    task = default_task(robot)
    reference = null_space_reference(robot, build_cost(robot, config.costs), task)
    model, frame = _pinocchio_arm("panda")
    columns = [model.joints[model.getJointId(joint)].idx_q for joint in robot.actuated_names]
    data, step = model.createData(), 1e-6
    for k in (0, 400, 900, 1400):
        q = reference.q[k, robot.actuated_q]
        gradient = np.array([(_panda_cost_by_pinocchio(robot, model, frame, columns, q + step * e)
                              - _panda_cost_by_pinocchio(robot, model, frame, columns, q - step * e)) / (2 * step)
                             for e in np.eye(7)])
        full = pin.neutral(model)
        full[columns] = q
        jacobian = pin.computeFrameJacobian(model, data, full, frame, pin.ReferenceFrame.LOCAL)[:, columns]
        projector = np.eye(7) - np.linalg.pinv(jacobian) @ jacobian
        np.testing.assert_allclose(reference.self_motion[k], projector @ gradient, rtol=1e-5, atol=1e-7)
        if 0 < k < task.stages:  # and the path moves along it: its velocity's null-space part
            velocity = (reference.q[k + 1] - reference.q[k - 1]) / (2 * task.dt)
            np.testing.assert_allclose(projector @ velocity, reference.self_motion[k], rtol=0.02,
                                       atol=0.02 * np.abs(reference.self_motion[k]).max())


# ---------------------------------------------------------------- a task the arm cannot follow
def _line_out(robot, seconds: float = 2.0) -> Task:
    """The hand 0.8 m forward in a straight line (quintic, 2 s): out of the Panda's reach halfway."""
    times, poses = quintic_segments(np.array([np.zeros(6), [0.8, 0.0, 0.0, 0.0, 0.0, 0.0]]), np.array([seconds]),
                                    0.002)
    return Task("out", tuple(robot.task_coordinates), times, poses, 0.002)


def test_a_task_out_of_reach_is_refused_naming_the_time_and_the_reason():
    robot = redres.load("panda")
    config = _null_space_config(robot)
    task = _line_out(robot)
    with pytest.raises(PoseUnreachable, match=r"t = (\d\.\d+) s: .*out of reach, or beyond a singularity") as error:
        redres.plan(robot, task, config)
    refused = error.value.time
    assert 0.5 < refused < 1.5 and f"t = {refused:.4f} s" in str(error.value)
    # the same task cut 0.1 s before the refusal is followed (eq. 2's reference, by Pinocchio's FK):
    # the refusal is where the reach ends
    cut = int(round((refused - 0.1) / task.dt))
    short = Task("out", task.coordinates, task.time[:cut + 1], task.poses[:cut + 1], task.dt)
    followed = null_space_reference(robot, build_cost(robot, config.costs), short).q
    np.testing.assert_allclose(_poses_by_pinocchio("panda", robot, followed[-1:, robot.actuated_q]),
                               short.poses[-1:], atol=1e-6)


def test_a_limit_no_self_motion_can_hold_is_refused_naming_the_joint_and_the_time():
    robot = redres.load("panda")
    config = replace(_null_space_config(robot), limits={"acceleration": 2.0, "jerk": 3.0})
    with pytest.raises(NotWithinLimits, match=r"t = \d\.\d+ s: no self-motion holds panda_joint\d's jerk limit 3"):
        redres.plan(robot, config=config)


# ---------------------------------------------------------------- selecting the form
def test_the_form_is_chosen_by_the_config_or_the_command_line(tmp_path, capsys):
    config = tmp_path / "plan.toml"
    config.write_text('[redundancy]\nparametrisation = "null space"\n')
    with pytest.raises(ConfigError, match=r"plan.toml: \[redundancy\] parametrisation: expected one of joints, "
                                          r"null_space, found 'null space'"):
        load_config(config)
    config.write_text('[limits]\njerk = 50.0\nacceleration = 2.0\n[redundancy]\nparametrisation = "null_space"\n')
    assert load_config(config).parametrisation == "null_space"
    with pytest.raises(ConfigError, match="'null_space' is for serial arms.*'3prrr' has 3 loops"):
        redres.plan(redres.load("3prrr"), config=load_config(config))
    out = tmp_path / "panda.npz"
    assert main(["plan", "panda", "--parametrisation", "null_space", "--out", str(out)]) == 0
    assert "reference by eq. 2 (null space)" in capsys.readouterr().out
    plan = redres.Plan.load(out)
    assert plan.meta["parametrisation"] == "null_space" and plan.meta["limits"]["jerk"] == [50.0] * 7


def test_any_arm_toml_arm_plans_in_the_null_space_form_whatever_joint_it_names(tmp_path):
    """The null-space form does not use the declared redundant joint: an arm.toml naming another
    one plans the same joint path (it only names the plan's zeta columns)."""
    bundled = redres.load("xarm7")
    folder = Path(bundled.description.source).parent
    sidecar = ((folder / "arm.toml").read_text().replace('redundant = ["joint3"]', 'redundant = ["joint1"]')
               .replace('default_task = "tasks/reach.toml"', f'default_task = "{folder}/tasks/reach.toml"'))
    (tmp_path / "my_arm").mkdir()
    (tmp_path / "my_arm" / "arm.toml").write_text(sidecar)
    mine = redres.load(tmp_path / "my_arm")
    assert mine.redundant_names == ["joint1"]
    config = _null_space_config(bundled)
    ours, theirs = redres.plan(mine, config=config), redres.plan(bundled, config=config)
    np.testing.assert_allclose(ours.q, theirs.q, atol=1e-9)
    np.testing.assert_array_equal(ours.zeta[:, 0], ours.q[:, mine.redundant_q[0]])


def test_a_pose_held_at_a_kinematic_singularity_is_refused_naming_the_time():
    robot = redres.load("panda")
    upright = np.zeros(robot.model.nq)  # joints 1, 3, 5 and 7 on one vertical line
    model, frame = _pinocchio_arm("panda")
    full = pin.neutral(model)
    jacobian = pin.computeFrameJacobian(model, model.createData(), full, frame, pin.ReferenceFrame.LOCAL)
    assert np.linalg.matrix_rank(jacobian[:, :7], tol=1e-9) < 6  # singular, by Pinocchio
    pose = robot.pose(upright)
    with pytest.raises(PoseUnreachable, match=r"t = 1\.2500 s: the arm is at a kinematic singularity .*cannot be "
                                              r"held") as error:
        project_onto_task(robot, upright[None], pose[None], np.array([1.25]))
    assert error.value.time == 1.25
