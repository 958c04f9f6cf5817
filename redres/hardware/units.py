"""Joint units (SI) to drive units and back: encoder quadcounts, motor rpm, rpm/s.

A joint value x [rad or m] turns the motor by ``reduction * x`` [rad] (the ROS
``<transmission>`` convention: ``mechanicalReduction`` is motor radians per joint unit; a
ball-screw carriage's includes 2 pi / lead). The encoder gives ``4 * cpt`` quadcounts per
motor turn. Per axis, ``direction`` (+1 or -1) and ``offset_qc`` (the count at joint zero)
place the drive's count on the joint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

RPM = 2.0 * math.pi / 60.0
"""One revolution per minute [rad/s]."""


@dataclass(frozen=True)
class AxisUnits:
    """The unit map of one axis.

    Attributes:
        reduction: Motor angle per joint unit [rad/rad or rad/m].
        encoder_cpt: Encoder counts (lines) per motor turn; quadcounts are 4x.
        direction: +1 if the count grows with the joint, -1 if not.
        offset_qc: The drive's count at joint value 0 [qc].
    """

    reduction: float
    encoder_cpt: int
    direction: int = 1
    offset_qc: int = 0

    @property
    def counts_per_unit(self) -> float:
        """Quadcounts per joint unit, signed by ``direction`` [qc/rad or qc/m]."""
        return self.direction * self.reduction * 4 * self.encoder_cpt / (2.0 * math.pi)

    def counts(self, position) -> np.ndarray:
        """Joint position [rad or m] to the nearest drive count [qc] (int64)."""
        return np.rint(self.offset_qc + self.counts_per_unit * np.asarray(position, dtype=float)).astype(np.int64)

    def position(self, counts) -> np.ndarray:
        """Drive count [qc] to joint position [rad or m]."""
        return (np.asarray(counts, dtype=float) - self.offset_qc) / self.counts_per_unit

    def rpm(self, velocity) -> np.ndarray:
        """Joint velocity [rad/s or m/s] to motor speed [rpm] (signed, not rounded)."""
        return self.direction * self.reduction * np.asarray(velocity, dtype=float) / RPM

    def velocity(self, rpm) -> np.ndarray:
        """Motor speed [rpm] to joint velocity [rad/s or m/s]."""
        return np.asarray(rpm, dtype=float) * RPM / (self.direction * self.reduction)

    def counts_per_second(self, rpm) -> np.ndarray:
        """Motor speed [rpm] to count rate [qc/s]."""
        return np.asarray(rpm, dtype=float) * 4 * self.encoder_cpt / 60.0
