"""Angles come out on the turn nearest their guess, and paths are continuous in every angle.

A revolute joint turned by 2 pi is the same placement, so Newton from a guess far along a path can
land whole turns away: the loops close and the pose is held, but the plan would command a motor to
spin round between two samples. References here: Pinocchio's placements of the URDF's own model and
finite steps of the path, written in the test.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import redres
from redres.tasks import load_task

FOLDER = Path(__file__).parent / "data" / "gepetto_five_bar"
"""A Gepetto-style five-bar whose joints give no position limits, as theirs do (unbounded revolute joints)."""


@pytest.fixture(scope="module")
def five_bar():
    robot = redres.load(FOLDER, task_frame="effector", task_coordinates=["x", "y"])
    task = load_task(FOLDER / "task.toml")
    return robot, task


def _revolute_columns(robot) -> np.ndarray:
    model = robot.model
    return np.array([model.joints[i].idx_q for i in range(1, model.njoints)
                     if model.joints[i].shortname() in ("JointModelRX", "JointModelRY", "JointModelRZ")])


def _effector(robot, q: np.ndarray) -> np.ndarray:
    """The effector's position by Pinocchio on the URDF's own model (joints matched by name)."""
    model = pin.buildModelFromUrdf(str(FOLDER / "robot.urdf"))
    data = model.createData()
    out = []
    for row in np.atleast_2d(q):
        urdf_q = np.zeros(model.nq)
        for name in list(model.names)[1:]:
            ours = robot.model.joints[robot.model.getJointId(name)].idx_q
            urdf_q[model.joints[model.getJointId(name)].idx_q] = row[ours]
        pin.framesForwardKinematics(model, data, urdf_q)
        out.append(data.oMf[model.getFrameId("effector")].translation.copy())
    return np.array(out)


def test_the_robot_has_unbounded_revolute_joints(five_bar):
    robot, _ = five_bar
    columns = _revolute_columns(robot)
    assert len(columns) >= 4 and set(columns) <= set(robot.angle_q)
    assert np.all(np.isinf(robot.lower[columns])) and np.all(np.isinf(robot.upper[columns]))


def test_a_path_from_guesses_whole_turns_away_is_the_continuous_path(five_bar):
    robot, task = five_bar
    path = robot.inverse_kinematics_path(task.poses, np.zeros((len(task.poses), 0)), times=task.time)
    columns = _revolute_columns(robot)
    turns = np.random.default_rng(3).integers(-3, 4, (len(path), len(columns)))
    guesses = path.copy()
    guesses[:, columns] += 2.0 * np.pi * turns  # the same placements, each step on other turns
    again = robot.inverse_kinematics_path(task.poses, np.zeros((len(task.poses), 0)), times=task.time,
                                          q_guess=guesses)
    np.testing.assert_allclose(again, path, atol=1e-9)
    assert np.abs(np.diff(again, axis=0)).max() < 0.1  # no sample-to-sample spin
    np.testing.assert_allclose(_effector(robot, again[::10])[:, :2], task.poses[::10], atol=1e-9)


def test_one_pose_comes_back_on_the_turn_of_its_guess(five_bar):
    robot, task = five_bar
    q = robot.inverse_kinematics(task.poses[5], [])
    column = _revolute_columns(robot)[0]
    guess = q.copy()
    guess[column] += 4.0 * np.pi + 0.01  # two turns on, slightly off the solution
    solved = robot.inverse_kinematics(task.poses[5], [], q_guess=guess)
    assert abs(solved[column] - (q[column] + 4.0 * np.pi)) < 1e-9
    others = np.setdiff1d(np.arange(robot.model.nq), [column])
    np.testing.assert_allclose(solved[others], q[others], atol=1e-9)
    forward = robot.forward_kinematics(robot.actuated(solved), q_guess=guess)
    assert abs(forward[column] - solved[column]) < 1e-9


def test_a_limited_angle_takes_the_turn_within_its_limits():
    """The bundled five-bar's elbows are limited (+-2 pi): from a guess a turn on, past the limit, the
    solution is the same placement on the turn within the limits."""
    robot = redres.load("five_bar")
    q = robot.q_home
    column = next(i for i in robot.angle_q if np.isfinite(robot.upper[i]) and q[i] + 2.0 * np.pi > robot.upper[i])
    guess = q.copy()
    guess[column] += 2.0 * np.pi  # the same placement, past the limit
    solved = robot.inverse_kinematics(robot.pose(q), robot.redundant(q), q_guess=guess)
    np.testing.assert_allclose(solved, q, atol=1e-9)


def test_nearest_turns_against_a_search_over_turns():
    """Random angles, references and limits: the turn chosen is the nearest within the limits, found
    here by trying every turn from -6 to 6 (an angle with none within the limits is left)."""
    from redres.model.turns import nearest_turns

    rng = np.random.default_rng(7)
    count = 2000
    q, reference = rng.uniform(-30, 30, count), rng.uniform(-10, 10, count)
    lower = np.where(rng.random(count) < 0.5, -np.inf, rng.uniform(-8, 2, count))
    floor = np.where(np.isfinite(lower), lower, -8.0)
    upper = np.where(rng.random(count) < 0.5, np.inf, floor + rng.uniform(0.5, 9, count))
    got = nearest_turns(q, reference, np.arange(count), lower, upper)
    for i in range(count):
        candidates = q[i] + 2.0 * np.pi * np.arange(-12, 13)
        inside = candidates[(candidates >= lower[i]) & (candidates <= upper[i])]
        expected = inside[np.argmin(np.abs(inside - reference[i]))] if len(inside) else q[i]
        assert abs(got[i] - expected) < 1e-9


def test_a_mounted_home_lies_on_the_turns_of_its_guess(five_bar):
    """Gepetto's files leave the home to the mount, from 0: every angle of it within pi of 0."""
    robot, _ = five_bar
    assert np.abs(robot.q_home[robot.angle_q]).max() <= np.pi + 1e-12
