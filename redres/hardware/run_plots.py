"""Plots of a run log (PNG): reference against measured joints, and the platform pose both
give by forward kinematics (the paper's figure 10). Needs matplotlib (the ``plots`` extra)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..exceptions import RedresError
from ..plots import _save, plt

POSE_POINTS = 200
"""Log rows at most that the pose plot solves the forward kinematics at."""


def plot_run(log: dict, names: list[str], robot, folder: Path) -> list[Path]:
    """Write ``run_joints.png`` and ``run_pose.png`` into ``folder``; return their paths.

    Args:
        log: The log's arrays ``t``, ``reference``, ``measured``.
        names: The actuators (the columns).
        robot: The :class:`redres.RobotModel` (forward kinematics, task coordinates).

    Raises:
        RedresError: The folder cannot be created, or the log holds no sample.
    """
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise RedresError(f"cannot create the plot folder {folder}: {error}") from None
    t, reference, measured = log["t"], log["reference"], log["measured"]
    if not len(t):
        raise RedresError("the run log holds no sample to plot")
    figure, axes = plt.subplots(len(names), 1, figsize=(8, 1.6 * len(names)), sharex=True)
    for axis, j in zip(np.atleast_1d(axes), range(len(names))):
        axis.plot(t, reference[:, j], "--", label="reference")
        axis.plot(t, measured[:, j], label="measured")
        axis.set_ylabel(names[j], fontsize=8)
    np.atleast_1d(axes)[0].legend(fontsize=7)
    np.atleast_1d(axes)[0].set_title("joints: reference (dashed) and measured [m, rad]")
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    written = [_save(figure, folder / "run_joints.png")]

    rows = np.unique(np.linspace(0, len(t) - 1, min(POSE_POINTS, len(t))).astype(int))
    poses = {}
    for key, inputs in (("reference", reference), ("measured", measured)):
        q, values = None, []
        for row in rows:
            q = robot.forward_kinematics(inputs[row], q_guess=q)
            values.append(robot.pose(q))
        poses[key] = np.array(values)
    coordinates = robot.task_coordinates
    figure, axes = plt.subplots(len(coordinates), 1, figsize=(8, 2.2 * len(coordinates)), sharex=True)
    for k, axis in enumerate(np.atleast_1d(axes)):
        axis.plot(t[rows], poses["reference"][:, k], "--", label="reference")
        axis.plot(t[rows], poses["measured"][:, k], label="measured")
        axis.set_ylabel(f"{coordinates[k]} [{'rad' if coordinates[k].startswith('r') else 'm'}]")
    np.atleast_1d(axes)[0].legend(fontsize=7)
    np.atleast_1d(axes)[0].set_title("end-effector pose by forward kinematics: reference (dashed) and measured")
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    written.append(_save(figure, folder / "run_pose.png"))
    return written
