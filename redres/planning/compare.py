"""The variant comparison: every variant of a robot planned on one task, and its summary table.

Also the type-II singularity locus of a robot over a grid of two task coordinates (the others
held), which the comparison's plots draw under the task path (:mod:`redres.plots`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..exceptions import ConfigError, RedresError
from ..model import load
from ..model.robot_model import RobotModel
from ..tasks import load_task
from .config import load_config
from .pipeline import plan
from .plan_file import Plan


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
