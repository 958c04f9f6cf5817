"""Showing robots, configurations, trajectories and plans: what ``redres view`` and a notebook call.

``show`` draws one or more robots side by side in a server's scene, each at its home, at
one configuration, along a trajectory or along a plan; trajectories are played live (at
``speed`` times real time) and set as the scene's animation, so that the standalone page
(:func:`redres.viewer.write_html`) plays them too.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import cast

import numpy as np

from ..exceptions import PlanFileError
from ..model import RobotModel
from ..planning.plan_file import Plan
from .colormap import DEFAULT_SCALE
from .layout import side_by_side
from .playback import Trajectory, animation, play
from .scene import RobotScene
from .server import ViewerServer

Motion = Plan | Trajectory | np.ndarray | None
"""What a robot shows: its home (None), a configuration (nq,), configurations (n, nq), a plan."""


def check_plan(robot: RobotModel, plan: Plan, source: str | Path = "plan") -> None:
    """Check that ``plan`` was made for ``robot`` (its name, variant and configuration size).

    Raises:
        PlanFileError: The plan is of another robot or variant (names both).
    """
    robot_of_plan, variant_of_plan = plan.meta.get("robot"), plan.meta.get("variant")
    if robot_of_plan != robot.name or (variant_of_plan or None) != (robot.variant or None):
        planned = f"{robot_of_plan}" + (f" variant {variant_of_plan}" if variant_of_plan else "")
        viewed = f"{robot.name}" + (f" variant {robot.variant}" if robot.variant else "")
        raise PlanFileError(f"{source}: a plan of robot {planned}, not of the robot viewed ({viewed})")
    if plan.q.ndim != 2 or plan.q.shape[1] != robot.model.nq:
        raise PlanFileError(f"{source}: configurations of size {plan.q.shape[-1]}, the robot has nq = "
                            f"{robot.model.nq}")


def _trajectory(scene: RobotScene, motion: Motion, dt: float) -> Trajectory | None:
    if isinstance(motion, Plan):
        check_plan(scene.robot, motion)
        return Trajectory.from_plan(motion)
    if isinstance(motion, Trajectory):
        return motion
    if motion is None:
        return None
    motion = np.asarray(motion, dtype=float)
    if motion.ndim == 1:
        scene.show(motion)
        return None
    return Trajectory.from_configurations(scene, motion, dt)


def show(server: ViewerServer, robots: RobotModel | Sequence[RobotModel], motions: Motion | Sequence[Motion] = None,
         speed: float = 1.0, dt: float = 0.002, live: bool = True, scale: float = DEFAULT_SCALE) -> list[RobotScene]:
    """Draw robots side by side and show what each does.

    Args:
        server: A started :class:`ViewerServer`.
        robots: One robot or several (drawn in a row along x).
        motions: Per robot (or one for one robot): None (home), a configuration (nq,),
            configurations (n, nq) ``dt`` apart, a :class:`~redres.viewer.playback.Trajectory`
            or a :class:`~redres.Plan`.
        speed: Playback speed (1: real time).
        dt: Time step of configurations given as an array [s].
        live: Play trajectories in the scene now (else only set them as its animation).
        scale: 1/cond(A) at and above which platforms are drawn green.

    Returns:
        The scenes, in the order of ``robots``.

    Raises:
        PlanFileError: A plan is of another robot than the one it is shown on.
    """
    if isinstance(robots, RobotModel):
        robots, motions = [robots], [cast(Motion, motions)]
    elif motions is None:
        motions = [None] * len(robots)
    motions = cast(Sequence[Motion], motions)
    scenes = side_by_side(robots, server.visualizer, scale=scale)
    moving = []
    for scene, motion in zip(scenes, motions):
        trajectory = _trajectory(scene, motion, dt)
        if trajectory is not None:
            scene.draw_path(trajectory.q)
            moving.append((scene, trajectory))
    if moving:
        moving_scenes, trajectories = [m[0] for m in moving], [m[1] for m in moving]
        if live:
            play(moving_scenes, trajectories, speed)
        assert server.visualizer is not None  # a started server
        server.visualizer.set_animation(animation(moving_scenes, trajectories, speed), play=True)
    return scenes
