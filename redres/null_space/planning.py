"""The plan of a serial arm in the null-space form (``[redundancy] parametrisation = "null_space"``).

eq. 2's reference (:mod:`~redres.null_space.reference`) -> the self-motion smoothed under
every joint's limits (:mod:`~redres.null_space.smoothing`) -> a :class:`~redres.Plan` whose
``zeta`` columns are the arm's declared redundant joints (read off the plan, not its parameters).
"""

from __future__ import annotations

import time

import numpy as np

from .. import __version__
from ..costs import build_cost
from ..exceptions import ConfigError
from ..model.robot_model import RobotModel
from ..planning.config import PlanningConfig
from ..planning.plan_file import Plan, array_units, configuration_columns
from ..smoothing import Weights
from ..tasks import Task
from .kinematics import TASK_TOLERANCE, check_arm, task_jacobian
from .reference import null_space_reference
from .smoothing import JointLimits, differences, smooth_self_motion


def joint_limits(robot: RobotModel, config: PlanningConfig) -> JointLimits:
    """Every actuated joint's limits: positions and (by default) velocities from the description,
    ``[limits]`` of the config for the rest (a number: every joint; a list: one per actuated joint)."""
    names = list(robot.actuated_names)
    none = np.full(len(names), np.inf)
    velocity, acceleration, jerk = (config.limit(key, names) for key in ("velocity", "acceleration", "jerk"))
    return JointLimits(robot.lower[robot.actuated_q].copy(), robot.upper[robot.actuated_q].copy(),
                       robot.velocity_limit[robot.actuated_v].copy() if velocity is None else velocity,
                       none if acceleration is None else acceleration, none if jerk is None else jerk)


def plan_null_space(robot: RobotModel, task: Task, config: PlanningConfig) -> Plan:
    """Plan ``robot`` (a serial arm) along ``task`` in the null-space form.

    Raises:
        ConfigError: The robot is not a serial arm.
        PoseUnreachable: A pose out of reach, or a kinematic singularity on the path (naming the time).
        NotWithinLimits: A joint's limit that no self-motion holds (naming the joint and the time).
    """
    check_arm(robot)
    weights = Weights(**{**Weights.paper().__dict__, **config.smoothing})
    for key in ("cr", "ca"):
        if np.unique(np.asarray(getattr(weights, key), dtype=float)).size != 1:
            raise ConfigError(f"{config.source or 'config'}: [smoothing] {key}: the null-space form weighs every "
                              f"joint alike: give one number, found {getattr(weights, key)!r}")
    limits = joint_limits(robot, config)
    timing: dict[str, float] = {}
    start = time.perf_counter()
    cost = build_cost(robot, config.costs, config.cost_options)
    reference = null_space_reference(robot, cost, task)
    timing["gradient_projection"] = time.perf_counter() - start
    start = time.perf_counter()
    smoothed = smooth_self_motion(robot, reference.q, reference.least_motion, task.poses, task.time,
                                  float(np.ravel(weights.cr)[0]), float(np.ravel(weights.ca)[0]), limits)
    timing["smoothing"] = time.perf_counter() - start
    path = smoothed.q
    values = task_jacobian(robot, path)[0]
    path_error = float(np.abs(robot.equations.task.error(values, task.poses)).max())
    a_matrices = robot.singularity_matrices(path)[0]
    singular = np.linalg.svd(a_matrices, compute_uv=False)
    rates = differences(path[:, robot.redundant_q], task.dt)
    n = task.stages
    units = array_units(robot)
    joint = units["actuated"]
    units["limits"] = {"position": joint, **{key: [f"{u}/{order}" for u in joint] for key, order in
                                             (("velocity", "s"), ("acceleration", "s^2"), ("jerk", "s^3"))}}
    meta = {
        "robot": robot.name, "variant": robot.variant, "task": task.name, "task_source": task.source,
        "dt": task.dt, "redres_version": __version__, "parametrisation": "null_space",
        "redundant_names": robot.redundant_names, "task_coordinates": robot.task_coordinates,
        "weights": {"costs": config.costs, "cr": weights.cr, "ca": weights.ca},
        "limits": {"joints": list(robot.actuated_names), "position": [limits.lower.tolist(), limits.upper.tolist()],
                   **{key: [float(v) if np.isfinite(v) else None for v in getattr(limits, key)]
                      for key in ("velocity", "acceleration", "jerk")}},
        "working_mode": list(robot.home_mode), "working_mode_blocks": [list(b.joints) for b in robot.mode_blocks],
        "gradient_projection": {"parametrisation": "null_space", "tolerance": TASK_TOLERANCE,
                                "accuracy": config.accuracy, "knots": reference.knots, "error": 0.0,
                                "residual": path_error},
        "smoothing": {"method": "null_space_qp", "asked": config.method, "cost": smoothed.cost,
                      "iterations": smoothed.iterations, "qps": smoothed.qps, "fallback": None,
                      "active_fraction": 0.0},
        "loop_residual": 0.0, "timing": timing, "config_source": config.source, "units": units,
    }
    return Plan(t=task.time, pose=task.poses, zeta_ref=reference.q[:, robot.redundant_q],
                zeta=path[:, robot.redundant_q], zeta_vel=rates["velocity"][2:n + 3],
                zeta_acc=rates["acceleration"][1:n + 2], jerk=rates["jerk"][1:n + 1],
                actuated=path[:, robot.actuated_q], actuated_names=list(robot.actuated_names), q=path,
                type2=singular[:, -1] / singular[:, 0], det_a=np.linalg.det(a_matrices),
                q_names=configuration_columns(robot.model)[0], meta=meta)
