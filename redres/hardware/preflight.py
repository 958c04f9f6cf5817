"""The limits of every axis, and the check of a whole trajectory against them before a
single frame moves a motor."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import HardwareError, NotWithinLimits
from .hardware_file import HardwareConfig
from .pvt import MAX_RECORD_MS, POSITION_FIELD, VELOCITY_FIELD, hermite

CHECK_STEP = 1e-3
"""Time between the checked points of a segment [s] (the EPOS2 interpolates at 1 kHz)."""
INTERPOLATION_ALLOWANCE = 1e-3
"""How far the cubic between two knots may exceed the description's speed limit, relative:
the plan holds it at its samples, the cubic through them can overshoot by a hair where the
plan rides the limit. The drives' own limits hold exactly."""


@dataclass(frozen=True)
class AxisLimits:
    """Limits of the axes, SI, one entry per actuator.

    Attributes:
        names: Actuator names.
        units: "m" or "rad" per actuator.
        lower, upper: Position limits [m or rad].
        velocity: Speed limits of the description [m/s or rad/s]: what the planner keeps to.
        drive_velocity: Speed limits of the drives [m/s or rad/s] (inf: none).
        acceleration: Acceleration limits of the drives [m/s^2 or rad/s^2] (inf: none).
    """

    names: list[str]
    units: list[str]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    drive_velocity: np.ndarray
    acceleration: np.ndarray


def axis_limits(robot, hardware: HardwareConfig | None = None) -> AxisLimits:
    """The limits of ``robot``'s actuators: position and speed from its description, speed and
    acceleration from the drives of ``hardware`` (without a hardware file, none)."""
    names = list(robot.actuated_names)
    q, v = robot.actuated_q, robot.actuated_v
    drive_velocity, acceleration = np.full(len(names), np.inf), np.full(len(names), np.inf)
    if hardware is not None:
        for j, axis in enumerate(hardware.axes):  # rpm to joint units; rpm/s likewise, per second
            drive_velocity[j] = abs(float(axis.units.velocity(axis.max_velocity_rpm)))
            acceleration[j] = abs(float(axis.units.velocity(axis.max_acceleration_rpm_s)))
    units = ["m" if robot.model.joints[robot.model.getJointId(n)].shortname().startswith("JointModelP") else "rad"
             for n in names]
    return AxisLimits(names=names, units=units, lower=np.array(robot.lower[q], dtype=float),
                      upper=np.array(robot.upper[q], dtype=float),
                      velocity=np.array(robot.velocity_limit[v], dtype=float), drive_velocity=drive_velocity,
                      acceleration=acceleration)


def check_trajectory(trajectory, limits: AxisLimits, hardware: HardwareConfig | None = None) -> None:
    """Refuse a trajectory that leaves a limit anywhere, or that drive records cannot carry.

    Positions and the drives' speeds are checked every millisecond of the interpolated
    path, the description's speeds there within :data:`INTERPOLATION_ALLOWANCE` and exactly
    at the knots, accelerations at both ends of every segment (a cubic's acceleration is
    linear, so its largest value is at an end). With ``hardware``, also the record format: whole
    milliseconds of 1-255 per record, counts within 32 bits, rpm within 24 bits.

    Raises:
        NotWithinLimits: Names the axis, the time, the value and the limit.
        HardwareError: The trajectory's actuators are not the limits' actuators.
    """
    if list(trajectory.names) != list(limits.names):
        raise HardwareError(f"the trajectory's actuators {trajectory.names} are not the robot's {limits.names}")
    if hardware is not None:
        _check_records(trajectory, hardware)
    t = trajectory.t
    times = np.unique(np.r_[np.arange(0.0, trajectory.duration, CHECK_STEP), t])
    position, velocity, _ = trajectory.sample(times)
    start, end = t[:-1, None], t[1:, None]
    ends = [hermite(trajectory.position[:-1], trajectory.velocity[:-1], trajectory.position[1:],
                    trajectory.velocity[1:], end - start, s)[2] for s in (0.0, end - start)]
    margin = 1e-9
    for j, name in enumerate(limits.names):
        unit = limits.units[j]
        low, high = limits.lower[j], limits.upper[j]
        bad = np.flatnonzero((position[:, j] < low - margin) | (position[:, j] > high + margin))
        if bad.size:
            k = bad[0]
            raise NotWithinLimits(f"{name}: position {position[k, j]:.6g} {unit} at t = {times[k]:.3f} s is outside "
                                  f"its limits [{low:.6g}, {high:.6g}] {unit}; nothing was sent",
                                  joint=name, value=float(position[k, j]), lower=low, upper=high,
                                  time=float(times[k]))
        speed = np.abs(velocity[:, j])
        _check_magnitude(name, "velocity", f"{unit}/s", np.abs(trajectory.velocity[:, j]), t, limits.velocity[j])
        _check_magnitude(name, "velocity", f"{unit}/s", speed, times,
                         limits.velocity[j] * (1 + INTERPOLATION_ALLOWANCE))
        _check_magnitude(name, "drive velocity", f"{unit}/s", speed, times, limits.drive_velocity[j])
        worst = np.maximum(np.abs(ends[0][:, j]), np.abs(ends[1][:, j]))
        _check_magnitude(name, "acceleration", f"{unit}/s^2", worst, t[:-1], limits.acceleration[j])


def _check_magnitude(name: str, what: str, unit: str, values: np.ndarray, times: np.ndarray, limit: float) -> None:
    bad = np.flatnonzero(values > limit * (1.0 + 1e-9) + 1e-12)
    if bad.size:
        k = bad[0]
        raise NotWithinLimits(f"{name}: {what} {values[k]:.6g} {unit} at t = {times[k]:.3f} s exceeds its limit "
                              f"{limit:.6g} {unit}; nothing was sent", joint=name, value=float(values[k]),
                              lower=-limit, upper=limit, time=float(times[k]))


def _check_records(trajectory, hardware: HardwareConfig) -> None:
    milliseconds = trajectory.t * 1e3
    whole = np.rint(milliseconds)
    off = np.flatnonzero(np.abs(milliseconds - whole) > 1e-6)
    if off.size:
        raise NotWithinLimits(f"knot at t = {trajectory.t[off[0]]:.6f} s is not a whole millisecond, as PVT "
                              "records need; nothing was sent", time=float(trajectory.t[off[0]]))
    steps = np.diff(whole)
    bad = np.flatnonzero((steps < 1) | (steps > MAX_RECORD_MS))
    if bad.size:
        raise NotWithinLimits(f"record at t = {trajectory.t[bad[0]]:.3f} s spans {steps[bad[0]]:g} ms; a PVT record "
                              f"spans 1-{MAX_RECORD_MS} ms; nothing was sent", time=float(trajectory.t[bad[0]]))
    for j, axis in enumerate(hardware.axes):
        counts = axis.units.counts(trajectory.position[:, j])
        rpm = np.rint(axis.units.rpm(trajectory.velocity[:, j]))
        for values, field, what in ((counts, POSITION_FIELD, "count"), (rpm, VELOCITY_FIELD, "rpm")):
            bad = np.flatnonzero(np.abs(values) > field)
            if bad.size:
                raise NotWithinLimits(f"{axis.actuator}: {what} {values[bad[0]]:.0f} at t = "
                                      f"{trajectory.t[bad[0]]:.3f} s does not fit the PVT record; nothing was sent",
                                      joint=axis.actuator, time=float(trajectory.t[bad[0]]))
