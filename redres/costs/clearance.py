r"""Clearance: keep the robot's collision geometry away from obstacles fixed in the world.

.. math:: H = -\sum_{k:\ d_k < d_a} \left(\frac{d_a}{d_k} - 1\right)^2

over the pairs k (each collision geometry of the robot against each obstacle) whose distance d_k [m] is
under the activation distance d_a [m] (unitless; 0 where every pair is farther than d_a,
continuous with its gradient there, -inf at contact). Distances come from Pinocchio's geometry
model of the description's ``<collision>`` elements, through coal; meshes are replaced by their
convex hulls, so that each distance is a C1 function of q. The gradient is exact: with the
witness points p_a, p_b and u = (p_b - p_a) / d,
:math:`\partial d/\partial q = u^T (J_b(p_b) - J_a(p_a))` (the point Jacobians of the two
bodies at the witness points), then through dq/dzeta at fixed pose.

Options (``[cost_options.clearance]`` of the plan's config)::

    activation = 0.1          # [m], pairs farther than this do not count
    obstacles = [             # fixed in the world; position [m], rpy [rad] (default 0)
        {shape = "sphere", radius = 0.05, position = [0.4, 0.2, 0.5]},
        {shape = "box", size = [0.2, 0.2, 0.02], position = [0.5, 0.0, 0.0], rpy = [0.0, 0.0, 0.3]},
    ]
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError
from ..model.arm_sidecar import robot_data_share
from ..model.robot_model import RobotModel
from .cost import COSTS, Cost
from .point import KinematicPoints

_OPTIONS = {"activation", "obstacles"}
_SHAPE_KEYS = {"sphere": {"radius"}, "box": {"size"}}


def _vector(obstacle: dict, key: str, length: int, where: str, default: list[float] | None = None) -> np.ndarray:
    value = obstacle.get(key, default)
    try:
        vector = np.array(value, dtype=float)
    except (TypeError, ValueError):
        vector = np.empty(0)
    if vector.shape != (length,) or not np.all(np.isfinite(vector)):
        raise ConfigError(f"{where}: '{key}' must be {length} finite numbers, found {value!r}")
    return vector


def _obstacle(obstacle: object, index: int) -> pin.GeometryObject:
    """The geometry object (fixed to the world) of the obstacle table number ``index``."""
    where = f"cost_options.clearance.obstacles[{index}]"
    if not isinstance(obstacle, dict) or obstacle.get("shape") not in _SHAPE_KEYS:
        raise ConfigError(f"{where}: an obstacle is a table with shape = {' or '.join(map(repr, _SHAPE_KEYS))}, "
                          f"found {obstacle!r}")
    shape = obstacle["shape"]
    known = _SHAPE_KEYS[shape] | {"shape", "position", "rpy"}
    if set(obstacle) - known:
        raise ConfigError(f"{where}: unknown keys {sorted(set(obstacle) - known)} for a {shape}; "
                          f"known: {sorted(known)}")
    if shape == "sphere":
        radius = obstacle.get("radius")
        if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not radius > 0:
            raise ConfigError(f"{where}: 'radius' must be a positive number [m], found {radius!r}")
        geometry = pin.hppfcl.Sphere(float(radius))
    else:
        size = _vector(obstacle, "size", 3, where)
        if not np.all(size > 0):
            raise ConfigError(f"{where}: 'size' (the box's side lengths [m]) must be positive, found {size.tolist()}")
        geometry = pin.hppfcl.Box(*size)
    placement = pin.SE3(pin.rpy.rpyToMatrix(_vector(obstacle, "rpy", 3, where, [0.0, 0.0, 0.0])),
                        _vector(obstacle, "position", 3, where))
    return pin.GeometryObject(f"obstacle_{index}", 0, 0, placement, geometry)


def _robot_geometry(robot: RobotModel) -> pin.GeometryModel:
    """The collision geometry of ``robot``'s description, meshes as their convex hulls."""
    source = robot.description.source
    directories = [str(path) for path in ([source.parent] if source else []) + [robot_data_share()] if path]
    try:
        geometry = pin.buildGeomFromUrdfString(robot.model, robot.description.urdf, pin.GeometryType.COLLISION,
                                               package_dirs=directories)
    except (RuntimeError, ValueError) as error:
        raise ConfigError(f"cost 'clearance': the collision geometry of {robot.name!r} cannot be read: "
                          f"{error}") from None
    for item in geometry.geometryObjects:
        if isinstance(item.geometry, pin.hppfcl.BVHModelBase):
            item.geometry.buildConvexRepresentation(False)
            item.geometry = item.geometry.convex
    return geometry


@COSTS.register("clearance")
class Clearance(Cost):
    """Minus the squared barriers (d_a/d - 1)^2 of the pairs closer than d_a [m] (unitless)."""

    def __init__(self, robot: RobotModel, **options):
        super().__init__(robot)
        if set(options) - _OPTIONS:
            raise ConfigError(f"cost 'clearance' takes no options {sorted(set(options) - _OPTIONS)}; "
                              f"known: {sorted(_OPTIONS)}")
        activation = options.get("activation", 0.1)
        if isinstance(activation, bool) or not isinstance(activation, (int, float)) or not 0 < activation < np.inf:
            raise ConfigError(f"cost_options.clearance.activation must be a positive distance [m], "
                              f"found {activation!r}")
        obstacles = options.get("obstacles", [])
        if not isinstance(obstacles, list):
            raise ConfigError(f"cost_options.clearance.obstacles must be a list of tables, found {obstacles!r}")
        if not obstacles:
            raise ConfigError("cost 'clearance' needs obstacles (cost_options.clearance.obstacles)")
        objects = [_obstacle(obstacle, index) for index, obstacle in enumerate(obstacles)]
        geometry = _robot_geometry(robot)
        links = geometry.ngeoms
        if not links:
            raise ConfigError(f"cost 'clearance' needs <collision> elements in the description of {robot.name!r}, "
                              "which has none")
        for item in objects:
            geometry.addGeometryObject(item)
        for obstacle in range(links, geometry.ngeoms):
            for link in range(links):
                geometry.addCollisionPair(pin.CollisionPair(link, obstacle))
        self.activation = float(activation)
        self.geometry = geometry
        self.model, self.data = robot.model, robot.model.createData()
        self.geometry_data = pin.GeometryData(geometry)
        for request in self.geometry_data.distanceRequests:
            request.gjk_tolerance = 1e-12

    def distances(self, q: np.ndarray) -> np.ndarray:
        """The distance [m] of every pair (robot geometry, obstacle) at configuration q, obstacle by obstacle."""
        pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data, q)
        return np.array([pin.computeDistance(self.geometry, self.geometry_data, k).min_distance
                         for k in range(len(self.geometry.collisionPairs))])

    def _point_jacobian(self, joint: int, point: np.ndarray) -> np.ndarray:
        """d(point)/dq of a point [m] fixed to the body of ``joint`` (zero for the world), shape (3, nv)."""
        if joint == 0:
            return np.zeros((3, self.model.nv))
        jacobian = pin.getJointJacobian(self.model, self.data, joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return jacobian[:3] - pin.skew(point - self.data.oMi[joint].translation) @ jacobian[3:]

    def evaluate(self, points: KinematicPoints) -> tuple[np.ndarray, np.ndarray]:
        values, gradients = np.zeros(len(points)), np.zeros(points.redundant.shape)
        objects, pairs = self.geometry.geometryObjects, self.geometry.collisionPairs
        for n, (q, tangent) in enumerate(zip(points.q, points.tangents)):
            pin.computeJointJacobians(self.model, self.data, q)
            pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data)
            slope = np.zeros(self.model.nv)
            for k, pair in enumerate(pairs):
                result = pin.computeDistance(self.geometry, self.geometry_data, k)
                distance = result.min_distance
                if distance >= self.activation:
                    continue
                if distance <= 0.0:
                    values[n] = -np.inf
                    break
                first, second = result.getNearestPoint1(), result.getNearestPoint2()
                direction = (second - first) / np.linalg.norm(second - first)
                ratio = self.activation / distance
                values[n] -= (ratio - 1.0) ** 2
                slope += 2.0 * (ratio - 1.0) * ratio / distance * (
                    direction @ (self._point_jacobian(objects[pair.second].parentJoint, second)
                                 - self._point_jacobian(objects[pair.first].parentJoint, first)))
            gradients[n] = slope @ tangent
        return values, gradients
