"""One control period of an ideal axis: the step both simulations (the ``sim`` backend, the
simulated EPOS2 drives) take towards a position."""

from __future__ import annotations

import numpy as np


def step_towards(position, velocity, target, speed, acceleration, period: float, brake: bool):
    """Position and velocity after one period towards ``target``.

    The velocity is the one that reaches ``target`` at the period's end, clipped to
    ``speed`` and to a change of ``acceleration * period`` (and, with ``brake``, slow
    enough to stop at the target: a move to rest). Any units u (u/s, u/s^2, s), arrays.

    Returns:
        (position, velocity) at the period's end.
    """
    position, velocity, target = (np.asarray(a, dtype=float) for a in (position, velocity, target))
    distance = target - position
    wanted = reaching = distance / period
    if brake:
        stopping = np.sqrt(2.0 * np.where(distance == 0.0, 0.0, acceleration * np.abs(distance)))
        wanted = np.clip(wanted, -stopping, stopping)
    room = acceleration * period
    new_velocity = np.clip(np.clip(wanted, velocity - room, velocity + room), -speed, speed)
    return np.where(new_velocity == reaching, target, position + new_velocity * period), new_velocity


def slow_down(position, velocity, deceleration, period: float):
    """Position and velocity after one period of braking to rest at ``deceleration``."""
    position, velocity = np.asarray(position, dtype=float), np.asarray(velocity, dtype=float)
    new_velocity = np.sign(velocity) * np.maximum(np.abs(velocity) - deceleration * period, 0.0)
    return position + 0.5 * (velocity + new_velocity) * period, new_velocity
