"""End-effector tasks: a trajectory of poses sampled at a fixed time step.

From TOML (waypoint poses, segment durations, a quintic per segment with zero velocity
and acceleration at each waypoint, per coordinate or along the straight line in SE(3)) or
from CSV (sampled poses: a header ``t`` plus the task coordinates, uniform time step).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ._toml import read_text, read_toml
from .exceptions import ConfigError
from .formats import CSV_TASK_TIME_COLUMN, TASK_TOML_KEYS, first_unknown, unknown_key_message
from .validate import MAX_SAMPLES, number

PROFILES = ("quintic", "se3_line")
"""The blends between waypoints of a TOML task: quintics per coordinate, or straight lines in SE(3)."""
SPATIAL_POSE = ("x", "y", "z", "rx", "ry", "rz")


@dataclass(frozen=True)
class Task:
    """A sampled end-effector trajectory.

    Attributes:
        name: Task name.
        coordinates: Task coordinate names (as the robot's, e.g. x, y, rz).
        time: Sample times [s], shape (n+1,), uniform step ``dt``.
        poses: Poses (SI), shape (n+1, m).
        dt: Time step [s].
        source: File it came from, if any.
    """

    name: str
    coordinates: tuple[str, ...]
    time: np.ndarray
    poses: np.ndarray
    dt: float
    source: str | None = None

    @property
    def stages(self) -> int:
        """Number of time steps n."""
        return len(self.time) - 1

    def in_order(self, coordinates: Sequence[str]) -> Task:
        """This task with its pose columns in the order of ``coordinates`` where it has the same
        coordinates in another order (itself otherwise, for the robot's check to name the difference)."""
        if tuple(coordinates) == self.coordinates or sorted(coordinates) != sorted(self.coordinates):
            return self
        order = [self.coordinates.index(name) for name in coordinates]
        return replace(self, coordinates=tuple(coordinates), poses=np.ascontiguousarray(self.poses[:, order]))


def quintic_segments(poses: np.ndarray, durations: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Rest-to-rest quintic blends between consecutive poses, sampled every ``dt``.

    Each segment follows p0 + (p1 - p0) s(tau), s = 10 tau^3 - 15 tau^4 + 6 tau^5, which has
    zero velocity and acceleration at both ends.

    Returns:
        Times (n+1,) [s] and poses (n+1, m).

    Raises:
        ConfigError: If a duration is not a positive multiple of ``dt``.
    """
    times: list[np.ndarray] = [np.zeros(1)]
    samples: list[np.ndarray] = [poses[:1]]
    start = 0.0
    for index, duration in enumerate(durations):
        steps = int(round(duration / dt))
        if steps < 1 or abs(steps * dt - duration) > 1e-9 * max(1.0, duration):
            raise ConfigError(f"segment {index}: duration {duration} s is not a positive multiple of dt = {dt} s")
        tau = np.arange(1, steps + 1) / steps
        blend = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
        samples.append(poses[index] + np.outer(blend, poses[index + 1] - poses[index]))
        times.append(start + np.arange(1, steps + 1) * dt)
        start += steps * dt
    return np.concatenate(times), np.vstack(samples)


def se3_line_segments(poses: np.ndarray, durations: np.ndarray, dt: float,
                      coordinates: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Rest-to-rest straight lines in SE(3) between consecutive poses of ``x y z rx ry rz``, every ``dt``.

    On segment k the position moves on the line p_k + s (p_k+1 - p_k) and the rotation on the
    geodesic R_k exp3(s log3(R_k^T R_k+1)), R = exp3(r) of the rotation vectors r = (rx, ry, rz),
    with the quintic time law s = 10 tau^3 - 15 tau^4 + 6 tau^5 of :func:`quintic_segments`;
    each sample's rotation is given back as its rotation vector log3(R) (all relative to the
    task's reference frame).

    Returns:
        Times (n+1,) [s] and poses (n+1, 6), columns in the order of ``coordinates``.

    Raises:
        ConfigError: If a duration is not a positive multiple of ``dt``.
    """
    from .model.task_coordinates import ANGULAR_COORDINATES, exp3, log3

    time, linear = quintic_segments(poses, durations, dt)
    progress = quintic_segments(np.arange(len(poses), dtype=float)[:, None], durations, dt)[1][:, 0]
    segment = np.minimum(np.floor(progress).astype(int), len(poses) - 2)
    blend = (progress - segment)[:, None]
    columns = [coordinates.index(name) for name in ANGULAR_COORDINATES]
    rotations = exp3(poses[:, columns])
    steps = log3(np.swapaxes(rotations[:-1], 1, 2) @ rotations[1:])             # (segments, 3)
    sampled = linear.copy()
    sampled[:, columns] = log3(rotations[segment] @ exp3(blend * steps[segment]))
    return time, sampled


def _field(data: dict, key: str, source: str):
    if key not in data:
        raise ConfigError(f"{source}: missing field {key!r}")
    return data[key]


def _number_list(value, key: str, source: str) -> list:
    if not isinstance(value, list):
        raise ConfigError(f"{source}: {key}: expected a list, found {type(value).__name__} {value!r:.60}")
    return value


def _poses(value, coordinates: tuple[str, ...], source: str) -> np.ndarray:
    rows = _number_list(value, "poses", source)
    if len(rows) < 2:
        raise ConfigError(f"{source}: poses: expected at least 2 poses, found {len(rows)}")
    for index, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != len(coordinates):
            raise ConfigError(f"{source}: poses[{index}]: expected a list of {len(coordinates)} numbers "
                              f"({', '.join(coordinates)}), found {row!r:.60}")
        for column, entry in enumerate(row):
            number(entry, f"{source}: poses[{index}][{column}] ({coordinates[column]})", ConfigError)
    return np.array(rows, dtype=float)


def task_from_toml(path: str | Path, dt: float | None = None) -> Task:
    """Read a TOML task (``coordinates``, ``poses``, ``durations``, ``dt``, ``profile``).

    Args:
        path: The file.
        dt: Override of the file's time step [s].

    Raises:
        ConfigError: A missing, unknown or malformed field, naming the file and the field; a
            task of more than :data:`~redres.validate.MAX_SAMPLES` samples.
    """
    source = str(path)
    data = read_toml(path, "task")
    unknown = first_unknown(data, TASK_TOML_KEYS)
    if unknown is not None:
        raise ConfigError(f"{source}: {unknown_key_message(unknown, TASK_TOML_KEYS)}")
    names = _number_list(_field(data, "coordinates", source), "coordinates", source)
    if not names or not all(isinstance(c, str) and c for c in names) or len(set(names)) != len(names):
        raise ConfigError(f"{source}: coordinates: expected a list of distinct names such as [\"x\", \"y\", "
                          f"\"rz\"], found {names!r:.60}")
    coordinates = tuple(names)
    if dt is None:
        step = number(_field(data, "dt", source), f"{source}: dt", ConfigError, positive=True)
    else:
        step = number(dt, "dt", ConfigError, positive=True)
    profile = data.get("profile", "quintic")
    if profile not in PROFILES:
        raise ConfigError(f"{source}: profile: {profile!r} is not supported (use {' or '.join(map(repr, PROFILES))})")
    if profile == "se3_line" and sorted(coordinates) != sorted(SPATIAL_POSE):
        raise ConfigError(f"{source}: profile: 'se3_line' needs the coordinates {list(SPATIAL_POSE)} (in any order), "
                          f"found {list(coordinates)}")
    name = data.get("name", Path(path).stem)
    if not isinstance(name, str):
        raise ConfigError(f"{source}: name: expected a string, found {name!r:.60}")
    poses = _poses(_field(data, "poses", source), coordinates, source)
    listed = _number_list(_field(data, "durations", source), "durations", source)
    if len(listed) != len(poses) - 1:
        raise ConfigError(f"{source}: durations: expected {len(poses) - 1} values, one per segment, "
                          f"found {len(listed)}")
    durations = np.array([number(d, f"{source}: durations[{i}]", ConfigError, positive=True)
                          for i, d in enumerate(listed)])
    samples = durations.sum() / step + 1
    if samples > MAX_SAMPLES:
        raise ConfigError(f"{source}: dt = {step:g} s over {durations.sum():g} s would need {samples:.3g} "
                          f"samples; at most {MAX_SAMPLES:,} (a larger dt, or a shorter task)")
    try:
        time, sampled = (quintic_segments(poses, durations, step) if profile == "quintic"
                         else se3_line_segments(poses, durations, step, coordinates))
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None
    return Task(name, coordinates, time, sampled, step, source)


def task_from_csv(path: str | Path) -> Task:
    """Read sampled poses from CSV: header ``t,<coordinates...>``, uniform time step [s].

    Raises:
        ConfigError: Missing header fields, non-numbers (naming the line), a non-uniform step,
            fewer than two samples, more than :data:`~redres.validate.MAX_SAMPLES`.
    """
    source = str(path)
    try:
        rows = [row for row in csv.reader(io.StringIO(read_text(path, "task"), newline=""))]
    except csv.Error as error:
        raise ConfigError(f"{source}: not a valid CSV file ({error})") from None
    if not rows or not rows[0] or rows[0][0].strip() != CSV_TASK_TIME_COLUMN:
        found = rows[0] if rows else []
        raise ConfigError(f"{source}: line 1: expected a header 't,<coordinates>', found {found!r:.60}")
    coordinates = tuple(c.strip() for c in rows[0][1:])
    if not coordinates or not all(coordinates) or len(set(coordinates)) != len(coordinates):
        raise ConfigError(f"{source}: line 1: expected distinct coordinate names after 't', found {rows[0]!r:.60}")
    if len(rows) < 3:
        raise ConfigError(f"{source}: expected at least two samples, found {len(rows) - 1}")
    if len(rows) - 1 > MAX_SAMPLES:
        raise ConfigError(f"{source}: {len(rows) - 1} samples; at most {MAX_SAMPLES:,}")
    values = []
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(coordinates) + 1:
            raise ConfigError(f"{source}: line {line}: expected {len(coordinates) + 1} values, found {len(row)}")
        try:
            values.append([float(v) for v in row])
        except ValueError:
            raise ConfigError(f"{source}: line {line}: not a number in {row}") from None
    array = np.array(values)
    if not np.all(np.isfinite(array)):
        line, column = np.argwhere(~np.isfinite(array))[0]
        name = ("t",) + coordinates
        raise ConfigError(f"{source}: line {line + 2}: {name[column]} is {array[line, column]}, not a finite number")
    steps = np.diff(array[:, 0])
    wrong = (steps <= 0) | (np.abs(steps - steps[0]) > 1e-9)
    if wrong.any():
        k = int(np.argmax(wrong))  # steps[k] leads from line k + 2 to line k + 3
        raise ConfigError(f"{source}: line {k + 3}: time step {steps[k]:.6g} s; the times must increase by one "
                          f"uniform step (the first is {steps[0]:.6g} s)")
    return Task(Path(path).stem, coordinates, array[:, 0] - array[0, 0], array[:, 1:], float(steps[0]), source)


def load_task(path: str | Path, dt: float | None = None) -> Task:
    """A task from a ``.toml`` or ``.csv`` file.

    Raises:
        ConfigError: Unknown extension or invalid file.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".toml":
        return task_from_toml(path, dt)
    if suffix == ".csv":
        if dt is not None:
            raise ConfigError(f"{path}: a CSV task has its own time step; do not pass dt")
        return task_from_csv(path)
    raise ConfigError(f"{path}: a task file must be .toml or .csv")
