"""Closed configurations of a robot with the derivatives that costs share (computed once)."""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ..model.differential import RedundancyDerivatives
from ..model.robot_model import RobotModel


class KinematicPoints:
    """N closed configurations of a robot, each seen as a function of the redundant joints.

    Costs read what they need from it, for all N at once; each quantity is computed once.

    Args:
        robot: The robot.
        q: Closed configurations, shape (N, nq); one configuration (nq,) counts as N = 1.
        curved: Also compute :attr:`curvatures` for the first ``curved`` configurations.
    """

    def __init__(self, robot: RobotModel, q: np.ndarray, curved: int = 0):
        self.robot = robot
        self.q = np.atleast_2d(np.asarray(q, dtype=float))
        self.curved = curved

    def __len__(self) -> int:
        return len(self.q)

    @cached_property
    def redundant(self) -> np.ndarray:
        """Redundant joint values [m or rad], shape (N, redundancy)."""
        return self.robot.redundant(self.q)

    @cached_property
    def _derivatives(self) -> RedundancyDerivatives:
        return self.robot.redundancy_derivatives(self.q, curvatures=self.curved)

    @property
    def jacobian(self) -> np.ndarray:
        """Closed-chain Jacobians J, shape (N, m, actuators)."""
        return self._derivatives.jacobian

    @property
    def jacobian_derivatives(self) -> np.ndarray:
        """dJ/dzeta_j at fixed pose, shape (N, redundancy, m, actuators)."""
        return self._derivatives.derivatives

    @property
    def curvatures(self) -> np.ndarray:
        """d^2 q / dzeta_i dzeta_j at fixed pose of the first ``curved`` configurations, shape
        (curved, nv, redundancy, redundancy)."""
        curvatures = self._derivatives.curvatures if self.curved else None
        if curvatures is None:
            raise ValueError("KinematicPoints(..., curved=k) computes the curvatures of the first k configurations")
        return curvatures

    @cached_property
    def tangents(self) -> np.ndarray:
        """dq/dzeta at fixed pose, shape (N, nv, redundancy)."""
        return self.robot.velocity_maps(self.q)[1]

    def frame_positions(self, frames: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """World positions [m] of ``frames`` and their derivatives dp/dzeta.

        Returns:
            Positions (N, F, 3) and derivatives (N, F, 3, redundancy).
        """
        positions, jacobians = self.robot.frame_positions(self.q, frames)
        return positions, jacobians @ self.tangents[:, None]
