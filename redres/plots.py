"""Plots of plans (PNG, matplotlib's Agg backend) and the variant comparison.

``plot_plan`` draws one plan; ``compare_variants`` plans every variant of a robot on the
same task and writes a table and plots: the path in the plane over the type-II
singularity loci, zeta_r against zeta, theta, and the inverse condition number of A.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .exceptions import ConfigError, RedresError  # noqa: E402
from .planning.plan_file import Plan  # noqa: E402


def _save(figure, path: Path) -> Path:
    """Save a figure atomically (temporary file, then rename)."""
    temporary = path.with_name(f".{path.name}.tmp.png")
    figure.savefig(temporary, dpi=110, bbox_inches="tight")
    plt.close(figure)
    os.replace(temporary, path)
    return path


def _redundant_panels(plan: Plan):
    names = plan.meta.get("redundant_names", [])
    figure, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for j, name in enumerate(names):
        line, = axes[0].plot(plan.t, plan.zeta[:, j], label=f"{name}")
        axes[0].plot(plan.t, plan.zeta_ref[:, j], "--", color=line.get_color(), label=f"{name} reference")
        axes[1].plot(plan.t, plan.zeta_vel[:, j], color=line.get_color())
        axes[2].plot(plan.t, plan.zeta_acc[:, j], color=line.get_color())
    axes[0].set_ylabel("position [m]")
    axes[1].set_ylabel("velocity [m/s]")
    axes[2].set_ylabel("acceleration [m/s²]")
    axes[2].set_xlabel("t [s]")
    axes[0].legend(fontsize=7, ncol=2)
    axes[0].set_title("redundant joints: gradient-projection reference (dashed) and smoothed plan")
    return figure


def plot_plan(plan: Plan, folder: Path) -> list[Path]:
    """Write the plots of one plan into ``folder``; return their paths.

    Raises:
        RedresError: The folder cannot be created.
    """
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise RedresError(f"cannot create the plot folder {folder}: {error}") from None
    written = []
    if plan.zeta.shape[1]:
        written.append(_save(_redundant_panels(plan), folder / "redundant_joints.png"))
    figure, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for j, name in enumerate(plan.actuated_names):
        axis = axes[1] if name in plan.meta.get("redundant_names", []) else axes[0]
        axis.plot(plan.t, plan.actuated[:, j], label=name)
    axes[0].set_ylabel("actuated joints [rad]")
    axes[1].set_ylabel("redundant joints [m]")
    axes[1].set_xlabel("t [s]")
    for axis in axes:
        if axis.lines:
            axis.legend(fontsize=7)
    axes[0].set_title("inputs of all actuators")
    written.append(_save(figure, folder / "actuators.png"))
    figure, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    axes[0].plot(plan.t, plan.type2)
    axes[0].set_ylabel("1 / cond(A)")
    axes[0].set_ylim(bottom=0)
    axes[0].set_title("distance to type-II singularity")
    axes[1].plot(plan.t, plan.det_a)
    axes[1].axhline(0.0, color="k", lw=0.5)
    axes[1].set_ylabel("det A")
    axes[1].set_xlabel("t [s]")
    written.append(_save(figure, folder / "singularity.png"))
    return written


def _singularity_grid(robot, alpha: float, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """det A of a non-redundant robot over an (x, y) grid at angle ``alpha`` (NaN: unreachable).

    All grid points are solved at once from the pose (0, 0, alpha); the points that this
    does not reach are tried again from a reached neighbour in their row, sweeping the
    grid until no new point is reached.
    """
    x, y = np.meshgrid(xs, ys)
    poses = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, alpha)])
    none = np.zeros((len(poses), 0))
    start = robot.inverse_kinematics([0.0, 0.0, alpha])
    q, reached = robot.solve_inverse_kinematics(poses, none, np.broadcast_to(start, (len(poses), len(start))),
                                                robot.home_mode)
    while not reached.all():
        grid = reached.reshape(x.shape)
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
    return values.reshape(x.shape)


def compare_variants(robot_name: str, folder: Path, task_file: str | None = None, config_file: str | None = None,
                     progress: Callable[[str, int, int], None] | None = None) -> list[Path]:
    """Plan every variant of a bundled robot on one task; write a table and plots.

    Raises:
        ConfigError: The robot declares no variants.
        RedresError: Any planning error, naming the variant.
    """
    from .model import load
    from .planning import load_config, plan
    from .tasks import load_task

    base = load(robot_name)
    variants = base.description.variants
    if not variants:
        raise ConfigError(f"robot {robot_name!r} declares no variants (<redres><variants names=...>)")
    task = load_task(task_file) if task_file else None  # None: each variant's defaults
    config = load_config(config_file) if config_file else None
    folder.mkdir(parents=True, exist_ok=True)
    plans, robots, failures = {}, {}, {}
    for variant in variants:
        robot = load(robot_name, variant=variant)
        try:
            plans[variant] = plan(robot, task, config,
                                  progress=(lambda s, d, t, v=variant: progress(f"{v} {s}", d, t)) if progress else None)
        except RedresError as error:  # a variant that cannot be planned is reported, not fatal
            failures[variant] = str(error)
        robots[variant] = robot
    if not plans:
        raise RedresError("no variant could be planned: " + "; ".join(f"{v}: {e}" for v, e in failures.items()))
    lines = [f"{'variant':<12} {'Nr':>3} {'det A sign changes':>19} {'min 1/cond(A)':>14} "
             f"{'max |a| [m/s²]':>15} {'max |jerk|':>11} {'time [ms]':>10}"]
    for variant, message in failures.items():
        lines.append(f"{variant:<12} {len(robots[variant].redundant_names):>3} failed: {message}")
    for variant, result in plans.items():
        changes = int(np.sum(np.diff(np.sign(result.det_a)) != 0))
        acceleration = np.abs(result.zeta_acc).max(initial=0.0)
        jerk = np.abs(result.jerk).max(initial=0.0)
        total = sum(result.meta["timing"].values()) * 1e3
        lines.append(f"{variant:<12} {result.zeta.shape[1]:>3} {changes:>19} {result.type2.min():>14.4g} "
                     f"{acceleration:>15.4g} {jerk:>11.4g} {total:>10.1f}")
    table = folder / "compare.txt"
    table.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    written = [table]

    # the path in the plane over the non-redundant variant's type-II loci
    figure, axis = plt.subplots(figsize=(7, 7))
    fixed = [v for v in plans if not robots[v].redundant_names]
    any_plan = next(iter(plans.values()))
    x, y = any_plan.pose[:, 0], any_plan.pose[:, 1]
    margin = 0.03
    xs = np.linspace(x.min() - margin, x.max() + margin, 41)
    ys = np.linspace(y.min() - margin, y.max() + margin, 41)
    if fixed:
        robot = robots[fixed[0]]
        crossings = np.flatnonzero(np.diff(np.sign(plans[fixed[0]].det_a)) != 0)
        for style, k in zip(("-", "--", ":"), crossings[:3] if len(crossings) else [0]):
            grid = _singularity_grid(robot, float(any_plan.pose[k, 2]), xs, ys)
            axis.contour(xs, ys, grid, levels=[0.0], colors="r", linestyles=style)
            axis.plot([], [], "r" + style, label=f"{fixed[0]} det A = 0 at alpha = {any_plan.pose[k, 2]:.3f} rad")
        axis.plot(x[crossings], y[crossings], "kx", ms=10, label=f"{fixed[0]} crossings")
    axis.plot(x, y, "b", label="end-effector path")
    axis.set_xlabel("x [m]")
    axis.set_ylabel("y [m]")
    axis.set_aspect("equal")
    axis.legend(fontsize=7)
    axis.set_title("task path over the type-II singularity loci")
    written.append(_save(figure, folder / "path_loci.png"))

    figure, axes = plt.subplots(len(plans), 1, figsize=(8, 2.2 * len(plans)), sharex=True, squeeze=False)
    for axis, (variant, result) in zip(axes[:, 0], plans.items()):
        for j in range(result.zeta.shape[1]):
            line, = axis.plot(result.t, result.zeta[:, j], label=result.meta["redundant_names"][j])
            axis.plot(result.t, result.zeta_ref[:, j], "--", color=line.get_color())
        axis.set_ylabel(f"{variant}\nzeta [m]")
        if result.zeta.shape[1]:
            axis.legend(fontsize=7)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title("redundant joints: reference zeta_r (dashed) and smoothed zeta")
    written.append(_save(figure, folder / "zeta.png"))

    figure, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for variant, result in plans.items():
        for i, axis in enumerate(axes):
            axis.plot(result.t, result.actuated[:, i], label=variant)
    for i, axis in enumerate(axes):
        axis.set_ylabel(f"theta_{i + 1} [rad]")
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("t [s]")
    written.append(_save(figure, folder / "theta.png"))

    figure, axis = plt.subplots(figsize=(8, 4))
    for variant, result in plans.items():
        axis.plot(result.t, result.type2, label=variant)
    axis.set_ylabel("1 / cond(A)")
    axis.set_xlabel("t [s]")
    axis.set_ylim(bottom=0)
    axis.legend(fontsize=7)
    axis.set_title("inverse condition number of A")
    written.append(_save(figure, folder / "type2.png"))
    return written
