r"""H2 (eq. 21): keep frame pairs at a reference distance.

.. math:: H_2 = -\sum_i \left(l_{t,i} - \lVert r_{a_i b_i} \rVert\right)^2

For the 3PRRR the pairs are (A_i, C_i) with :math:`l_t = \sqrt{l_2^2 + l_3^2}`, which
keeps the distal and proximal links near perpendicular, away from the workspace border
:math:`|l_2 - l_3| \le \lVert r_{AC} \rVert \le l_2 + l_3` (eq. 20). The pairs and
references come from the description's ``<redres><distance>`` elements.
"""

from __future__ import annotations

import numpy as np

from .._compiled import compiled
from ..exceptions import ConfigError
from ..model.robot_model import RobotModel
from .cost import COSTS, Cost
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
        return _distance_deviations(positions, jacobians, np.ascontiguousarray(points.tangents), self.references)


@compiled
def _distance_deviations(positions: np.ndarray, jacobians: np.ndarray, tangents: np.ndarray,
                         references: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """H2 (N,) and its gradient (N, Nr) from the pairs' frame positions (N, 2 P, 3) [m], their
    Jacobians (N, 2 P, 3, nv) and dq/dzeta (N, nv, Nr): d(l - |r|)/dzeta_j = -(r / |r|) . dr/dzeta_j
    with dr/dzeta_j = (J_b - J_a) dq/dzeta_j."""
    count, nv, nr = tangents.shape
    values = np.zeros(count)
    gradients = np.zeros((count, nr))
    offset, along = np.empty(3), np.empty(nv)  # r, and d|r|/dq = (r / |r|)^T (J_b - J_a)
    for k in range(count):
        for pair in range(references.shape[0]):
            a, b = 2 * pair, 2 * pair + 1
            for r in range(3):
                offset[r] = positions[k, b, r] - positions[k, a, r]
            distance = np.sqrt(offset[0] ** 2 + offset[1] ** 2 + offset[2] ** 2)
            deviation = references[pair] - distance
            values[k] -= deviation ** 2
            for v in range(nv):
                along[v] = 0.0
                for r in range(3):
                    along[v] += offset[r] / distance * (jacobians[k, b, r, v] - jacobians[k, a, r, v])
            for j in range(nr):
                rate = 0.0  # d|r|/dzeta_j
                for v in range(nv):
                    rate += along[v] * tangents[k, v, j]
                gradients[k, j] += 2.0 * deviation * rate
    return values, gradients
