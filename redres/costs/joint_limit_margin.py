r"""Distance of the actuated joints to their limits (Liegeois' criterion).

.. math:: H = -\frac{1}{n} \sum_{i=1}^{n} \left(\frac{q_i - \bar q_i}{q_{i,\max} - q_{i,\min}}\right)^2,
   \qquad \bar q_i = \frac{q_{i,\min} + q_{i,\max}}{2},

over the n actuated joints (unitless): 0 with every joint at mid-range, -1/4 with every joint
at a limit. Its gradient in the redundant joints goes through dq/dzeta at fixed pose, so the
joints that follow by inverse kinematics are counted too. Unlike H3 it has no barrier: it is
the self-motion criterion of redundant arms, where the limits of all joints matter.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ConfigError
from ..model.robot_model import RobotModel
from .cost import COSTS, Cost
from .point import KinematicPoints


@COSTS.register("joint_limit_margin")
class JointLimitMargin(Cost):
    """Minus the mean squared offset of the actuated joints from mid-range, in ranges (unitless)."""

    def __init__(self, robot: RobotModel):
        super().__init__(robot)
        lower, upper = robot.lower[robot.actuated_q], robot.upper[robot.actuated_q]
        finite = np.isfinite(lower) & np.isfinite(upper) & (upper > lower)
        if not np.all(finite):
            names = [name for name, ok in zip(robot.actuated_names, finite) if not ok]
            raise ConfigError(f"cost 'joint_limit_margin' needs finite position limits on every actuated joint; "
                              f"{', '.join(names)} of {robot.name!r} have none")
        self.middle, self.range = (lower + upper) / 2, upper - lower

    def evaluate(self, points: KinematicPoints) -> tuple[np.ndarray, np.ndarray]:
        robot = self.robot
        offsets = (points.q[:, robot.actuated_q] - self.middle) / self.range     # (N, n)
        count = len(self.range)
        values = -np.sum(offsets**2, axis=1) / count
        slopes = -2.0 * offsets / (self.range * count)                           # dH/dq_i
        return values, np.einsum("ni,nir->nr", slopes, points.tangents[:, robot.actuated_v])
