r"""H3 (eq. 22): a barrier that keeps the redundant joints inside their limits.

.. math:: H_3 = \sum_i \left(\frac{1}{\zeta_i - \zeta_{i,\max}} + \frac{1}{\zeta_{i,\min} - \zeta_i}\right)

which is the paper's :math:`1/(\zeta_i-\zeta_{\max}) - 1/(\zeta_i+\zeta_{\max})` for the
symmetric stroke :math:`[-\zeta_{\max}, \zeta_{\max}]` [1/m]. It is negative inside the
limits, tends to :math:`-\infty` at them, and is :math:`-\infty` outside. The limits are
the redundant joints' limits in the description.
"""

from __future__ import annotations

import numpy as np

from ..model.robot_model import RobotModel
from .cost import COSTS, Cost
from .point import KinematicPoints


@COSTS.register("stroke_barrier")
class StrokeBarrier(Cost):
    """H3: inverse-distance barrier at the redundant joints' limits [1/m or 1/rad]."""

    def __init__(self, robot: RobotModel):
        super().__init__(robot)
        self.lower = robot.lower[robot.redundant_q]
        self.upper = robot.upper[robot.redundant_q]

    def evaluate(self, points: KinematicPoints) -> tuple[np.ndarray, np.ndarray]:
        zeta = points.redundant
        inside = np.all((zeta > self.lower) & (zeta < self.upper), axis=1)
        to_upper, to_lower = zeta - self.upper, self.lower - zeta
        with np.errstate(divide="ignore"):
            value = np.sum(1.0 / to_upper + 1.0 / to_lower, axis=1)
            gradient = -1.0 / to_upper**2 + 1.0 / to_lower**2
        return np.where(inside, value, -np.inf), np.where(inside[:, None], gradient, 0.0)
