"""Plots of plans and of variant comparisons (PNG, matplotlib's Agg backend).

``plot_plan`` draws one plan; ``plot_comparison`` draws a
:class:`~redres.planning.compare.Comparison` (every variant of a robot planned on one task): its
table, the task path over the type-II singularity loci, zeta_r against zeta, the other
actuators and the inverse condition number of A. The plots name each joint and coordinate by
the robot's own names, with their units.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .exceptions import RedresError  # noqa: E402
from .planning.compare import Comparison, singularity_grid  # noqa: E402
from .planning.plan_file import Plan, write_atomically  # noqa: E402


def _save(figure: Figure, path: Path) -> Path:
    """Save a figure atomically (temporary file, then rename)."""
    temporary = path.with_name(f".{path.name}.tmp.png")
    figure.savefig(temporary, dpi=110, bbox_inches="tight")
    plt.close(figure)
    os.replace(temporary, path)
    return path


def _make_folder(folder: Path) -> None:
    """Create the plot folder.

    Raises:
        RedresError: It cannot be created.
    """
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise RedresError(f"cannot create the plot folder {folder}: {error}") from None


def _per_second(unit: str, power: int) -> str:
    """``unit`` per second to ``power`` (m/s, rad/s², ...)."""
    return unit + ("/s" if power == 1 else f"/s{'²³'[power - 2]}")


def _redundant_panels(plan: Plan, units: Mapping[str, str]) -> Figure:
    names = plan.meta.get("redundant_names", [])
    unit = "/".join(sorted({units.get(name, "m or rad") for name in names}))
    figure, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for j, name in enumerate(names):
        line, = axes[0].plot(plan.t, plan.zeta[:, j], label=f"{name}")
        axes[0].plot(plan.t, plan.zeta_ref[:, j], "--", color=line.get_color(), label=f"{name} reference")
        axes[1].plot(plan.t, plan.zeta_vel[:, j], color=line.get_color())
        axes[2].plot(plan.t, plan.zeta_acc[:, j], color=line.get_color())
    axes[0].set_ylabel(f"position [{unit}]")
    axes[1].set_ylabel(f"velocity [{_per_second(unit, 1)}]")
    axes[2].set_ylabel(f"acceleration [{_per_second(unit, 2)}]")
    axes[2].set_xlabel("t [s]")
    axes[0].legend(fontsize=7, ncol=2)
    axes[0].set_title("redundant joints: gradient-projection reference (dashed) and smoothed plan")
    return figure


def limits_figure(plan: Plan, limits: Mapping[str, tuple[float, float]]) -> Figure:
    """Each actuator's position within its limits, (q - lower) / (upper - lower), over time."""
    figure, axis = plt.subplots(figsize=(8, 4))
    for j, name in enumerate(plan.actuated_names):
        lower, upper = limits.get(name, (-np.inf, np.inf))
        if np.isfinite(lower) and np.isfinite(upper):  # a joint without limits is left out
            axis.plot(plan.t, (plan.actuated[:, j] - lower) / (upper - lower), label=name)
    for bound in (0.0, 1.0):
        axis.axhline(bound, color="k", lw=0.8)
    axis.set_ylabel("(q - lower) / (upper - lower)")
    axis.set_xlabel("t [s]")
    if axis.get_legend_handles_labels()[0]:
        axis.legend(fontsize=7, ncol=2)
    else:
        axis.text(0.5, 0.5, "no actuator has both position limits", transform=axis.transAxes, ha="center")
    axis.set_title("actuators within their position limits (0: lower, 1: upper)")
    return figure


def plot_plan(plan: Plan, folder: Path, units: Mapping[str, str] | None = None,
              limits: Mapping[str, tuple[float, float]] | None = None, loops: bool = True) -> list[Path]:
    """Write the plots of one plan into ``folder``; return their paths.

    Args:
        units: The unit of each actuated joint ("m" or "rad", e.g. from
            :attr:`RobotModel.actuated_units`); unknown ones are labelled "m or rad".
        limits: Position limits (lower, upper) of actuated joints by name [m or rad]: adds
            joint_limits.png.
        loops: False for a robot without loops (a serial arm): its A is the identity, so the
            type-II singularity plot is left out.

    Raises:
        RedresError: The folder cannot be created.
    """
    units = units or {}
    _make_folder(folder)
    written = []
    if plan.zeta.shape[1]:
        written.append(_save(_redundant_panels(plan, units), folder / "redundant_joints.png"))
    redundant = plan.meta.get("redundant_names", [])
    figure, axes = plt.subplots(2 if redundant else 1, 1, figsize=(8, 6), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for j, name in enumerate(plan.actuated_names):
        axis = axes[1] if name in redundant else axes[0]
        axis.plot(plan.t, plan.actuated[:, j], label=f"{name} [{units.get(name, 'm or rad')}]")
    axes[0].set_ylabel("the other actuators" if redundant else "actuators (no redundancy)")
    if redundant:
        axes[1].set_ylabel("redundant joints")
    axes[-1].set_xlabel("t [s]")
    for axis in axes:
        if axis.lines:
            axis.legend(fontsize=7)
    axes[0].set_title("inputs of all actuators")
    written.append(_save(figure, folder / "actuators.png"))
    if limits:
        written.append(_save(limits_figure(plan, limits), folder / "joint_limits.png"))
    if not loops:
        return written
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


def _path_axes(coordinates: list[str]) -> tuple[int, int] | None:
    """The task coordinates that the path plot draws: the first two positions (x, y, z), if any."""
    positions = [i for i, name in enumerate(coordinates) if name in ("x", "y", "z")]
    return (positions[0], positions[1]) if len(positions) >= 2 else None


def path_figure(comparison: Comparison) -> Figure | None:
    """The task path in the plane of two of its position coordinates, over the type-II singularity
    loci of the first non-redundant variant at the poses where it crosses them (None: the task has
    fewer than two position coordinates)."""
    plans, robots = comparison.plans, comparison.robots
    any_plan = next(iter(plans.values()))
    coordinates = list(any_plan.meta["task_coordinates"])
    axes = _path_axes(coordinates)
    if axes is None:
        return None
    first, second = axes
    figure, axis = plt.subplots(figsize=(7, 7))
    u, v = any_plan.pose[:, first], any_plan.pose[:, second]
    margin = 0.03  # [m]
    us = np.linspace(u.min() - margin, u.max() + margin, 41)
    vs = np.linspace(v.min() - margin, v.max() + margin, 41)
    fixed = [name for name in plans if not robots[name].redundant_names]
    if fixed:
        robot, fixed_plan = robots[fixed[0]], plans[fixed[0]]
        crossings = np.flatnonzero(np.diff(np.sign(fixed_plan.det_a)) != 0)
        held = [i for i in range(len(coordinates)) if i not in axes]
        for style, k in zip(("-", "--", ":"), crossings[:3] if len(crossings) else [0]):
            grid = singularity_grid(robot, fixed_plan.pose[k], fixed_plan.q[k], axes, us, vs)
            axis.contour(us, vs, grid, levels=[0.0], colors="r", linestyles=style)
            at = ", ".join(f"{coordinates[i]} = {fixed_plan.pose[k, i]:.3f}" for i in held)
            axis.plot([], [], "r" + style, label=f"{fixed[0]} det A = 0" + (f" at {at}" if at else ""))
        axis.plot(u[crossings], v[crossings], "kx", ms=10, label=f"{fixed[0]} crossings")
    axis.plot(u, v, "b", label="end-effector path")
    axis.set_xlabel(f"{coordinates[first]} [m]")
    axis.set_ylabel(f"{coordinates[second]} [m]")
    axis.set_aspect("equal")
    axis.legend(fontsize=7)
    axis.set_title("task path over the type-II singularity loci")
    return figure


def zeta_figure(comparison: Comparison) -> Figure:
    """The redundant joints' reference (dashed) and plan, one panel per variant."""
    plans = comparison.plans
    figure, axes = plt.subplots(len(plans), 1, figsize=(8, 2.2 * len(plans)), sharex=True, squeeze=False)
    for axis, (variant, result) in zip(axes[:, 0], plans.items()):
        units = comparison.robots[variant].actuated_units
        names = result.meta["redundant_names"]
        for j, name in enumerate(names):
            line, = axis.plot(result.t, result.zeta[:, j], label=f"{name} [{units[name]}]")
            axis.plot(result.t, result.zeta_ref[:, j], "--", color=line.get_color())
        axis.set_ylabel(f"{variant}\nzeta")
        if names:
            axis.legend(fontsize=7)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title("redundant joints: reference zeta_r (dashed) and smoothed zeta")
    return figure


def actuators_figure(comparison: Comparison) -> Figure:
    """The actuators that are not redundant (in the variants where they are not), one panel each."""
    plans, robots = comparison.plans, comparison.robots
    names: list[str] = []  # in order of first appearance
    for result in plans.values():
        names += [n for n in result.actuated_names if n not in result.meta["redundant_names"] and n not in names]
    figure, axes = plt.subplots(max(len(names), 1), 1, figsize=(8, 2.3 * max(len(names), 1)), sharex=True,
                                squeeze=False)
    for axis, name in zip(axes[:, 0], names):
        for variant, result in plans.items():
            if name in result.actuated_names and name not in result.meta["redundant_names"]:
                axis.plot(result.t, result.actuated[:, result.actuated_names.index(name)], label=variant)
        unit = next(robots[v].actuated_units[name] for v in plans if name in robots[v].actuated_units)
        axis.set_ylabel(f"{name} [{unit}]")
    axes[0, 0].legend(fontsize=7)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title("the other actuators")
    return figure


def type2_figure(comparison: Comparison) -> Figure:
    """The inverse condition number of A per variant."""
    figure, axis = plt.subplots(figsize=(8, 4))
    for variant, result in comparison.plans.items():
        axis.plot(result.t, result.type2, label=variant)
    axis.set_ylabel("1 / cond(A)")
    axis.set_xlabel("t [s]")
    axis.set_ylim(bottom=0)
    axis.legend(fontsize=7)
    axis.set_title("inverse condition number of A")
    return figure


def plot_comparison(comparison: Comparison, folder: Path) -> list[Path]:
    """Write the table and the plots of a variant comparison into ``folder``; return their paths.

    The table (``compare.txt``, see :meth:`Comparison.table`), :func:`path_figure` (``path_loci.png``,
    when the task has two position coordinates), :func:`zeta_figure` (``zeta.png``),
    :func:`actuators_figure` (``theta.png``) and :func:`type2_figure` (``type2.png``).

    Raises:
        RedresError: The folder or the table cannot be written.
    """
    _make_folder(folder)
    table = folder / "compare.txt"
    text = ("\n".join(comparison.table()) + "\n").encode()
    write_atomically(table, lambda stream: stream.write(text),
                     lambda error: RedresError(f"cannot write {table}: {error}"))
    written = [table]
    path = path_figure(comparison)
    if path is not None:
        written.append(_save(path, folder / "path_loci.png"))
    for figure, name in ((zeta_figure(comparison), "zeta.png"), (actuators_figure(comparison), "theta.png"),
                         (type2_figure(comparison), "type2.png")):
        written.append(_save(figure, folder / name))
    return written
