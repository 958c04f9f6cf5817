"""A robot in a meshcat scene: its links, loop-cut frames, redundant strokes, task frame, path.

The links are drawn by Pinocchio's own ``MeshcatVisualizer`` (the shapes of
:mod:`redres.viewer.geometry`); :class:`RobotScene` adds, under ``<name>/markers``, a
triad at both frames of every loop cut (they coincide when the loops are closed), a triad
at the task frame, the stroke of every redundant joint (its travel between its limits,
drawn in the frame that carries it), and the end-effector path of a trajectory. The
bodies that carry the task frame (the platform) are coloured by 1/cond(A)
(:mod:`redres.viewer.colormap`). Everything is placed under the node ``<name>``, which is
offset to put several robots side by side. SI units (m, rad).
"""

from __future__ import annotations

from collections.abc import Iterable

import meshcat
import meshcat.geometry as mg
import meshcat.transformations as tf
import numpy as np
import pinocchio as pin
from pinocchio.visualize import MeshcatVisualizer

from ..model import RobotModel
from .colormap import DEFAULT_SCALE, condition_color
from .geometry import visual_model

STROKE_COLOR = 0xE08000
PATH_COLOR = 0x202020
_ARC_POINTS = 48


class RobotScene:
    """One robot drawn in a meshcat visualizer.

    Args:
        robot: The closed-chain robot.
        visualizer: A ``meshcat.Visualizer`` (e.g. ``ViewerServer().visualizer``).
        name: Root node of the robot in the scene.
        offset: Where the robot's world frame is put in the scene [m], shape (3,).
        scale: 1/cond(A) at and above which the platform is drawn green.
    """

    def __init__(self, robot: RobotModel, visualizer: meshcat.Visualizer, name: str = "robot",
                 offset: Iterable[float] = (0.0, 0.0, 0.0), scale: float = DEFAULT_SCALE):
        self.robot, self.name, self.scale = robot, name, scale
        self.visualizer = visualizer
        self.geometry = visual_model(robot)
        self._pinocchio = MeshcatVisualizer(robot.model, None, self.geometry)
        self._pinocchio.initViewer(viewer=visualizer)
        pin.forwardKinematics(robot.model, self._pinocchio.data, robot.q_home)  # loading draws this configuration
        self._pinocchio.loadViewerModel(rootNodeName=name)
        self.size, self.centre = _extent(robot)
        self.move_to(offset)
        self.platform = [self.visual_path(g.name) for g in self.geometry.geometryObjects
                         if g.parentJoint == robot.model.frames[robot.task_frame_id].parentJoint]
        self._draw_markers()
        self.show(robot.q_home)

    def move_to(self, offset: Iterable[float]) -> None:
        """Put the robot's world frame at ``offset`` in the scene [m]."""
        self.offset = np.asarray(offset, dtype=float)
        self.visualizer[self.name].set_transform(tf.translation_matrix(self.offset))

    # ------------------------------------------------------------------ paths

    def visual_path(self, geometry_name: str) -> str:
        """The scene path of a geometry object of :attr:`geometry`."""
        return f"{self.name}/visuals/{geometry_name}"

    def cut_path(self, loop: str, side: str) -> str:
        """The scene path of the triad at a loop cut's ``side`` (``parent`` or ``child``)."""
        return f"{self.name}/markers/loops/{loop}/{side}"

    @property
    def task_path(self) -> str:
        return f"{self.name}/markers/task_frame"

    def stroke_path(self, joint: str) -> str:
        return f"{self.name}/markers/strokes/{joint}"

    # ---------------------------------------------------------------- drawing

    def _draw_markers(self) -> None:
        triad = 0.15 * self.size
        self.visualizer[self.task_path].set_object(mg.triad(triad))
        for loop in self.robot.loops:
            for side in ("parent", "child"):
                self.visualizer[self.cut_path(loop.name, side)].set_object(mg.triad(0.5 * triad))
        for joint in self.robot.redundant_names:
            points = _stroke_points(self.robot, joint, 0.08 * self.size)
            self.visualizer[self.stroke_path(joint)].set_object(
                mg.Line(mg.PointsGeometry(points.T), mg.LineBasicMaterial(color=STROKE_COLOR, linewidth=4)))

    def draw_path(self, q: np.ndarray) -> None:
        """Draw the task frame's path along configurations ``q`` (N, nq)."""
        data = self.robot.model.createData()
        points = []
        for configuration in np.atleast_2d(q):
            pin.framesForwardKinematics(self.robot.model, data, configuration)
            points.append(data.oMf[self.robot.task_frame_id].translation.copy())
        self.visualizer[f"{self.name}/markers/path"].set_object(
            mg.Line(mg.PointsGeometry(np.array(points).T), mg.LineBasicMaterial(color=PATH_COLOR, linewidth=2)))

    def show(self, q: np.ndarray, inverse_condition: float | None = None, target=None) -> None:
        """Place the robot at configuration ``q`` and colour its platform.

        Args:
            q: A configuration (nq,), assembled (the loops closed).
            inverse_condition: 1/cond(A) at ``q``; computed if None.
            target: Where the transforms go: the visualizer (None) or a frame of a
                ``meshcat.animation.Animation`` (``animation.at_frame(visualizer, k)``).
        """
        target = self.visualizer if target is None else target
        if inverse_condition is None:
            inverse_condition = float(self.robot.singularity_indicators(q)["type2"])
        model, data = self.robot.model, self._pinocchio.data
        self._pinocchio.viewer = target
        try:
            self._pinocchio.display(q)
        finally:
            self._pinocchio.viewer = self.visualizer
        pin.updateFramePlacements(model, data)
        target[self.task_path].set_transform(data.oMf[self.robot.task_frame_id].homogeneous)
        for loop in self.robot.loops:
            target[self.cut_path(loop.name, "parent")].set_transform(data.oMf[loop.parent_frame].homogeneous)
            target[self.cut_path(loop.name, "child")].set_transform(data.oMf[loop.child_frame].homogeneous)
        for joint in self.robot.redundant_names:
            index = model.getJointId(joint)
            carrier = data.oMi[model.parents[index]] * model.jointPlacements[index]
            target[self.stroke_path(joint)].set_transform(carrier.homogeneous)
        color = condition_color(inverse_condition, self.scale)
        for path in self.platform:
            if isinstance(target, meshcat.Visualizer):
                target[path].set_property("color", [*color.tolist(), 1.0])
            else:  # an animation frame: a track of the mesh's material colour
                target[path].set_property("material.color", "color", color.tolist())


def _extent(robot: RobotModel) -> tuple[float, np.ndarray]:
    """The spread of the robot's frames at home [m] (0.1 m if it has none), and their centre."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_home)
    origins = np.array([placement.translation for placement in data.oMf])
    spread = float(np.max(np.ptp(origins, axis=0)))
    centre = 0.5 * (origins.min(axis=0) + origins.max(axis=0))
    return (spread if spread > 1e-9 else 0.1), centre


def _stroke_points(robot: RobotModel, joint: str, radius: float) -> np.ndarray:
    """Points (n, 3) of a 1-DOF joint's travel between its limits, in the frame that carries it [m]:
    the segment a prismatic joint's origin runs along, the arc a point at ``radius`` on a
    revolute joint's body sweeps."""
    model = robot.model
    index = model.getJointId(joint)
    joint_model = model.joints[index]
    lower, upper = robot.lower[joint_model.idx_q], robot.upper[joint_model.idx_q]
    data = joint_model.createData()

    def motion(value: float) -> pin.SE3:
        q = pin.neutral(model)
        q[joint_model.idx_q] = value
        joint_model.calc(data, q)
        return data.M

    unit = motion(1.0)
    start = np.zeros(3)
    if np.linalg.norm(unit.translation) < 1e-12:  # a revolute joint: sweep a point off its axis
        axis = pin.log3(unit.rotation)
        start = np.cross(axis, np.eye(3)[np.argmin(np.abs(axis))])
        start *= radius / np.linalg.norm(start)
    values = np.linspace(lower, upper, 2 if not start.any() else _ARC_POINTS)
    return np.array([motion(v) * start for v in values])
