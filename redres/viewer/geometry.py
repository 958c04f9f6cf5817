"""The shapes a robot is drawn with: its description's visuals, simple shapes where it has none.

The visuals come from the URDF text through Pinocchio's geometry parser, bound to the
robot's own Pinocchio model (so the cut frames that redres adds are there too). A body
(a Pinocchio joint's rigid body, fixed links merged) with no visual gets a sphere at its
joint and a cylinder to each joint and loop-cut frame it carries, so a description without
any visual still shows its mechanism. The tree joints of the task (virtual joints that
only place the end-effector) get no shapes. Lengths in metres.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from ..exceptions import DescriptionError
from ..model import RobotModel

FALLBACK_COLOR = np.array([0.35, 0.55, 0.80, 1.0])
"""RGBA of the simple shapes drawn for bodies without visuals."""


def visual_model(robot: RobotModel) -> pin.GeometryModel:
    """The geometry model to draw ``robot`` with (visuals, plus simple shapes where there are none).

    Raises:
        DescriptionError: A visual's mesh file cannot be found or read (names the file).
    """
    source = robot.description.source
    package_dirs = [str(source.parent), str(source.parent.parent)] if source else []
    try:
        geometry = pin.buildGeomFromUrdfString(robot.model, robot.description.urdf, pin.GeometryType.VISUAL,
                                               package_dirs=package_dirs)
    except (RuntimeError, ValueError) as error:
        raise DescriptionError(f"cannot read the visuals: {error}", file=str(source) if source else None) from None
    drawn = {g.parentJoint for g in geometry.geometryObjects}
    skipped = {robot.model.getJointId(name) for name in robot.task_joint_names}
    radius = 0.02 * _size(robot)
    for joint in range(1, robot.model.njoints):
        if joint not in drawn and joint not in skipped:
            for shape in _fallback_shapes(robot.model, joint, radius):
                geometry.addGeometryObject(shape)
    return geometry


def _size(robot: RobotModel) -> float:
    """The spread of the joints' origins at home [m] (0.1 m for a robot with no extent)."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.q_home)
    origins = np.array([placement.translation for placement in data.oMi])
    spread = float(np.max(np.ptp(origins, axis=0)))
    return spread if spread > 1e-9 else 0.1


def _fallback_shapes(model: pin.Model, joint: int, radius: float) -> list[pin.GeometryObject]:
    """A sphere at ``joint``'s origin and cylinders to the joints and frames its body carries."""
    name = model.names[joint]
    shapes = [_shape(f"{name}::sphere", joint, coal.Sphere(1.5 * radius), pin.SE3.Identity())]
    ends = [model.jointPlacements[child].translation for child in range(1, model.njoints)
            if model.parents[child] == joint]
    ends += [frame.placement.translation for frame in model.frames
             if frame.parentJoint == joint and frame.type == pin.FrameType.OP_FRAME]
    for k, end in enumerate(ends):
        length = float(np.linalg.norm(end))
        if length > 1e-9:
            placement = pin.SE3(_z_to(end / length), 0.5 * end)
            shapes.append(_shape(f"{name}::bar_{k}", joint, coal.Cylinder(radius, length), placement))
    return shapes


def _z_to(direction: np.ndarray) -> np.ndarray:
    """A rotation taking the z axis to the unit vector ``direction``."""
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), direction).matrix()


def _shape(name: str, joint: int, shape, placement: pin.SE3) -> pin.GeometryObject:
    obj = pin.GeometryObject(name, joint, placement, shape)
    obj.meshColor = FALLBACK_COLOR
    return obj
