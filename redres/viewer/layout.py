"""Several robots side by side in one scene, and a camera that frames them."""

from __future__ import annotations

from collections.abc import Sequence

import meshcat
import meshcat.transformations as tf
import numpy as np

from ..model import RobotModel
from .colormap import DEFAULT_SCALE
from .scene import RobotScene

GAP = 0.6  # extra space between robots put side by side, as a fraction of their size


def side_by_side(robots: Sequence[RobotModel], visualizer: meshcat.Visualizer, names: Sequence[str] | None = None,
                 scale: float = DEFAULT_SCALE) -> list[RobotScene]:
    """Draw ``robots`` in a row along the world x axis, framed by the camera.

    Args:
        robots: The robots (e.g. the 3RRR and the 3PRRR variants).
        visualizer: The meshcat visualizer.
        names: Their root nodes (default: ``robot_0``, ... or ``robot`` for one).
        scale: 1/cond(A) at and above which platforms are drawn green.
    """
    if names is None:
        names = ["robot"] if len(robots) == 1 else [f"robot_{k}" for k in range(len(robots))]
    for node in ("/Grid", "/Axes", "/Background"):  # a plain white page: the robots and their markers only
        visualizer[node].set_property("visible", False)
    scenes = [RobotScene(robot, visualizer, name=name, scale=scale) for robot, name in zip(robots, names)]
    step = max(scene.size for scene in scenes) * (1.0 + GAP)
    offsets = [np.array([step * (k - 0.5 * (len(scenes) - 1)), 0.0, 0.0]) for k in range(len(scenes))]
    for scene, offset in zip(scenes, offsets):
        scene.move_to(offset)
    frame_camera(visualizer, centre=np.mean([o + scene.centre for o, scene in zip(offsets, scenes)], axis=0),
                 distance=0.9 * step * (1.0 + 0.6 * (len(scenes) - 1)))
    return scenes


def frame_camera(visualizer: meshcat.Visualizer, centre: np.ndarray, distance: float) -> None:
    """Point the camera at ``centre`` from above and in front, ``distance`` away [m]."""
    visualizer["/Cameras/default"].set_transform(tf.translation_matrix(centre))
    # the camera's own node is three.js's y-up frame: (x, y, z) there is (x, -z, y) in the world
    visualizer["/Cameras/default/rotated/<object>"].set_property("position", [0.0, distance, 0.55 * distance])
