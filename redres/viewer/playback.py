"""Trajectories in the viewer: played live in real time (or faster, slower), or recorded as a
meshcat animation (what the standalone page plays).

A trajectory is sampled at the viewer's frame rate: the frame at wall time ``s`` shows the
trajectory's configuration nearest to time ``speed * s``, so every frame is one of its
(assembled) configurations, and the last frame its last one.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from meshcat.animation import Animation

from ..exceptions import RedresError
from ..planning.plan_file import Plan
from .scene import RobotScene

FRAME_RATE = 30.0  # [frames/s] of playback and animations


@dataclass
class Trajectory:
    """Configurations to show and 1/cond(A) at each.

    Attributes:
        t: Times [s], increasing, shape (n,).
        q: Configurations, (n, nq).
        inverse_condition: 1/cond(A) per configuration, (n,).
    """

    t: np.ndarray
    q: np.ndarray
    inverse_condition: np.ndarray

    @classmethod
    def from_plan(cls, plan: Plan) -> Trajectory:
        """A plan's configurations and its inverse condition numbers of A."""
        return cls(np.asarray(plan.t, float), np.asarray(plan.q, float), np.asarray(plan.type2, float))

    @classmethod
    def from_configurations(cls, scene: RobotScene, q: np.ndarray, dt: float) -> Trajectory:
        """Configurations (n, nq) ``dt`` [s] apart; 1/cond(A) computed by the scene's robot."""
        q = np.atleast_2d(np.asarray(q, float))
        indicators = scene.robot.singularity_indicators(q)["type2"]
        return cls(dt * np.arange(len(q)), q, np.atleast_1d(indicators))


def frame_indices(t: np.ndarray, speed: float = 1.0, rate: float = FRAME_RATE) -> np.ndarray:
    """The trajectory index shown at each frame: the one nearest ``speed * frame / rate`` [s].

    Raises:
        RedresError: ``speed`` is not positive and finite.
    """
    if not np.isfinite(speed) or speed <= 0:
        raise RedresError(f"playback speed must be a positive number, got {speed}")
    duration = t[-1] - t[0]
    count = int(np.floor(duration / speed * rate + 1e-9)) + 1
    wanted = t[0] + speed * np.arange(count) / rate
    indices = np.clip(np.searchsorted(t, wanted), 0, len(t) - 1)
    before = np.clip(indices - 1, 0, len(t) - 1)
    indices = np.where(np.abs(t[before] - wanted) <= np.abs(t[indices] - wanted), before, indices)
    return np.unique(np.append(indices, len(t) - 1)) if indices[-1] != len(t) - 1 else indices


def _frames(trajectories: Sequence[Trajectory], speed: float, rate: float) -> list[np.ndarray]:
    """Per trajectory, its index at each frame of the longest; shorter ones hold their last."""
    indices = [frame_indices(tr.t, speed, rate) for tr in trajectories]
    count = max(len(i) for i in indices)
    return [np.concatenate([i, np.full(count - len(i), i[-1])]) for i in indices]


def play(scenes: Sequence[RobotScene], trajectories: Sequence[Trajectory], speed: float = 1.0,
         rate: float = FRAME_RATE) -> int:
    """Play trajectories live, each in its scene, at ``speed`` times real time; return the frames shown."""
    frames = _frames(trajectories, speed, rate)
    start = time.monotonic()
    for k in range(len(frames[0])):
        for scene, trajectory, indices in zip(scenes, trajectories, frames):
            i = indices[k]
            scene.show(trajectory.q[i], trajectory.inverse_condition[i])
        delay = start + (k + 1) / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    return len(frames[0])


def animation(scenes: Sequence[RobotScene], trajectories: Sequence[Trajectory], speed: float = 1.0,
              rate: float = FRAME_RATE) -> Animation:
    """A meshcat animation of trajectories in their scenes (one frame per 1/``rate`` s at ``speed``).

    Set it with ``visualizer.set_animation(...)``; it is then part of the standalone page.
    """
    result = Animation(default_framerate=rate)
    frames = _frames(trajectories, speed, rate)
    for k in range(len(frames[0])):
        for scene, trajectory, indices in zip(scenes, trajectories, frames):
            i = indices[k]
            with result.at_frame(scene.visualizer, k) as frame:
                scene.show(trajectory.q[i], trajectory.inverse_condition[i], target=frame)
    return result
