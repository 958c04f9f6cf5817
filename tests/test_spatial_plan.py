"""The hexapod through redres: inverse kinematics, J and det A against the closed forms of
tests/reference/hexapod_closed_form.py, the actuator limits, and a planned spatial-pose task."""

import numpy as np
import pinocchio as pin
import pytest
from reference import hexapod_closed_form as hexapod

import redres
from redres.exceptions import NotWithinLimits
from redres.planning import plan
from redres.tasks import load_task


@pytest.fixture(scope="module")
def robots():
    return {variant: redres.load("hexapod", variant=variant) for variant in ("6-UPS", "6-PUPS")}


def _task(robot, dt=None):
    return load_task(robot.description.default_task, dt=dt)


def _joint_values(robot, q, prefix):
    return np.stack([q[..., robot.model.joints[robot.model.getJointId(f"{prefix}_{i}")].idx_q]
                     for i in range(1, 7)], axis=-1)


def _check_against_closed_forms(robot, q, poses, zeta):
    """Legs, U angles, poses and loops of configurations q (N, nq) against the closed forms."""
    np.testing.assert_allclose(_joint_values(robot, q, "l"), hexapod.leg_lengths(poses, zeta), rtol=0, atol=1e-9)
    u1, u2 = hexapod.u_angles(poses, zeta)
    np.testing.assert_allclose(_joint_values(robot, q, "u1"), u1, rtol=0, atol=1e-9)
    np.testing.assert_allclose(_joint_values(robot, q, "u2"), u2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(robot.pose(q), poses, rtol=0, atol=1e-9)
    assert np.abs(robot.loop_residual(q)).max() < 1e-9


@pytest.mark.parametrize("variant", ["6-UPS", "6-PUPS"])
def test_inverse_kinematics_path_matches_the_closed_forms(robots, variant):
    robot = robots[variant]
    task = _task(robot)
    rows = np.arange(0, len(task.poses), 25)
    zeta = (np.random.default_rng(5).uniform(-0.08, 0.08, (len(rows), 6)) if variant == "6-PUPS"
            else np.zeros((len(rows), 6)))
    redundant = zeta if variant == "6-PUPS" else np.zeros((len(rows), 0))
    q = robot.inverse_kinematics_path(task.poses[rows], redundant, times=task.time[rows])
    _check_against_closed_forms(robot, q, task.poses[rows], zeta)


def _closed_form_jacobian(pose, zeta):
    """J in task coordinates from the Plücker form: the coordinates' rates are (Xdot, J_log(theta) R^T
    omega), with Pinocchio's Jlog3."""
    a, b = hexapod.singularity_matrices(pose, zeta)
    twist = np.linalg.solve(a, b)  # (Xdot, omega) per actuator rate (l, zeta)
    r = hexapod.rotation(pose[3:])
    return np.vstack([twist[:3], pin.Jlog3(r) @ r.T @ twist[3:]])


def test_jacobian_matches_the_closed_form(robots):
    """J = A^-1 B of redres in task coordinates against the Plücker form."""
    robot = robots["6-PUPS"]
    generator = np.random.default_rng(6)
    for pose in _task(robot).poses[::300]:
        zeta = generator.uniform(-0.08, 0.08, 6)
        q = robot.inverse_kinematics(pose, zeta)
        np.testing.assert_allclose(robot.jacobian(q), _closed_form_jacobian(pose, zeta), rtol=0, atol=1e-9)


def test_redundancy_derivatives_match_the_closed_form(robots):
    """dJ/dzeta_j against central differences of the Plücker J in zeta at fixed pose, and the self-motion's
    tangents V and curvatures W on the legs and U joints against first and second central differences
    of the closed-form leg lengths and U angles (each carriage moves its own leg only: the kernels skip
    the other legs' rows)."""
    robot = robots["6-PUPS"]
    pose, zeta = _task(robot).poses[300], np.array([0.05, -0.03, 0.02, 0.06, -0.04, 0.01])
    q = robot.inverse_kinematics(pose, zeta)
    maps = robot.redundancy_derivatives(q, curvatures=True)
    names = [f"{prefix}_{i}" for prefix in ("l", "u1", "u2") for i in range(1, 7)]
    columns = [robot.model.joints[robot.model.getJointId(name)].idx_v for name in names]

    def closed_form_joints(z):
        return np.concatenate([hexapod.leg_lengths(pose, z), *hexapod.u_angles(pose, z)])

    h = 1e-4
    for j in range(6):
        step = h * np.eye(6)[j]
        central = (_closed_form_jacobian(pose, zeta + step) - _closed_form_jacobian(pose, zeta - step)) / (2 * h)
        np.testing.assert_allclose(maps.derivatives[j], central, rtol=0, atol=1e-6 * np.abs(central).max())
        tangent = (closed_form_joints(zeta + step) - closed_form_joints(zeta - step)) / (2 * h)
        np.testing.assert_allclose(maps.tangents[columns, j], tangent, rtol=0, atol=1e-7)
        for i in range(6):
            other = h * np.eye(6)[i]
            second = (closed_form_joints(zeta + step + other) - closed_form_joints(zeta + step - other)
                      - closed_form_joints(zeta - step + other) + closed_form_joints(zeta - step - other)) / (4 * h * h)
            np.testing.assert_allclose(maps.curvatures[columns, i, j], second, rtol=0, atol=3e-6)


def test_det_a_changes_sign_where_the_closed_form_does(robots):
    """Along the default task the 6-UPS's det A changes sign at the same steps as the Plücker
    matrix's (Fichter's singularity, turned ~90 deg about the vertical)."""
    robot = robots["6-UPS"]
    task = _task(robot)
    q = robot.inverse_kinematics_path(task.poses, np.zeros((len(task.poses), 0)), times=task.time)
    ours = np.flatnonzero(np.diff(np.sign(robot.singularity_indicators(q)["det_a"])))
    reference = np.flatnonzero(np.diff(np.sign(np.linalg.det(hexapod.singularity_matrices(task.poses)[0]))))
    assert len(reference) == 2
    np.testing.assert_array_equal(ours, reference)


def test_inverse_kinematics_refuses_a_leg_past_its_limit(robots):
    """A pose that needs leg 1 longer than 0.62 m: an error naming the joint (and the time on a path),
    never a configuration outside the limits."""
    robot = robots["6-UPS"]
    pose = np.array([0.0, 0.0, 0.21, 0.0, 0.0, 0.0])  # 0.61 m high: every leg ~0.632 m
    assert hexapod.leg_lengths(pose).min() > hexapod.L_LIMITS[1]
    with pytest.raises(NotWithinLimits, match="'l_1'") as caught:
        robot.inverse_kinematics(pose)
    assert caught.value.joint == "l_1" and caught.value.upper == pytest.approx(hexapod.L_LIMITS[1])
    poses = np.linspace(np.zeros(6), pose, 11)
    times = np.linspace(0.0, 1.0, 11)
    first = int(np.argmax(hexapod.leg_lengths(poses).max(axis=1) > hexapod.L_LIMITS[1]))
    with pytest.raises(NotWithinLimits, match=f"t = {times[first]:.4f} s") as caught:
        robot.inverse_kinematics_path(poses, np.zeros((11, 0)), times=times)
    assert caught.value.time == pytest.approx(times[first])
    _, reached = robot.solve_inverse_kinematics(poses, np.zeros((11, 0)), np.tile(robot.q_home, (11, 1)),
                                                robot.home_mode)
    np.testing.assert_array_equal(reached, hexapod.leg_lengths(poses).max(axis=1) <= hexapod.L_LIMITS[1])


_TILTED = np.array([-0.17, 0.26, -0.07, 0.63, 0.71, -0.24])
"""A pose at which the 6-UPS's legs are within their stroke but U joint u2_6 is at 54.7 deg (limit 50)."""


def _tilt_path():
    poses = np.linspace(0.5 * _TILTED, _TILTED, 51)
    return poses, np.linspace(0.0, 1.0, 51)


def test_passive_joints_with_limits_are_held(robots):
    """Every U joint and platform joint of the hexapod has limits in its description: the inverse
    kinematics holds them beside the actuators'; the U joints' are the closed form's +-50 deg."""
    robot = robots["6-PUPS"]
    limited = robot.limited_joints
    assert limited.names[:12] == tuple(robot.actuated_names)
    assert set(limited.names[12:]) == set(robot.passive_names) and set(limited.kinds[12:]) == {"passive"}
    for name, lower, upper in zip(limited.names, limited.lower, limited.upper):
        if name.startswith("u"):
            assert (lower, upper) == pytest.approx((-hexapod.U_MAX, hexapod.U_MAX))


def test_inverse_kinematics_refuses_a_u_joint_past_its_limit(robots):
    """A path along which the closed form drives u2_6 past 50 deg, the legs staying within their stroke:
    refused naming the U joint and the first time past the limit, never a configuration outside it."""
    robot = robots["6-UPS"]
    poses, times = _tilt_path()
    u1, u2 = hexapod.u_angles(poses)
    legs = hexapod.leg_lengths(poses)
    assert legs.min() > hexapod.L_LIMITS[0] and legs.max() < hexapod.L_LIMITS[1]
    past = (np.abs(u1) > hexapod.U_MAX) | (np.abs(u2) > hexapod.U_MAX)
    first = int(np.argmax(past.any(axis=1)))
    assert 0 < first and np.flatnonzero(past[first]).tolist() == [5] and np.abs(u1[first]).max() < hexapod.U_MAX
    with pytest.raises(NotWithinLimits, match=f"t = {times[first]:.4f} s: .*passive joint 'u2_6'") as caught:
        robot.inverse_kinematics_path(poses, np.zeros((len(poses), 0)), times=times)
    assert caught.value.joint == "u2_6" and caught.value.time == pytest.approx(times[first])
    assert caught.value.value == pytest.approx(u2[first, 5], abs=1e-9) and caught.value.upper == pytest.approx(
        hexapod.U_MAX)
    with pytest.raises(NotWithinLimits, match="'u2_6'"):
        robot.inverse_kinematics(_TILTED)
    _, reached = robot.solve_inverse_kinematics(poses, np.zeros((len(poses), 0)), np.tile(robot.q_home, (51, 1)),
                                                robot.home_mode)
    np.testing.assert_array_equal(reached, ~past.any(axis=1))


def test_a_task_past_a_u_joint_limit_is_refused_by_plan(robots, tmp_path):
    """The same path as a task file: ``plan`` refuses it naming the joint and the time."""
    path = tmp_path / "tilt.toml"
    start, end = 0.5 * _TILTED, _TILTED
    path.write_text('coordinates = ["x", "y", "z", "rx", "ry", "rz"]\ndt = 0.01\n'
                    f"poses = [{start.tolist()}, {end.tolist()}]\ndurations = [1.0]\n")
    task = load_task(path)
    past = np.abs(np.stack(hexapod.u_angles(task.poses))).max(axis=(0, 2)) > hexapod.U_MAX
    first = int(np.argmax(past))
    with pytest.raises(NotWithinLimits, match=f"t = {task.time[first]:.4f} s: .*'u2_6'"):
        plan(robots["6-UPS"], task)


def test_rotation_vector_of_pi_is_refused(robots):
    with pytest.raises(ValueError, match="below pi"):
        robots["6-UPS"].inverse_kinematics([0.0, 0.0, 0.0, 0.0, 0.0, 3.2])


def _check_plan(robot, result, task):
    zeta = result.zeta
    _check_against_closed_forms(robot, result.q, task.poses, zeta)
    assert result.meta["loop_residual"] < 1e-9
    actuated = result.actuated
    lower, upper = robot.lower[robot.actuated_q], robot.upper[robot.actuated_q]
    assert np.all(actuated >= lower) and np.all(actuated <= upper)
    assert np.abs(hexapod.u_angles(task.poses, zeta)).max() < hexapod.U_MAX
    det = np.linalg.det(hexapod.singularity_matrices(task.poses, zeta)[0])
    assert np.all(det / det[0] > 0)  # the redundant hexapod avoids the 6-UPS's type-II singularity


@pytest.mark.slow
def test_plan_a_spatial_pose_task(robots):
    """The default turn task at 10 ms: legs, U angles, loops (1e-9) against the closed forms, every
    actuator within its limits, det A of one sign along the plan."""
    robot = robots["6-PUPS"]
    task = _task(robot, dt=0.01)
    result = plan(robot, task)
    assert result.q.shape == (len(task.poses), robot.model.nq)
    _check_plan(robot, result, task)


@pytest.mark.slow
def test_plan_the_default_task(robots):
    robot = robots["6-PUPS"]
    task = _task(robot)
    _check_plan(robot, plan(robot, task), task)


def test_a_task_turning_past_pi_is_refused_naming_the_time(robots, tmp_path):
    from redres.exceptions import ConfigError

    path = tmp_path / "too_far.toml"
    path.write_text('coordinates = ["x", "y", "z", "rx", "ry", "rz"]\ndt = 0.1\n'
                    "poses = [[0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 4.0]]\ndurations = [1.0]\n")
    task = load_task(path)
    first = int(np.argmax(np.abs(task.poses[:, 5]) >= np.pi))
    with pytest.raises(ConfigError, match=f"t = {task.time[first]:.4f} s: the rotation vector"):
        plan(robots["6-PUPS"], task)


def test_a_leg_past_its_stroke_in_the_gradient_projection_names_the_time_and_by_how_much(tmp_path):
    """A task of an outside check: the 6-PUPS's gradient projection meets leg l_2's lower stroke
    (0.38 m) by 3e-7 m; the error gives the time, and the excess where rounding prints the limit."""
    path = tmp_path / "turn.toml"
    path.write_text('name = "turn"\ncoordinates = ["x", "y", "z", "rx", "ry", "rz"]\ndt = 0.002\n'
                    'profile = "se3_line"\nposes = [[0, 0, 0, 0, 0, 0.0], [0.04, 0.02, -0.05, 0.05, 0.12, -0.4], '
                    '[-0.03, -0.02, 0.03, 0.08, -0.1, 0.3]]\ndurations = [1.5, 1.5]\n')
    robot = redres.load("hexapod", variant="6-PUPS")
    expected = r"^t = \d+\.\d{4} s: .*'l_\d' at [\d.]+, [\d.e-]+ below its limits"
    with pytest.raises(NotWithinLimits, match=expected) as caught:
        plan(robot, task=path)
    error = caught.value
    assert error.time is not None and error.value < error.lower
    task = load_task(path)
    assert task.time[0] < error.time < task.time[-1]
    index = robot.limited_joints.names.index(error.joint)
    assert error.lower == robot.limited_joints.lower[index]
