r"""Self-clearance: keep the robot's links away from one another.

.. math:: H = -\sum_{k:\ d_k < d_a} \left(\frac{d_a}{d_k} - 1\right)^2

the barrier of :class:`~redres.costs.clearance.PairClearance` over the pairs of the
description's collision geometries (meshes as convex hulls) that can meet: every pair of
geometries on two different bodies, less the pairs an SRDF's ``<disable_collisions>``
names (adjacent links, links that never or always touch), and less the pairs in contact at
the home configuration. Without an SRDF the pairs of adjacent bodies (one the parent of the
other in the kinematic tree) are left out instead. The SRDF is the option ``srdf`` (a path,
absolute or relative to the robot's folder); by default the one beside the URDF as ROS
packages lay it out (``<package>/srdf/<urdf name>.srdf``: the Panda's and the xArm 7's of
example-robot-data), or ``<urdf name>.srdf`` beside it.

Options (``[cost_options.self_clearance]`` of the plan's config)::

    activation = 0.05         # [m], pairs farther than this do not count
    srdf = "my_arm.srdf"      # optional, beside the robot's arm.toml or URDF
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError
from ..model.arm_sidecar import ARM_SIDECAR, arm_urdf
from ..model.robot_model import RobotModel
from .clearance import PairClearance, activation_distance, robot_geometry
from .cost import COSTS

_OPTIONS = {"activation", "srdf"}


def _srdf_file(robot: RobotModel, option: object) -> Path | None:
    """The SRDF that ``option`` names, or the one found beside the robot's URDF, or None."""
    source = robot.description.source
    if option is not None:
        if not isinstance(option, str) or not option:
            raise ConfigError(f"cost_options.self_clearance.srdf must be a file name, found {option!r}")
        path = Path(source).parent / option if source else Path(option)
        if not path.is_file():
            raise ConfigError(f"cost_options.self_clearance.srdf: {str(path)!r} does not exist")
        return path
    if source is None:
        return None
    urdf = arm_urdf(source) if Path(source).name == ARM_SIDECAR else Path(source)
    for path in (urdf.parent.parent / "srdf" / f"{urdf.stem}.srdf", urdf.with_suffix(".srdf")):
        if path.is_file():
            return path
    return None


def _drop_adjacent(model: pin.Model, geometry: pin.GeometryModel) -> None:
    """Remove the pairs whose bodies are adjacent (one joint the parent of the other)."""
    objects = geometry.geometryObjects
    for first, second in [(pair.first, pair.second) for pair in geometry.collisionPairs]:
        a, b = objects[first].parentJoint, objects[second].parentJoint
        if model.parents[a] == b or model.parents[b] == a:
            geometry.removeCollisionPair(pin.CollisionPair(first, second))


@COSTS.register("self_clearance")
class SelfClearance(PairClearance):
    """The barrier over the pairs of the robot's own collision geometries that can meet: see the module."""

    def __init__(self, robot: RobotModel, **options):
        activation = activation_distance(options, "self_clearance", _OPTIONS, 0.05)
        geometry = robot_geometry(robot, "self_clearance")
        geometry.addAllCollisionPairs()  # every pair on two different joints
        self.srdf = _srdf_file(robot, options.get("srdf"))
        if self.srdf is None:
            _drop_adjacent(robot.model, geometry)
        else:
            pin.removeCollisionPairs(robot.model, geometry, str(self.srdf), False)
        super().__init__(robot, geometry, activation)
        self.remove_pairs(np.flatnonzero(self.distances(robot.q_home) <= 0.0))
        if not len(geometry.collisionPairs):
            raise ConfigError(f"cost 'self_clearance': no pair of {robot.name!r}'s collision geometries can meet "
                              f"(SRDF: {self.srdf})")

    def pair_names(self) -> list[tuple[str, str]]:
        """The names of the two geometries of every pair, in order."""
        objects = self.geometry.geometryObjects
        return [(objects[pair.first].name, objects[pair.second].name) for pair in self.geometry.collisionPairs]
