r"""Clearance: keep the robot's collision geometry away from obstacles fixed in the world.

.. math:: H = -\sum_{k:\ d_k < d_a} \left(\frac{d_a}{d_k} - 1\right)^2

over the pairs k (each collision geometry of the robot against each obstacle) whose distance d_k [m] is
under the activation distance d_a [m] (unitless; 0 where every pair is farther than d_a,
continuous with its gradient there, -inf at contact). The shapes are Pinocchio's geometry
model of the description's ``<collision>`` elements; meshes are replaced by their convex hulls,
so that each distance is a function of q, differentiable wherever the nearest features of a pair
are unique (not at two exactly parallel faces). Where both shapes are polytopes swept by spheres
the distance is exact to round-off (:mod:`.convex_distance`, compiled, every pair at every
configuration of a call at once); for other shapes it is coal's. The
gradient is exact: with the witness points p_a, p_b and u = (p_b - p_a) / d,
:math:`\partial d/\partial q = u^T (J_b(p_b) - J_a(p_a))` (the point Jacobians of the two
bodies at the witness points), then through dq/dzeta at fixed pose.
:class:`PairClearance` is the barrier over any set of pairs; ``self_clearance``
(:mod:`.self_clearance`) applies it to the robot's own links.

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
from ..model.tree_kinematics import FrameStates, TreeKinematics
from .convex_distance import SweptPolytopes
from .cost import COSTS, Cost
from .point import KinematicPoints

_OPTIONS = {"activation", "obstacles"}
KINK_BAND = 1e-7
"""[m]: vertices this close to a pair's support planes are its nearest features (:meth:`PairClearance.kink`)."""
_FEATURE_SIZE = 1e-6
"""[m]: a support set narrower than this in some direction is flat in it (a point, an edge, a face)."""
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


def robot_geometry(robot: RobotModel, cost: str) -> pin.GeometryModel:
    """The collision geometry of ``robot``'s description, meshes as their convex hulls, no pairs.

    Raises:
        ConfigError: (naming ``cost``) An unreadable geometry, or none.
    """
    source = robot.description.source
    directories = [str(path) for path in ([source.parent] if source else []) + [robot_data_share()] if path]
    try:
        geometry = pin.buildGeomFromUrdfString(robot.model, robot.description.urdf, pin.GeometryType.COLLISION,
                                               package_dirs=directories)
    except (RuntimeError, ValueError) as error:
        raise ConfigError(f"cost {cost!r}: the collision geometry of {robot.name!r} cannot be read: "
                          f"{error}") from None
    if not geometry.ngeoms:
        raise ConfigError(f"cost {cost!r} needs <collision> elements in the description of {robot.name!r}, "
                          "which has none")
    for item in geometry.geometryObjects:
        if isinstance(item.geometry, pin.hppfcl.BVHModelBase):
            item.geometry.buildConvexRepresentation(False)
            item.geometry = item.geometry.convex
    return geometry


def activation_distance(options: dict, cost: str, known: set[str], default: float) -> float:
    """The option ``activation`` [m] of ``cost`` (a positive finite distance), the options checked against ``known``."""
    if set(options) - known:
        raise ConfigError(f"cost {cost!r} takes no options {sorted(set(options) - known)}; known: {sorted(known)}")
    activation = options.get("activation", default)
    if isinstance(activation, bool) or not isinstance(activation, (int, float)) or not 0 < activation < np.inf:
        raise ConfigError(f"cost_options.{cost}.activation must be a positive distance [m], found {activation!r}")
    return float(activation)


class PairClearance(Cost):
    """Minus the squared barriers (d_a/d - 1)^2 of the geometry pairs closer than d_a [m] (unitless).

    Args:
        robot: The robot whose model the geometry is attached to.
        geometry: The geometry model, its collision pairs set.
        activation: d_a [m].
    """

    def __init__(self, robot: RobotModel, geometry: pin.GeometryModel, activation: float):
        super().__init__(robot)
        self.activation = activation
        self.geometry = geometry
        self.model, self.data = robot.model, robot.model.createData()
        self._polytopes = SweptPolytopes([item.geometry for item in geometry.geometryObjects])
        self._shapes = self._polytopes.shapes
        frames = sorted({item.parentFrame for item in geometry.geometryObjects})
        self._kinematics = TreeKinematics(self.model, frames)
        self._frame_of = np.array([frames.index(item.parentFrame) for item in geometry.geometryObjects])
        self._frame_inverses = np.array([self.model.frames[item.parentFrame].placement.inverse().homogeneous
                                         for item in geometry.geometryObjects])
        """Per geometry: its frame's placement from its joint's, inverted (4 x 4): the frame from the joint."""
        self.remove_pairs([])

    def remove_pairs(self, indices) -> None:
        """Remove the pairs numbered ``indices`` and make the geometry data anew."""
        pairs = [(pair.first, pair.second) for pair in self.geometry.collisionPairs]
        for k in sorted(indices, reverse=True):
            self.geometry.removeCollisionPair(pin.CollisionPair(*pairs[int(k)]))
        self.geometry_data = pin.GeometryData(self.geometry)
        kept = np.array([(pair.first, pair.second) for pair in self.geometry.collisionPairs], dtype=np.int_)
        polytope = np.array([self._shapes[a] is not None and self._shapes[b] is not None for a, b in kept], dtype=bool)
        self._polytope_indices, self._coal_indices = np.flatnonzero(polytope), np.flatnonzero(~polytope)
        self._polytope_pairs = np.ascontiguousarray(kept.reshape(-1, 2)[polytope])
        for request in self.geometry_data.distanceRequests:  # for the shapes that are not swept polytopes
            request.gjk_tolerance = 1e-12

    def _pairs_within(self, reach: float) -> list[tuple[int, float, np.ndarray, np.ndarray]]:
        """(k, distance [m], witness points [m], world) of the pairs closer than ``reach`` [m].

        At the placements last updated; exact to round-off where both shapes are swept polytopes
        (:class:`.SweptPolytopes`), coal's for the other shapes; at contact (a distance <= 0) coal's
        minus the penetration depth, or 0 where coal misses the contact (its GJK can, on large hulls).
        """
        placements = np.array([placement.homogeneous for placement in self.geometry_data.oMg])
        distances, firsts, seconds = (values[0] for values in self._polytopes.distances(
            placements[None], self._polytope_pairs, reach))
        found = {}
        for n in np.flatnonzero(distances < reach):
            pair = int(self._polytope_indices[n])
            if distances[n] > 0.0:
                found[pair] = (distances[n], firsts[n], seconds[n])
                continue
            result = pin.computeDistance(self.geometry, self.geometry_data, pair)  # contact: coal's depth
            found[pair] = ((result.min_distance, result.getNearestPoint1(), result.getNearestPoint2())
                           if result.min_distance <= 0.0 else (0.0, firsts[n], seconds[n]))
        for k in self._coal_indices:  # pairs of other shapes: coal's distance
            result = pin.computeDistance(self.geometry, self.geometry_data, int(k))
            if result.min_distance < reach:
                found[int(k)] = (result.min_distance, result.getNearestPoint1(), result.getNearestPoint2())
        return [(k, float(distance), a, b) for k, (distance, a, b) in sorted(found.items())]

    def _world_vertices(self, index: int) -> np.ndarray:
        """The vertices [m] of geometry ``index``'s polytope (not None) in the world, at the placements last updated."""
        shape, placement = self._shapes[index], self.geometry_data.oMg[index]
        assert shape is not None
        return shape[0] @ placement.rotation.T + placement.translation

    def kink(self, points: KinematicPoints) -> str:
        """Non-empty where a pair within d_a has no unique nearest points (parallel edges or faces, within
        :data:`KINK_BAND`): there d, and so H, has a kink; names the pair."""
        pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data, points.q[0])
        objects, pairs = self.geometry.geometryObjects, self.geometry.collisionPairs
        for k, distance, first, second in self._pairs_within(self.activation):
            pair = pairs[k]
            if distance <= 0.0 or self._shapes[pair.first] is None or self._shapes[pair.second] is None:
                continue
            direction = (second - first) / np.linalg.norm(second - first)
            features = []
            for index, sign in ((pair.first, 1.0), (pair.second, -1.0)):
                along = sign * self._world_vertices(index) @ direction
                support = self._world_vertices(index)[along >= along.max() - KINK_BAND]
                _, sizes, axes = np.linalg.svd(support - support.mean(axis=0))
                features.append((int(np.sum(sizes > _FEATURE_SIZE)), axes[0]))
            (dimension_a, axis_a), (dimension_b, axis_b) = features
            parallel_edges = dimension_a == dimension_b == 1 and np.linalg.norm(np.cross(axis_a, axis_b)) < 1e-6
            if dimension_a + dimension_b >= 3 or parallel_edges:
                return (f"{objects[pair.first].name} and {objects[pair.second].name}, {distance:.6g} m apart, have "
                        "parallel nearest features: their nearest points are not unique")
        return ""

    def distances(self, q: np.ndarray) -> np.ndarray:
        """The distance [m] of every pair at configuration q, in the order of the geometry's pairs."""
        pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data, q)
        distances = np.full(len(self.geometry.collisionPairs), np.inf)
        for k, distance, _, _ in self._pairs_within(np.inf):
            distances[k] = distance
        return distances

    def _placements(self, states: FrameStates) -> np.ndarray:
        """The geometries' placements in the world (N, G, 4, 4) (homogeneous) from their frames' ``states``
        (the placements in their joints read anew: an obstacle's can be moved between calls)."""
        objects = self.geometry.geometryObjects
        local = self._frame_inverses @ np.array([item.placement.homogeneous for item in objects])
        world = np.zeros((len(states.positions), len(objects), 4, 4))
        world[:, :, :3, :3] = states.rotations[:, self._frame_of]
        world[:, :, :3, 3] = states.positions[:, self._frame_of]
        world[:, :, 3, 3] = 1.0
        return world @ local

    def _point_slopes(self, states: FrameStates, n: np.ndarray, geometries: np.ndarray, points: np.ndarray,
                      directions: np.ndarray) -> np.ndarray:
        """u^T dp/dq (M, nv) of points p [m] (M, 3) fixed to ``geometries`` at configurations ``n``, along
        unit vectors u (M, 3): u^T (J_v - [p - o]_x J_w) with the LWA Jacobian of the geometry's frame at o."""
        frame = self._frame_of[geometries]
        jacobians = states.jacobians[n, frame]
        arms = points - states.positions[n, frame]
        return (np.einsum("mi,miv->mv", directions, jacobians[:, :3])
                - np.einsum("mi,miv->mv", np.cross(directions, arms), jacobians[:, 3:]))

    def evaluate(self, points: KinematicPoints) -> tuple[np.ndarray, np.ndarray]:
        states = self._kinematics.evaluate(points.q)
        distances, firsts, seconds = self._polytopes.distances(self._placements(states), self._polytope_pairs,
                                                               self.activation)
        near = [(n, self._polytope_pairs[k], distances[n, k], firsts[n, k], seconds[n, k])
                for n, k in zip(*np.nonzero(distances < self.activation))]
        for n, q in enumerate(points.q if len(self._coal_indices) else []):  # other shapes: coal's distances
            pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data, q)
            for k in self._coal_indices:
                result = pin.computeDistance(self.geometry, self.geometry_data, int(k))
                if result.min_distance < self.activation:
                    pair = self.geometry.collisionPairs[int(k)]
                    near.append((n, (pair.first, pair.second), result.min_distance, result.getNearestPoint1(),
                                 result.getNearestPoint2()))
        values, slopes = np.zeros(len(points)), np.zeros((len(points), self.model.nv))
        if near:
            at = np.array([entry[0] for entry in near])
            pairs = np.array([entry[1] for entry in near])
            distance = np.array([entry[2] for entry in near])
            first, second = np.array([entry[3] for entry in near]), np.array([entry[4] for entry in near])
            contact = distance <= 0.0
            values[at[contact]] = -np.inf
            free = ~contact
            at, pairs, distance, first, second = at[free], pairs[free], distance[free], first[free], second[free]
            direction = (second - first) / np.linalg.norm(second - first, axis=1)[:, None]
            ratio = self.activation / distance
            np.add.at(values, at, -(ratio - 1.0) ** 2)
            slope = (self._point_slopes(states, at, pairs[:, 1], second, direction)
                     - self._point_slopes(states, at, pairs[:, 0], first, direction))
            np.add.at(slopes, at, (2.0 * (ratio - 1.0) * ratio / distance)[:, None] * slope)
        return values, np.einsum("nv,nvr->nr", slopes, points.tangents)


@COSTS.register("clearance")
class Clearance(PairClearance):
    """The barrier over the pairs (robot geometry, obstacle): see the module."""

    def __init__(self, robot: RobotModel, **options):
        activation = activation_distance(options, "clearance", _OPTIONS, 0.1)
        obstacles = options.get("obstacles", [])
        if not isinstance(obstacles, list):
            raise ConfigError(f"cost_options.clearance.obstacles must be a list of tables, found {obstacles!r}")
        if not obstacles:
            raise ConfigError("cost 'clearance' needs obstacles (cost_options.clearance.obstacles)")
        objects = [_obstacle(obstacle, index) for index, obstacle in enumerate(obstacles)]
        geometry = robot_geometry(robot, "clearance")
        links = geometry.ngeoms
        for item in objects:
            geometry.addGeometryObject(item)
        for obstacle in range(links, geometry.ngeoms):
            for link in range(links):
                geometry.addCollisionPair(pin.CollisionPair(link, obstacle))
        super().__init__(robot, geometry, activation)
