"""The hardware file (TOML): the bus, the motion settings and one drive per actuator.

Units are in the key names: ``_qc`` encoder quadcounts, ``_rpm`` and ``_rpm_s`` at the
motor, ``_ms`` milliseconds, ``_m`` metres. See ``redres/robots/3prrr/hardware.toml``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from .._toml import read_toml
from ..exceptions import ConfigError
from .units import AxisUnits


@dataclass(frozen=True)
class AxisConfig:
    """One drive.

    Attributes:
        actuator: The actuated joint it drives (a name of the robot description).
        node_id: Its CANopen node id (1-127).
        units: Joint to drive units.
        max_velocity_rpm: Its speed limit (0x607F) [rpm].
        max_acceleration_rpm_s: Its acceleration limit (0x60C5) [rpm/s].
    """

    actuator: str
    node_id: int
    units: AxisUnits
    max_velocity_rpm: float
    max_acceleration_rpm_s: float


@dataclass(frozen=True)
class HardwareConfig:
    """A hardware file, checked against the robot it drives.

    Attributes:
        source: The file.
        interface, channel, bitrate: The python-can bus (bitrate [bit/s]).
        host_node_id: Node id of the host's heartbeat.
        heartbeat_ms, heartbeat_timeout_ms: Heartbeat period and the time without one
            after which the run stops [ms].
        record_period_ms: Time between PVT records [ms].
        buffer_target: Records kept in each drive's FIFO while streaming.
        following_error_qc: Following-error window (0x6065) [qc].
        quick_stop_rpm_s: Deceleration of a halt (0x6085) [rpm/s].
        approach_rpm, approach_rpm_s: Speed and acceleration of the move to the first point.
        axes: The drives of the robot's actuators, in the robot's actuator order (axes of
            locked joints are left out: they are not driven).
    """

    source: Path | None
    interface: str
    channel: str
    bitrate: int
    host_node_id: int
    heartbeat_ms: int
    heartbeat_timeout_ms: int
    record_period_ms: int
    buffer_target: int
    following_error_qc: int
    quick_stop_rpm_s: float
    approach_rpm: float
    approach_rpm_s: float
    axes: list[AxisConfig]

    def axis(self, actuator: str) -> AxisConfig:
        """The drive of ``actuator``."""
        return next(a for a in self.axes if a.actuator == actuator)


_BUS = {"interface": str, "channel": str, "bitrate": int, "host_node_id": int, "heartbeat_ms": int,
        "heartbeat_timeout_ms": int}
_MOTION = {"record_period_ms": int, "buffer_target": int, "following_error_qc": int, "quick_stop_rpm_s": float,
           "approach_rpm": float, "approach_rpm_s": float}
_AXIS = {"actuator": str, "node_id": int, "encoder_cpt": int, "direction": int, "offset_qc": int,
         "max_velocity_rpm": float, "max_acceleration_rpm_s": float, "gear_ratio": float, "lead_m": float}
_OPTIONAL = {"direction", "offset_qc", "gear_ratio", "lead_m"}


def bundled_hardware(robot_name: str) -> Path | None:
    """The hardware file bundled with robot ``robot_name``, if there is one."""
    path = Path(str(resources.files("redres") / "robots" / robot_name / "hardware.toml"))
    return path if path.is_file() else None


def load_hardware(path: str | os.PathLike, robot) -> HardwareConfig:
    """Read and check a hardware file for ``robot``.

    Args:
        path: The TOML file.
        robot: The :class:`redres.RobotModel` it drives (actuator names, reductions,
            joint types).

    Raises:
        ConfigError: Missing or unknown keys, wrong types or ranges, an actuator the robot
            does not have or one without a drive, a node id used twice, a gear ratio or
            lead that disagrees with the description's transmission.
    """
    path = Path(path)
    data = read_toml(path, "hardware")
    unknown = set(data) - {"bus", "motion", "axis"}
    if unknown:
        raise ConfigError(f"{path}: unknown tables {sorted(unknown)}; known: bus, motion, axis")
    bus = _table(path, "[bus]", data.get("bus"), _BUS, set())
    motion = _table(path, "[motion]", data.get("motion"), _MOTION, set())
    _check_range(path, "[bus] host_node_id", bus["host_node_id"], 1, 127)
    _check_range(path, "[bus] bitrate", bus["bitrate"], 10_000, 1_000_000)
    for key in ("heartbeat_ms", "heartbeat_timeout_ms"):
        _check_range(path, f"[bus] {key}", bus[key], 1, 65535)
    if bus["heartbeat_timeout_ms"] <= bus["heartbeat_ms"]:
        raise ConfigError(f"{path}: [bus] heartbeat_timeout_ms must exceed heartbeat_ms")
    _check_range(path, "[motion] record_period_ms", motion["record_period_ms"], 1, 255)
    _check_range(path, "[motion] buffer_target", motion["buffer_target"], 8, 56)
    _check_range(path, "[motion] following_error_qc", motion["following_error_qc"], 1, 2**31 - 1)
    for key in ("quick_stop_rpm_s", "approach_rpm", "approach_rpm_s"):
        if not motion[key] > 0:
            raise ConfigError(f"{path}: [motion] {key} must be > 0, got {motion[key]}")
    tables = data.get("axis", [])
    if not isinstance(tables, list):
        raise ConfigError(f"{path}: 'axis' must be an array of tables ([[axis]])")
    driven = {}
    node_ids: dict[int, str] = {}
    for number, table in enumerate(tables, start=1):
        where = f"[[axis]] #{number}"
        axis = _table(path, where, table, _AXIS, _OPTIONAL)
        name = axis["actuator"]
        where = f"[[axis]] #{number} ({name})"
        if name not in robot.actuated_names and name not in robot.locked_names:
            raise ConfigError(f"{path}: {where}: robot {robot.name!r} has no actuator {name!r}; "
                              f"its actuators: {', '.join(robot.actuated_names)}")
        if name in node_ids.values():
            raise ConfigError(f"{path}: {where}: actuator {name!r} has two drives")
        _check_range(path, f"{where} node_id", axis["node_id"], 1, 127)
        if axis["node_id"] == bus["host_node_id"]:
            raise ConfigError(f"{path}: {where}: node_id {axis['node_id']} is the host's ([bus] host_node_id)")
        if axis["node_id"] in node_ids:
            raise ConfigError(f"{path}: {where}: node_id {axis['node_id']} is also the drive of "
                              f"{node_ids[axis['node_id']]!r}")
        node_ids[axis["node_id"]] = name
        if name in robot.locked_names:
            continue
        driven[name] = _axis(path, where, axis, robot)
    missing = [name for name in robot.actuated_names if name not in driven]
    if missing:
        raise ConfigError(f"{path}: no [[axis]] for actuators {missing}")
    return HardwareConfig(source=path, **bus, **motion, axes=[driven[name] for name in robot.actuated_names])


def _table(path: Path, where: str, table, keys: dict[str, type], optional: set[str]) -> dict:
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: missing table {where}")
    unknown = sorted(set(table) - set(keys))
    if unknown:
        raise ConfigError(f"{path}: {where}: unknown keys {unknown}; known: {', '.join(keys)}")
    missing = [key for key in keys if key not in table and key not in optional]
    if missing:
        raise ConfigError(f"{path}: {where}: missing keys {missing}")
    values = {}
    for key, value in table.items():
        kind = keys[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or isinstance(value, bool):
            raise ConfigError(f"{path}: {where}: {key} must be {'a number' if kind is float else kind.__name__}, "
                              f"got {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{path}: {where}: {key} must be finite, got {value}")
        values[key] = value
    return values


def _check_range(path: Path, where: str, value: int, lower: int, upper: int) -> None:
    if not lower <= value <= upper:
        raise ConfigError(f"{path}: {where} must be in [{lower}, {upper}], got {value}")


def _axis(path: Path, where: str, axis: dict, robot) -> AxisConfig:
    name = axis["actuator"]
    reduction = float(robot.reductions[robot.actuated_names.index(name)])
    joint = robot.model.joints[robot.model.getJointId(name)]
    prismatic = joint.shortname().startswith("JointModelP")
    if "gear_ratio" in axis:
        if prismatic and "lead_m" not in axis:
            raise ConfigError(f"{path}: {where}: a prismatic axis with gear_ratio needs lead_m")
        expected = axis["gear_ratio"] * (2.0 * math.pi / axis["lead_m"] if prismatic else 1.0)
        if not math.isclose(abs(reduction), expected, rel_tol=1e-6):
            raise ConfigError(f"{path}: {where}: gear_ratio {axis['gear_ratio']:g}"
                              + (f" and lead_m {axis['lead_m']:g}" if prismatic else "")
                              + f" give {expected:.6g} motor rad per joint unit, the description's "
                              f"<transmission> mechanicalReduction is {reduction:.6g}")
    elif "lead_m" in axis:
        raise ConfigError(f"{path}: {where}: lead_m is checked with gear_ratio; give both")
    if "lead_m" in axis and not prismatic:
        raise ConfigError(f"{path}: {where}: lead_m given for {name!r}, which is not a prismatic joint")
    _check_range(path, f"{where} encoder_cpt", axis["encoder_cpt"], 1, 2**20)
    direction = axis.get("direction", 1)
    if direction not in (1, -1):
        raise ConfigError(f"{path}: {where}: direction must be 1 or -1, got {direction}")
    for key in ("max_velocity_rpm", "max_acceleration_rpm_s"):
        if not axis[key] > 0:
            raise ConfigError(f"{path}: {where}: {key} must be > 0, got {axis[key]}")
    if axis["max_velocity_rpm"] > 25000:
        raise ConfigError(f"{path}: {where}: max_velocity_rpm {axis['max_velocity_rpm']:g} exceeds the "
                          "EPOS2's 25000 rpm")
    units = AxisUnits(reduction=reduction, encoder_cpt=axis["encoder_cpt"], direction=direction,
                      offset_qc=axis.get("offset_qc", 0))
    return AxisConfig(actuator=name, node_id=axis["node_id"], units=units,
                      max_velocity_rpm=axis["max_velocity_rpm"],
                      max_acceleration_rpm_s=axis["max_acceleration_rpm_s"])
