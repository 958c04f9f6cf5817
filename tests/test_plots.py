"""The variant comparison and its plots for robots other than the 3PRRR: named by each robot's own
coordinates and actuators (the five-bar: x, y and two motors, no angle), and the singularity locus
grid against the inverse kinematics pose by pose."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest

import redres
from redres.planning.compare import Comparison, singularity_grid
from redres.plots import actuators_figure, limits_figure, path_figure, plot_comparison, zeta_figure
from redres.tasks import Task, quintic_segments

from bundled import load_variant


@pytest.fixture(scope="module")
def five_bar_comparison() -> Comparison:
    robot = redres.load("five_bar")
    start = robot.pose(robot.q_home)
    time, poses = quintic_segments(np.array([start, start + [0.02, -0.01]]), np.array([0.2]), 0.002)
    result = redres.plan(robot, Task("short", ("x", "y"), time, poses, 0.002))
    return Comparison("five_bar", {"bar": result}, {"bar": robot})


def test_comparison_plots_name_the_robots_own_coordinates_and_actuators(five_bar_comparison, tmp_path) -> None:
    robot = five_bar_comparison.robots["bar"]
    figure = actuators_figure(five_bar_comparison)
    assert [axis.get_ylabel() for axis in figure.axes] == [f"{name} [rad]" for name in robot.actuated_names]
    plt.close(figure)
    figure = path_figure(five_bar_comparison)
    assert figure is not None
    assert (figure.axes[0].get_xlabel(), figure.axes[0].get_ylabel()) == ("x [m]", "y [m]")
    plt.close(figure)
    written = plot_comparison(five_bar_comparison, tmp_path)
    assert [p.name for p in written] == ["compare.txt", "path_loci.png", "zeta.png", "theta.png", "type2.png"]
    assert (tmp_path / "compare.txt").read_text().splitlines()[1].split()[:2] == ["bar", "0"]


def test_redundant_joints_are_labelled_with_their_units() -> None:
    robot = load_variant("PRRR+2RRR")
    time, poses = quintic_segments(np.array([[0.0, 0.0, 0.0], [0.01, -0.01, 0.05]]), np.array([0.2]), 0.002)
    result = redres.plan(robot, Task("short", ("x", "y", "rz"), time, poses, 0.002))
    figure = zeta_figure(Comparison("3prrr", {"PRRR+2RRR": result}, {"PRRR+2RRR": robot}))
    assert [text.get_text() for text in figure.axes[0].get_legend().get_texts()] == ["zeta_1 [m]"]
    plt.close(figure)


def test_singularity_grid_matches_the_inverse_kinematics_pose_by_pose() -> None:
    robot = load_variant("3RRR")
    pose = robot.pose(robot.q_home)
    xs, ys = pose[0] + np.linspace(-0.02, 0.02, 4), pose[1] + np.linspace(-0.02, 0.02, 3)
    grid = singularity_grid(robot, pose, robot.q_home, (0, 1), xs, ys)
    assert grid.shape == (3, 4) and np.isfinite(grid).all()
    for row, y in enumerate(ys):
        for column, x in enumerate(xs):
            q = robot.inverse_kinematics([x, y, pose[2]], q_guess=robot.q_home, mode=robot.home_mode)
            a_matrix = robot.singularity_matrices(q)[0]
            assert grid[row, column] == pytest.approx(np.linalg.det(a_matrix), rel=1e-9)


def test_an_arm_plan_plots_its_joint_limits_and_no_type2_singularity(tmp_path) -> None:
    from redres.cli import main

    assert main(["plan", "panda", "--out", str(tmp_path / "plan.npz"), "--plots", str(tmp_path / "plots")]) == 0
    written = sorted(path.name for path in (tmp_path / "plots").iterdir())
    # A = I for an arm: no singularity.png
    assert written == ["actuators.png", "joint_limits.png", "redundant_joints.png"]
    plan = redres.Plan.load(tmp_path / "plan.npz")
    figure = limits_figure(plan, {"panda_joint7": (-2.8973, 2.8973)})  # the URDF's limits
    line = figure.axes[0].lines[0]
    # normalised by hand from the plan's own wrist angles: inside [0, 1], near the top at the end
    expected = (plan.actuated[:, plan.actuated_names.index("panda_joint7")] + 2.8973) / (2 * 2.8973)
    np.testing.assert_allclose(line.get_ydata(), expected)
    assert 0.9 < expected.max() < 1.0
    plt.close(figure)
