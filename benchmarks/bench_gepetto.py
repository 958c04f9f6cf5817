"""Gepetto's example-parallel-robots collection, unedited: which robots load (mobility: actuators
and idle freedoms), which plan, and the time of each.

Each robot of their ``ROBOTS`` table whose files exist is loaded from its folder with the task
frame and coordinates of :data:`ROBOTS` (their files name none), and each biped also with its
other leg's motors frozen (``fixed_joints``), then planned along a 1 s task
written from its home pose: +1 cm along each task length and +0.05 rad about each task angle,
every 10 ms. A robot that stops prints redres's one-line error instead.

Run: python benchmarks/bench_gepetto.py PATH/TO/example-parallel-robots/robots
Prints a Markdown table (load and plan times: one run each); asserts nothing.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

import redres
from redres.exceptions import RedresError

DIGIT_LEFT = "motor_hip_x_left motor_hip_z_left motor_hip_y_left motor_knee_left motor_shin1_left motor_shin2_left"
BATTOBOT_LEFT = "hipz_left hipy_left hipx_left motor_knee_left motor_ankle1_left motor_ankle2_left"

ROBOTS = [  # their name, their folder, the task frame and coordinates given on the command line, and
    # for the bipeds the other leg's motors, frozen (--fixed-joints) so that one foot is planned
    ("5bar", "5bar_linkage", "effector", "y z"),
    ("5bar3d", "5bar_linkage_iso3d", "effector", "x z"),
    ("5bar6d", "5bar_linkage_iso6d", "effector", "x z"),
    ("delta", "robot_delta", "effector", "y z"),
    ("cassie_leg", "cassie_like", "foot", "x y z rx ry"),
    ("digit_leg", "digit_like", "foot", "x y z rx ry rz"),
    ("talos_leg", "talos_like", "foot", "x y z rx ry rz"),
    ("wl16_leg", "wl16_like", "foot", "x y z rx ry rz"),
    ("digit_2legs", "digit_like_2legs", "foot", "x y z rx ry rz"),
    ("digit_2legs", "digit_like_2legs", "foot", "x y z rx ry rz", DIGIT_LEFT),
    ("digit_2legs_6D", "digit_like_2legs_6D", "foot", "x y z rx ry rz"),
    ("digit_2legs_6D", "digit_like_2legs_6D", "foot", "x y z rx ry rz", DIGIT_LEFT),
    ("battobot", "battobot_6d", "foot_left", "x y z rx ry rz"),
    ("battobot", "battobot_6d", "foot_left", "x y z rx ry rz", BATTOBOT_LEFT),  # their foot_left rides on *_right
    ("disney_leg", "disney_like", "foot", "x y z rx ry rz"),
    ("disney_2legs", "disney_robot", "left_foot", "x y z rx ry rz"),
    ("kangaroo_leg", "kangaroo_like", "foot", "x y z rx ry rz"),
    ("kangaroo_2legs", "kangaroo_like_2legs", "foot_left", "x y z rx ry rz"),
    ("talos_2legs_urdf", "true_talos_2_legs", "left_sole_link", "x y z rx ry rz"),
]


def task_file(robot: redres.RobotModel, folder: Path) -> Path:
    """A 1 s task from the home pose: +1 cm per length, +0.05 rad per angle [m, rad]."""
    start = robot.pose(robot.q_home)
    end = start + np.array([0.01 if c in ("x", "y", "z") else 0.05 for c in robot.task_coordinates])
    coordinates = ", ".join(f'"{c}"' for c in robot.task_coordinates)
    path = folder / f"{robot.name}_move.toml"
    path.write_text(f'name = "move"\ncoordinates = [{coordinates}]\ndt = 0.01\nprofile = "quintic"\n'
                    f"poses = [{start.tolist()}, {end.tolist()}]\ndurations = [1.0]\n")
    return path


def survey(robots: Path) -> None:
    print("| robot | task | fixed joints | mobility: actuators + idle | load [s] | plan [s] | result |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as scratch:
        for name, folder, frame, coordinates, *frozen in ROBOTS:
            fixed = frozen[0].split() if frozen else None
            name = f"{name} | {frame}: {coordinates} | {'other leg' if fixed else ''}"
            if not (robots / folder).is_dir():
                print(f"| {name} | | | | no folder {folder} |")
                continue
            start = time.perf_counter()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # e.g. a joint_name that names no joint: said in the result
                    robot = redres.load(robots / folder, task_frame=frame, task_coordinates=coordinates.split(),
                                        fixed_joints=fixed)
            except RedresError as error:
                print(f"| {name} | | {time.perf_counter() - start:.2f} | | {error} |")
                continue
            loaded = time.perf_counter() - start
            mobility = f"{robot.mobility.actuators} + {robot.mobility.idle}"
            start = time.perf_counter()
            try:
                plan = redres.plan(robot, task_file(robot, Path(scratch)))
            except RedresError as error:
                print(f"| {name} | {mobility} | {loaded:.2f} | | {error} |")
                continue
            print(f"| {name} | {mobility} | {loaded:.2f} | {time.perf_counter() - start:.2f} "
                  f"| planned: {len(plan.t)} samples, loop residual {plan.meta['loop_residual']:.1e}, "
                  f"min 1/cond(A) {plan.type2.min():.3g} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", type=Path, help="the robots/ folder of a clone of Gepetto/example-parallel-robots")
    survey(parser.parse_args().robots)


if __name__ == "__main__":
    main()
