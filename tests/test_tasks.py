"""Tasks from TOML and CSV: quintic rest-to-rest segments, and clear errors for bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from redres.exceptions import ConfigError
from redres.tasks import load_task, quintic_segments

TOML = """
name = "demo"
coordinates = ["x", "y", "rz"]
dt = 0.002
poses = [[0.0, 0.0, 0.0], [0.05, -0.02, 0.3], [0.01, 0.03, -0.1]]
durations = [1.0, 0.5]
"""


def test_quintic_segments_rest_at_waypoints(tmp_path):
    path = tmp_path / "task.toml"
    path.write_text(TOML)
    task = load_task(path)
    assert task.stages == 750 and task.dt == 0.002
    np.testing.assert_allclose(task.time[[0, 500, 750]], [0.0, 1.0, 1.5], atol=1e-12)
    np.testing.assert_allclose(task.poses[[0, 500, 750]], [[0, 0, 0], [0.05, -0.02, 0.3], [0.01, 0.03, -0.1]],
                               atol=1e-15)
    # zero velocity and acceleration at the waypoints: the first and last step of a segment move
    # by s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 of the displacement, tau = dt / duration
    for start, end, duration in ((0, 500, 1.0), (500, 750, 0.5)):
        tau = task.dt / duration
        displacement = np.abs(task.poses[end] - task.poses[start])
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        np.testing.assert_allclose(np.abs(task.poses[start + 1] - task.poses[start]), s * displacement, atol=1e-16)
        np.testing.assert_allclose(np.abs(task.poses[end] - task.poses[end - 1]), s * displacement, atol=1e-16)
    velocity = np.gradient(task.poses, task.dt, axis=0)
    # the quintic's peak speed is 15/8 of the mean speed (s'(1/2) = 15/8)
    peak = np.abs(velocity[:501, 0]).max()
    assert peak == pytest.approx(15 / 8 * 0.05 / 1.0, rel=1e-4)


def test_csv_task_round_trip(tmp_path):
    time, poses = quintic_segments(np.array([[0.0, 0.0], [0.1, 0.2]]), np.array([0.1]), 0.01)
    path = tmp_path / "task.csv"
    path.write_text("t,x,y\n" + "\n".join(f"{t},{p[0]},{p[1]}" for t, p in zip(time, poses)))
    task = load_task(path)
    assert task.coordinates == ("x", "y") and task.dt == pytest.approx(0.01)
    np.testing.assert_allclose(task.poses, poses)


@pytest.mark.parametrize("change, message", [
    ("durations = [1.0, 0.5]", "missing field 'durations'"),
    ("dt = 0.002", "missing field 'dt'"),
    ('coordinates = ["x", "y", "rz"]', "missing field 'coordinates'"),
])
def test_missing_fields(tmp_path, change, message):
    path = tmp_path / "task.toml"
    path.write_text(TOML.replace(change, ""))
    with pytest.raises(ConfigError, match=message):
        load_task(path)


@pytest.mark.parametrize("change, replacement, message", [
    ("dt = 0.002", "dt = -0.002", "dt: expected a number > 0, found -0.002"),
    ("dt = 0.002", "dt = 0.0", "dt: expected a number > 0, found 0"),
    ("durations = [1.0, 0.5]", "durations = [1.0, 0.5003]", "not a positive multiple of dt"),
    ("durations = [1.0, 0.5]", "durations = [1.0]", "durations: expected 2 values, one per segment, found 1"),
    ("[0.01, 0.03, -0.1]]", "[0.01, 0.03]]", "poses"),
])
def test_bad_fields(tmp_path, change, replacement, message):
    path = tmp_path / "task.toml"
    path.write_text(TOML.replace(change, replacement))
    with pytest.raises(ConfigError, match=message) as error:
        load_task(path)
    assert str(path) in str(error.value)


@pytest.mark.parametrize("text, message", [
    ("t,x\n0,0\n0.1,abc\n0.2,1\n", "line 3: not a number"),
    ("t,x,y\n0,0,0\n0.1,0,nan\n0.2,1,0\n", "line 3: y is nan"),
    ("t,x,y\n0,0,0\n0.1,0,0\n0.15,1,0\n", "line 4: time step 0.05 s"),
    ("t,x,y\n0,0,0\n-0.1,0,0\n", "line 3: time step -0.1 s"),
])
def test_bad_csv_names_the_line_and_the_field(tmp_path, text, message):
    path = tmp_path / "task.csv"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_task(path)


def test_an_se3_line_follows_the_geodesic_by_pinocchios_exp3_and_log3(tmp_path):
    """Position on the line, rotation R_a exp3(s log3(R_a^T R_b)), s the quintic of tau, as rotation vectors."""
    import pinocchio as pin

    poses = [[0.0, 0.0, 0.0, 0.3, -0.2, 0.1], [0.1, -0.05, 0.02, -0.4, 0.9, 1.2], [0.05, 0.0, 0.1, 1.5, 0.2, -0.8]]
    path = tmp_path / "line.toml"
    path.write_text('coordinates = ["rz", "x", "y", "z", "rx", "ry"]\ndt = 0.01\nprofile = "se3_line"\n'
                    f"poses = {[[p[5], p[0], p[1], p[2], p[3], p[4]] for p in poses]}\ndurations = [0.5, 0.3]\n")
    task = load_task(path)
    assert task.time[-1] == pytest.approx(0.8) and len(task.time) == 81
    for index, t in enumerate(task.time):
        segment = 0 if t <= 0.5 + 1e-12 else 1
        tau = (t - (0.0, 0.5)[segment]) / (0.5, 0.3)[segment]
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        a, b = np.array(poses[segment]), np.array(poses[segment + 1])
        rotation_a, rotation_b = pin.exp3(a[3:]), pin.exp3(b[3:])
        rotation = rotation_a @ pin.exp3(s * pin.log3(rotation_a.T @ rotation_b))
        expected = np.concatenate([a[:3] + s * (b[:3] - a[:3]), pin.log3(rotation)])
        np.testing.assert_allclose(task.poses[index], expected[[5, 0, 1, 2, 3, 4]], atol=1e-12)
    # the straight line differs from the quintic per coordinate where the rotation axis turns
    quintic = load_task(_write(tmp_path / "q.toml", path.read_text().replace("se3_line", "quintic")))
    assert np.abs(quintic.poses - task.poses).max() > 1e-2


def test_an_se3_line_needs_a_spatial_pose(tmp_path):
    path = _write(tmp_path / "planar.toml", 'coordinates = ["x", "y", "rz"]\ndt = 0.01\nprofile = "se3_line"\n'
                  "poses = [[0, 0, 0], [0.1, 0, 0.2]]\ndurations = [0.1]\n")
    with pytest.raises(ConfigError, match=r"planar.toml: profile: 'se3_line' needs the coordinates"):
        load_task(path)


def _write(path, text: str):
    path.write_text(text)
    return path


def test_a_task_in_another_coordinate_order_plans_as_in_the_robots(tmp_path):
    """Coordinates are matched by name: the same poses written rz, x, y plan the same inputs."""
    import redres

    text = (Path(__file__).parent / "data" / "short_task.toml").read_text()
    shuffled = text.replace('coordinates = ["x", "y", "rz"]', 'coordinates = ["rz", "x", "y"]').replace(
        "poses = [[-0.02, -0.09, -0.0872664626], [-0.015, -0.085, -0.1]]",
        "poses = [[-0.0872664626, -0.02, -0.09], [-0.1, -0.015, -0.085]]")
    assert shuffled != text
    (tmp_path / "shuffled.toml").write_text(shuffled)
    robot = redres.load("3prrr", variant="3PRRR")
    plan = redres.plan(robot, task=Path(__file__).parent / "data" / "short_task.toml")
    again = redres.plan(robot, task=tmp_path / "shuffled.toml")
    np.testing.assert_array_equal(again.actuated, plan.actuated)
    np.testing.assert_array_equal(again.pose, plan.pose)
    with pytest.raises(ConfigError, match=r"has coordinates \['x', 'y'\]"):
        robot.check_task_coordinates(["x", "y"], "partial")
