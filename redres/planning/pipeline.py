"""The main job: from an end-effector task to the inputs of every actuator.

gradient projection (reference zeta_r) -> smoothing under limits (zeta, v, a, jerk)
-> inverse kinematics at every step (all actuators) -> a :class:`Plan`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .. import __version__
from ..costs import build_cost
from ..exceptions import ConfigError, RedresError
from ..model.robot_model import RobotModel
from ..redundancy import gradient_projection
from ..smoothing import Limits, Weights, smooth
from ..tasks import Task, load_task
from .config import PlanningConfig, load_config
from .plan_file import Plan, array_units, configuration_columns

LOOP_TOLERANCE = 1e-9
"""Largest loop-closure residual [m] accepted in a plan."""

Progress = Callable[[str, int, int], None]


def default_task(robot: RobotModel) -> Task:
    """The robot's default task (``<redres><default_task file=...>``).

    Raises:
        ConfigError: The robot declares none.
    """
    path = robot.description.default_task
    if path is None:
        raise ConfigError(f"robot {robot.name!r} has no default task: pass a task file")
    return load_task(path)


def default_config(robot: RobotModel) -> PlanningConfig:
    """The robot's planning config: ``plan.toml`` beside its description, else the defaults."""
    source = robot.description.source
    if source is not None and (Path(source).parent / "plan.toml").is_file():
        return load_config(Path(source).parent / "plan.toml")
    return PlanningConfig()


def _limits(robot: RobotModel, config: PlanningConfig) -> Limits:
    """Limits of the redundant joints: position and velocity from the description, the rest from config."""
    names = robot.redundant_names
    velocity = config.limit("velocity", names)
    return Limits(
        jerk=config.limit("jerk", names), acceleration=config.limit("acceleration", names),
        velocity=robot.velocity_limit[robot.redundant_v].copy() if velocity is None else velocity,
        position=(robot.lower[robot.redundant_q].copy(), robot.upper[robot.redundant_q].copy()),
    )


class _Stopwatch:
    """Seconds per stage."""

    def __init__(self) -> None:
        self.timing: dict[str, float] = {}

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        start = time.perf_counter()
        yield
        self.timing[name] = time.perf_counter() - start


def plan(robot: RobotModel, task: Task | str | Path | None = None, config: PlanningConfig | str | Path | None = None,
         progress: Progress | None = None) -> Plan:
    """Plan the inputs of all actuators of ``robot`` along ``task``.

    Args:
        robot: The robot (any variant; with no redundancy the plan is the inverse kinematics).
        task: The end-effector trajectory, or its file (.toml or .csv; default: the robot's
            default task).
        config: Costs, weights, limits, or their TOML file (default: :func:`default_config`).
        progress: Called as ``progress(stage, done, total)``.

    Returns:
        The :class:`Plan`; ``plan.meta["timing"]`` holds the seconds per stage.

    Raises:
        RedresError: (subclasses) unreachable poses, bad weights, limits that cannot hold,
            a failed QP stage, a change of working mode; each names where.
    """
    if task is None:
        task = default_task(robot)
    elif isinstance(task, (str, os.PathLike)):
        task = load_task(task)
    if config is None:
        config = default_config(robot)
    elif isinstance(config, (str, os.PathLike)):
        config = load_config(config)
    if not isinstance(task, Task) or not isinstance(config, PlanningConfig):
        raise ConfigError(f"plan: expected a Task (or its file) and a PlanningConfig (or its file), got "
                          f"{type(task).__name__} and {type(config).__name__}")
    task = task.in_order(robot.task_coordinates)
    robot.check_task_coordinates(task.coordinates, task.source or task.name, task.poses, task.time)
    if config.parametrisation == "null_space":  # eq. 2's general form, for serial arms
        from ..null_space.planning import plan_null_space

        return plan_null_space(robot, task, config)
    n, nr = task.stages, len(robot.redundant_names)
    weights = Weights(**{**Weights.paper().__dict__, **config.smoothing})
    limits = _limits(robot, config)
    report = (lambda stage: (lambda done, total: progress(stage, done, total))) if progress else (lambda stage: None)

    watch = _Stopwatch()
    with watch.stage("gradient_projection"):
        if nr:
            cost = build_cost(robot, config.costs, config.cost_options)
            reference = gradient_projection(robot, cost, task, tolerance=config.tolerance, accuracy=config.accuracy,
                                            progress=report("gradient projection"))
            zeta_ref = reference.zeta
        else:
            zeta_ref, reference = np.zeros((n + 1, 0)), None

    with watch.stage("smoothing"):
        if nr:
            smoothed = smooth(zeta_ref, task.dt, weights=weights, limits=limits, method=config.method,
                              names=robot.redundant_names)
            zeta, velocity, acceleration, jerk = (smoothed.position, smoothed.velocity, smoothed.acceleration,
                                                  smoothed.jerk)
            smoothing_meta = {"method": smoothed.method, "asked": config.method, "cost": float(smoothed.cost),
                              "iterations": int(smoothed.iterations), "fallback": smoothed.fallback,
                              "active_fraction": float(smoothed.active_fraction)}
        else:
            zeta, velocity, acceleration, jerk = (np.zeros((n + 1, 0)),) * 3 + (np.zeros((n, 0)),)
            smoothing_meta = {"method": None}

    with watch.stage("inverse_kinematics"):
        if reference is not None:  # start each step from the reference, moved along dq/dzeta
            path = robot.inverse_kinematics_path(task.poses, zeta, times=task.time,
                                                 q_guess=reference.configuration_guesses(zeta))
        else:
            path = robot.inverse_kinematics_path(task.poses, zeta, times=task.time)
        a_matrices = robot.singularity_matrices(path)[0]  # first: the residual's kinematics are then the same
        residual = float(np.abs(robot.loop_residual(path)).max(initial=0.0))
        if residual > LOOP_TOLERANCE:
            raise RedresError(f"loop residual {residual:.3g} m exceeds {LOOP_TOLERANCE} m along the plan")
    with watch.stage("indicators"):
        singular = np.linalg.svd(a_matrices, compute_uv=False)
        type2, det_a = singular[:, -1] / singular[:, 0], np.linalg.det(a_matrices)

    meta = {
        "robot": robot.name, "variant": robot.variant, "task": task.name, "task_source": task.source,
        "dt": task.dt, "redres_version": __version__,
        "redundant_names": robot.redundant_names, "task_coordinates": robot.task_coordinates,
        "weights": {"c1": config.costs.get("jacobian_isotropy"), "c2": config.costs.get("link_distance"),
                    "c3": config.costs.get("stroke_barrier"), "costs": config.costs,
                    "cr": weights.cr, "ca": weights.ca, "cfv": weights.cfv, "cfa": weights.cfa},
        "limits": {key: None if getattr(limits, key) is None else np.asarray(getattr(limits, key)).tolist()
                   for key in ("jerk", "acceleration", "velocity", "position")},
        "working_mode": list(robot.home_mode),
        "working_mode_blocks": [list(b.joints) for b in robot.mode_blocks],
        "gradient_projection": None if reference is None else {
            "tolerance": config.tolerance, "accuracy": config.accuracy, "knots": len(reference.knots),
            "error": reference.error, "residual": reference.residual},
        "smoothing": smoothing_meta, "loop_residual": residual, "timing": watch.timing,
        "config_source": config.source, "units": array_units(robot),
    }
    return Plan(t=task.time, pose=task.poses, zeta_ref=zeta_ref, zeta=zeta, zeta_vel=velocity,
                zeta_acc=acceleration, jerk=jerk, actuated=path[:, robot.actuated_q],
                actuated_names=list(robot.actuated_names), q=path, type2=type2, det_a=det_a,
                q_names=configuration_columns(robot.model)[0], meta=meta)
