"""End-effector tasks: a trajectory of poses sampled at a fixed time step.

From TOML (waypoint poses, segment durations, a quintic per segment with zero velocity
and acceleration at each waypoint) or from CSV (sampled poses: a header ``t`` plus the
task coordinates, uniform time step).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._toml import read_toml
from .exceptions import ConfigError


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


def _field(data: dict, key: str, source: str):
    if key not in data:
        raise ConfigError(f"{source}: missing field {key!r}")
    return data[key]


def _positive(value, key: str, source: str) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{source}: field {key!r} must be a number, got {value!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise ConfigError(f"{source}: field {key!r} must be finite and > 0, got {value}")
    return value


def task_from_toml(path: str | Path, dt: float | None = None) -> Task:
    """Read a TOML task (``coordinates``, ``poses``, ``durations``, ``dt``, ``profile``).

    Args:
        path: The file.
        dt: Override of the file's time step [s].

    Raises:
        ConfigError: A missing or malformed field, naming the file and the field.
    """
    source = str(path)
    data = read_toml(path, "task")
    coordinates = tuple(str(c) for c in _field(data, "coordinates", source))
    step = _positive(dt if dt is not None else _field(data, "dt", source), "dt", source)
    profile = data.get("profile", "quintic")
    if profile != "quintic":
        raise ConfigError(f"{source}: profile {profile!r} is not supported (use 'quintic')")
    try:
        poses = np.array(_field(data, "poses", source), dtype=float)
        durations = np.array(_field(data, "durations", source), dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{source}: 'poses' and 'durations' must be numbers") from None
    if poses.ndim != 2 or poses.shape[1] != len(coordinates) or len(poses) < 2:
        raise ConfigError(f"{source}: 'poses' must be a list of at least 2 poses of {len(coordinates)} "
                          f"values ({', '.join(coordinates)})")
    if durations.shape != (len(poses) - 1,):
        raise ConfigError(f"{source}: 'durations' must hold {len(poses) - 1} values, one per segment")
    if not np.all(np.isfinite(poses)):
        raise ConfigError(f"{source}: 'poses' must be finite")
    for index, duration in enumerate(durations):
        _positive(duration, f"durations[{index}]", source)
    try:
        time, samples = quintic_segments(poses, durations, step)
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None
    return Task(str(data.get("name", Path(path).stem)), coordinates, time, samples, step, source)


def task_from_csv(path: str | Path) -> Task:
    """Read sampled poses from CSV: header ``t,<coordinates...>``, uniform time step [s].

    Raises:
        ConfigError: Missing header fields, non-numbers (naming the line), a non-uniform step.
    """
    source = str(path)
    try:
        with open(path, newline="") as stream:
            rows = list(csv.reader(stream))
    except FileNotFoundError:
        raise ConfigError(f"{source}: no such task file") from None
    if len(rows) < 3 or not rows[0] or rows[0][0].strip() != "t":
        raise ConfigError(f"{source}: expected a header 't,<coordinates>' and at least two samples")
    coordinates = tuple(c.strip() for c in rows[0][1:])
    values = []
    for line, row in enumerate(rows[1:], start=2):
        try:
            values.append([float(v) for v in row])
        except ValueError:
            raise ConfigError(f"{source}: line {line}: not a number in {row}") from None
        if len(row) != len(coordinates) + 1:
            raise ConfigError(f"{source}: line {line}: expected {len(coordinates) + 1} values")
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
