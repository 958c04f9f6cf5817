"""The variant comparison: every variant of a robot planned on one task, and its summary table;
for a serial arm, its two redundancy parametrisations and the arm without self-motion.

Also the type-II singularity locus of a robot over a grid of two task coordinates (the others
held), which the comparison's plots draw under the task path (:mod:`redres.plots`).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError, RedresError
from ..model import load
from ..model.robot_model import RobotModel
from ..model.task_coordinates import exp3, log3
from ..tasks import Task, load_task
from .config import PlanningConfig, load_config
from .pipeline import default_config, default_task, plan
from .plan_file import Plan, write_atomically


@dataclass
class Comparison:
    """Plans of the variants of one robot on one task.

    Attributes:
        robot: The robot's name.
        plans: The plans by variant, in the robot's variant order (those that could be planned).
        robots: The loaded model of every variant.
        failures: Why a variant could not be planned, by variant.
    """

    robot: str
    plans: dict[str, Plan] = field(default_factory=dict)
    robots: dict[str, RobotModel] = field(default_factory=dict)
    failures: dict[str, str] = field(default_factory=dict)

    def table(self) -> list[str]:
        """A line per variant: its degree of redundancy, det A's sign changes, the least 1/cond(A),
        the largest redundant acceleration [m/s^2 or rad/s^2] and jerk, and the planning time [ms]."""
        lines = [f"{'variant':<12} {'Nr':>3} {'det A sign changes':>19} {'min 1/cond(A)':>14} "
                 f"{'max |a| [SI]':>15} {'max |jerk|':>11} {'time [ms]':>10}"]
        for variant, message in self.failures.items():
            lines.append(f"{variant:<12} {len(self.robots[variant].redundant_names):>3} failed: {message}")
        for variant, result in self.plans.items():
            changes = int(np.sum(np.diff(np.sign(result.det_a)) != 0))
            acceleration = np.abs(result.zeta_acc).max(initial=0.0)
            jerk = np.abs(result.jerk).max(initial=0.0)
            total = sum(result.meta["timing"].values()) * 1e3
            lines.append(f"{variant:<12} {result.zeta.shape[1]:>3} {changes:>19} {result.type2.min():>14.4g} "
                         f"{acceleration:>15.4g} {jerk:>11.4g} {total:>10.1f}")
        return lines


def compare_variants(robot_name: str, task_file: str | Path | None = None, config_file: str | Path | None = None,
                     progress: Callable[[str, int, int], None] | None = None) -> Comparison:
    """Plan every variant of a bundled robot on one task (default: each variant's own task and config).

    Raises:
        ConfigError: The robot declares no variants.
        RedresError: No variant could be planned (a variant that fails is reported in
            :attr:`Comparison.failures`).
    """
    variants = load(robot_name).description.variants
    if not variants:
        raise ConfigError(f"robot {robot_name!r} declares no variants (<redres><variants names=...>)")
    task = load_task(task_file) if task_file else None  # None: each variant's defaults
    config = load_config(config_file) if config_file else None
    comparison = Comparison(robot_name)
    for variant in variants:
        robot = load(robot_name, variant=variant)
        comparison.robots[variant] = robot
        try:
            comparison.plans[variant] = plan(robot, task, config, progress=None if progress is None
                                             else functools.partial(_prefixed, progress, variant))
        except RedresError as error:
            comparison.failures[variant] = str(error)
    if not comparison.plans:
        raise RedresError("no variant could be planned: " + "; ".join(f"{v}: {e}" for v, e in
                                                                       comparison.failures.items()))
    return comparison


def _prefixed(progress: Callable[[str, int, int], None], variant: str, stage: str, done: int, total: int) -> None:
    """``progress`` with the stage named after the variant."""
    progress(f"{variant} {stage}", done, total)


ARM_ROWS = {"joints": "form (a): joints", "null_space": "form (b): null space", "held": "no self-motion"}
"""The rows of an arm's comparison: the two parametrisations, and the redundant joints held at home."""


@dataclass
class ArmComparison:
    """An arm planned on one task in each parametrisation, and without self-motion.

    Attributes:
        robot: The arm's name. figures: Per row (:data:`ARM_ROWS`) that was planned, its
            figures (:func:`arm_figures`). refusals: Per row that was refused, (time [s] or
            None, joint or None, the message).
    """

    robot: str
    figures: dict[str, dict[str, float]] = field(default_factory=dict)
    refusals: dict[str, tuple[float | None, str | None, str]] = field(default_factory=dict)

    def table(self) -> list[str]:
        """A line per row: path errors [m, rad], the joint-limit margin [rad or m], the smallest
        manipulability, the largest joint speed, acceleration and jerk (SI), the planning time [ms]."""
        lines = [f"{'row':<22} {'pos err [m]':>11} {'rot err':>9} {'margin':>8} {'min manip':>9} "
                 f"{'max |v|':>8} {'max |a|':>8} {'max |jerk|':>10} {'time [ms]':>9}"]
        for key, title in ARM_ROWS.items():
            if key in self.figures:
                f = self.figures[key]
                lines.append(f"{title:<22} {f['position_error']:>11.2g} {f['orientation_error']:>9.2g} "
                             f"{f['margin']:>8.4f} {f['manipulability']:>9.4f} {f['velocity']:>8.4f} "
                             f"{f['acceleration']:>8.4f} {f['jerk']:>10.4g} {f['time'] * 1e3:>9.0f}")
            elif key in self.refusals:
                time, joint, message = self.refusals[key]
                where = f"at t = {time:.3f} s" if time is not None else ""
                lines.append(f"{title:<22} refused {where}{f', {joint}' if joint else ''}: {message}")
        return lines


def arm_figures(robot: RobotModel, q: np.ndarray, task: Task) -> dict[str, float]:
    """An arm's path ``q`` (n+1, nq) on ``task``: the largest position [m] and rotation [rad]
    errors of the task frame from the poses, the joint-limit margin (smallest distance of any
    joint to its limits), the smallest Yoshikawa manipulability sqrt(det(J J^T)) of the task
    frame's 6 x nv world-aligned Jacobian (Pinocchio), and the largest joint speed,
    acceleration and jerk (finite differences of the samples over dt, dt^2, dt^3)."""
    values = robot.pose(q)
    angular = np.array([name in ("rx", "ry", "rz") for name in robot.task_coordinates])
    errors = {"position_error": float(np.abs(values - task.poses)[:, ~angular].max(initial=0.0))}
    if angular.sum() == 3:
        turned = np.swapaxes(exp3(task.poses[:, angular]), 1, 2) @ exp3(values[:, angular])
        errors["orientation_error"] = float(np.linalg.norm(log3(turned), axis=1).max())
    else:
        errors["orientation_error"] = float(np.abs(values - task.poses)[:, angular].max(initial=0.0))
    joints = q[:, robot.actuated_q]
    lower, upper = robot.lower[robot.actuated_q], robot.upper[robot.actuated_q]
    data = robot.model.createData()
    manipulability = min(np.sqrt(max(np.linalg.det(j @ j.T), 0.0)) for j in (
        pin.computeFrameJacobian(robot.model, data, configuration, robot.task_frame_id,
                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED) for configuration in q))
    rates = [np.abs(np.diff(joints, order, axis=0)).max() / task.dt ** order for order in (1, 2, 3)]
    return {**errors, "margin": float(np.minimum(joints - lower, upper - joints).min()),
            "manipulability": float(manipulability), "velocity": float(rates[0]), "acceleration": float(rates[1]),
            "jerk": float(rates[2])}


def compare_arm(robot_name: str, task_file: str | Path | None = None,
                config_file: str | Path | None = None) -> ArmComparison:
    """Plan a serial arm on one task (default: its own) in both parametrisations (config: its
    own or ``config_file``, the parametrisation replaced), and follow the task with its
    redundant joints held at their home values (the inverse kinematics alone).

    Raises:
        RedresError: Neither parametrisation could be planned.
    """
    robot = load(robot_name)
    task = load_task(task_file) if task_file else default_task(robot)
    config: PlanningConfig = load_config(config_file) if config_file else default_config(robot)
    comparison = ArmComparison(robot_name)
    for form in ("joints", "null_space"):
        try:
            result = plan(robot, task, replace(config, parametrisation=form))
        except RedresError as error:
            comparison.refusals[form] = (getattr(error, "time", None), getattr(error, "joint", None), str(error))
            continue
        comparison.figures[form] = {**arm_figures(robot, result.q, task), "time": sum(result.meta["timing"].values())}
    if not comparison.figures:
        raise RedresError(f"{robot_name}: neither parametrisation could be planned: "
                          + "; ".join(message for _, _, message in comparison.refusals.values()))
    held = np.broadcast_to(robot.redundant(robot.q_home), (len(task.poses), len(robot.redundant_names)))
    try:
        start = time.perf_counter()
        path = robot.inverse_kinematics_path(task.poses, np.ascontiguousarray(held), q_start=robot.q_home,
                                             times=task.time)
        comparison.figures["held"] = {**arm_figures(robot, path, task), "time": time.perf_counter() - start}
    except RedresError as error:
        comparison.refusals["held"] = (getattr(error, "time", None), getattr(error, "joint", None), str(error))
    return comparison


def write_table(lines: list[str], folder: Path) -> Path:
    """Write a comparison's table into ``folder/compare.txt`` atomically (the folder made if missing).

    Raises:
        RedresError: The folder or the file cannot be written.
    """
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise RedresError(f"cannot create the folder {folder}: {error}") from None
    table = folder / "compare.txt"
    text = ("\n".join(lines) + "\n").encode()
    write_atomically(table, lambda stream: stream.write(text),
                     lambda error: RedresError(f"cannot write {table}: {error}"))
    return table


def singularity_grid(robot: RobotModel, pose: np.ndarray, q_start: np.ndarray, coordinates: tuple[int, int],
                     first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """det A of a non-redundant robot over a grid of two task coordinates (NaN: unreachable).

    The poses are ``pose`` with its coordinates ``coordinates`` set to the values of ``first``
    and ``second`` (the grid's columns and rows). All are solved at once from ``q_start`` (a
    closed configuration of the robot, in its home working mode); the points that this does not
    reach are tried again from a reached neighbour in their row, sweeping the grid until no new
    point is reached.

    Returns:
        det A, shape (len(second), len(first)).
    """
    a, b = np.meshgrid(first, second)
    poses = np.repeat(np.asarray(pose, dtype=float)[None], a.size, axis=0)
    poses[:, coordinates[0]], poses[:, coordinates[1]] = a.ravel(), b.ravel()
    none = np.zeros((len(poses), 0))
    q, reached = robot.solve_inverse_kinematics(poses, none, np.broadcast_to(q_start, (len(poses), len(q_start))),
                                                robot.home_mode)
    while not reached.all():
        grid = reached.reshape(a.shape)
        left = np.zeros_like(grid)
        left[:, 1:] = grid[:, :-1] & ~grid[:, 1:]
        right = np.zeros_like(grid)
        right[:, :-1] = grid[:, 1:] & ~grid[:, :-1]
        targets = np.flatnonzero((left | right).ravel())
        if not len(targets):
            break
        neighbours = np.where(left.ravel()[targets], targets - 1, targets + 1)
        q[targets], reached[targets] = robot.solve_inverse_kinematics(poses[targets], none[targets], q[neighbours],
                                                                      robot.home_mode)
        if not reached[targets].any():
            break
    values = np.full(len(poses), np.nan)
    values[reached] = np.linalg.det(robot.singularity_matrices(q[reached])[0])
    return values.reshape(a.shape)
