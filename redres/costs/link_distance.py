r"""H2 (eq. 21): keep frame pairs at a reference distance.

.. math:: H_2 = -\sum_i \left(l_{t,i} - \lVert r_{a_i b_i} \rVert\right)^2

For the 3PRRR the pairs are (A_i, C_i) with :math:`l_t = \sqrt{l_2^2 + l_3^2}`, which
keeps the distal and proximal links near perpendicular, away from the workspace border
:math:`|l_2 - l_3| \le \lVert r_{AC} \rVert \le l_2 + l_3` (eq. 20). The pairs and
references come from the description's ``<redres><distance>`` elements.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ConfigError
from ..model.robot_model import RobotModel
from .cost import COSTS, Cost
from .cost_kernels import distance_deviations
from .point import KinematicPoints


@COSTS.register("link_distance")
class LinkDistance(Cost):
    """H2: minus the squared deviations [m^2] of the declared frame distances."""

    def __init__(self, robot: RobotModel):
        super().__init__(robot)
        pairs = robot.description.distances
        if not pairs:
            raise ConfigError(f"cost 'link_distance' needs <redres><distance> pairs in the description of "
                              f"{robot.name!r}, which has none")
        self.frames = [f for pair in pairs for f in (pair.frame_a, pair.frame_b)]
        robot.track_frames(self.frames)
        self.references = np.array([pair.reference for pair in pairs])

    def evaluate(self, points: KinematicPoints) -> tuple[np.ndarray, np.ndarray]:
        positions, jacobians = self.robot.frame_positions(points.q, self.frames)
        return distance_deviations(positions, jacobians, points.tangents, self.references)
