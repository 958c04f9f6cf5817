"""Joint-space trajectories that drives execute, and the adapter from a plan file.

A trajectory is knots of time, position and velocity per actuator (SI); between knots
it is the cubic Hermite the drives interpolate (:func:`redres.hardware.pvt.hermite`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import HardwareError
from .pvt import hermite


@dataclass(frozen=True)
class JointTrajectory:
    """Knots of a joint-space trajectory.

    Attributes:
        t: Knot times [s], shape (n,), from 0, increasing.
        position: Joint positions [rad or m], shape (n, actuators).
        velocity: Joint velocities [rad/s or m/s], shape (n, actuators).
        names: Actuator names, one per column.
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    names: list[str]

    def __post_init__(self):
        n = len(self.t)
        if n < 2 or self.position.shape != (n, len(self.names)) or self.velocity.shape != self.position.shape:
            raise ValueError(f"trajectory of {n} knots: positions {self.position.shape}, velocities "
                             f"{self.velocity.shape}, {len(self.names)} names")
        if self.t[0] != 0.0 or np.any(np.diff(self.t) <= 0.0):
            raise ValueError("trajectory times must start at 0 and increase")

    @property
    def duration(self) -> float:
        """Time of the last knot [s]."""
        return float(self.t[-1])

    def sample(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations at ``times`` [s] (clamped to the trajectory),
        each shape (len(times), actuators)."""
        times = np.clip(np.atleast_1d(np.asarray(times, dtype=float)), 0.0, self.duration)
        k = np.clip(np.searchsorted(self.t, times, side="right") - 1, 0, len(self.t) - 2)
        duration = (self.t[k + 1] - self.t[k])[:, None]
        return hermite(self.position[k], self.velocity[k], self.position[k + 1], self.velocity[k + 1], duration,
                       (times - self.t[k])[:, None])


def trajectory_from_plan(plan, period: float) -> JointTrajectory:
    """The trajectory of a plan's actuated inputs, with knots every ``period`` seconds.

    Knots are the plan's own samples (every k-th, k = period / dt rounded, and the last);
    velocities are second-order central differences of the plan's positions, so that the
    cubics through the knots agree with the positions between them (the smoother's own
    velocities are those of its Euler steps: against its positions, cubics through them
    would double its accelerations).

    Args:
        plan: A :class:`redres.Plan` (``t``, ``actuated``, ``actuated_names``).
        period: Wanted time between knots [s].

    Raises:
        HardwareError: The plan has fewer than two samples.
    """
    t = np.asarray(plan.t, dtype=float)
    if len(t) < 2:
        raise HardwareError(f"the plan has {len(t)} sample(s); a trajectory needs at least two")
    position = np.asarray(plan.actuated, dtype=float)
    velocity = np.gradient(position, t, axis=0, edge_order=2)
    names = list(plan.actuated_names)
    step = max(1, round(period / float(np.median(np.diff(t)))))
    knots = np.unique(np.r_[np.arange(0, len(t), step), len(t) - 1])
    return JointTrajectory(t=t[knots] - t[0], position=position[knots], velocity=velocity[knots], names=names)
