"""Plans as self-describing files: an ``.npz`` of arrays plus a JSON ``meta`` string.

A plan is written atomically (a temporary file in the same folder, flushed, then
renamed), so a reader never sees half a plan; the file gets the permissions of any new
file (0666 less the umask). The meta names the unit of every array (``meta["units"]``)
and holds no absolute path: a source file beneath the plan's folder is recorded relative
to it, any other by its name alone.
"""

from __future__ import annotations

import glob
import json
import os
import secrets
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np

from ..exceptions import PlanFileError
from ..model.task_coordinates import ANGULAR_COORDINATES

if TYPE_CHECKING:
    import pinocchio as pin

    from ..model.robot_model import RobotModel

try:
    import fcntl
except ImportError:  # pragma: no cover: Windows
    fcntl = None  # type: ignore[assignment]

FORMAT = "redres-plan"
FORMAT_VERSION = 2
"""2: ``q_names``, ``meta["units"]``, source paths relative or names only."""

SOURCE_KEYS = ("task_source", "config_source")
"""Meta entries that name files."""


@dataclass
class Plan:
    """The inputs of all actuators along a task, with how they were made.

    Attributes:
        t: Times [s], shape (n+1,).
        pose: End-effector poses (SI), shape (n+1, m).
        zeta_ref: Gradient-projection reference of the redundant joints, (n+1, Nr).
        zeta, zeta_vel, zeta_acc: Smoothed redundant joints and their rates, (n+1, Nr).
        jerk: Jerk of the redundant joints, (n, Nr).
        actuated: All actuated joint values, (n+1, actuators), order ``actuated_names``.
        actuated_names: Names of the actuated joints.
        q: Configurations, (n+1, nq), columns named by ``q_names``.
        type2: Inverse condition number of A along the plan (0 at a type-II singularity), (n+1,).
        det_a: det A along the plan, (n+1,).
        q_names: Names of the columns of ``q`` (see :func:`configuration_columns`).
        meta: robot, variant, task, dt, weights, limits, working mode, version, the gradient
            projection's accuracy and knots, timing, the units of every array (``units``)...
    """

    t: np.ndarray
    pose: np.ndarray
    zeta_ref: np.ndarray
    zeta: np.ndarray
    zeta_vel: np.ndarray
    zeta_acc: np.ndarray
    jerk: np.ndarray
    actuated: np.ndarray
    actuated_names: list[str]
    q: np.ndarray
    type2: np.ndarray
    det_a: np.ndarray
    q_names: list[str]
    meta: dict = field(default_factory=dict)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the plan to ``path`` (``.npz``) atomically; return the path.

        Raises:
            PlanFileError: The folder does not exist or cannot be written.
        """
        path = Path(path)
        if not path.parent.is_dir():
            raise PlanFileError(f"{path}: folder {path.parent} does not exist")
        arrays = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("meta",) + _NAME_LISTS}
        check_arrays({**arrays, **{name: getattr(self, name) for name in _NAME_LISTS}}, f"{path}: not saved")
        for name in _NAME_LISTS:
            arrays[name] = np.array(getattr(self, name), dtype=str)
        meta = dict(self.meta, format=FORMAT, format_version=FORMAT_VERSION)
        for key in SOURCE_KEYS:
            if meta.get(key) is not None:
                meta[key] = _portable(Path(meta[key]), path.parent)
        try:
            arrays["meta"] = np.array(json.dumps(meta, sort_keys=True))
        except (TypeError, ValueError) as error:
            raise PlanFileError(f"{path}: not saved: meta is not JSON ({error})") from None
        try:
            write_npz_atomically(path, arrays, lambda error: PlanFileError(
                f"{path}: cannot write in folder {path.parent}: {error.strerror}"))
        except OSError as error:  # a full disk, a file-size limit, an I/O error
            raise PlanFileError(f"{path}: cannot write the plan: {error.strerror or error} (nothing written; "
                                "a plan there before is unchanged)") from None
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Plan:
        """Read a plan written by :meth:`save`.

        Raises:
            PlanFileError: Missing, truncated, or not a redres plan (names the missing key).
        """
        path = Path(path)
        if not path.exists():
            raise PlanFileError(f"{path}: no such plan file")
        if not path.is_file():
            raise PlanFileError(f"{path}: not a file, expected a .npz plan")
        try:
            contents = _read_archive(path)
        except (OSError, ValueError, EOFError, NotImplementedError, zipfile.BadZipFile,
                zipfile.LargeZipFile) as error:
            raise PlanFileError(f"{path}: not a readable .npz plan ({error})") from None
        names = [f.name for f in fields(cls)]
        missing = [name for name in names if name not in contents]
        if missing:
            raise PlanFileError(f"{path}: not a redres plan, missing keys {missing}")
        try:
            meta = json.loads(str(contents["meta"]))
        except (json.JSONDecodeError, RecursionError) as error:
            raise PlanFileError(f"{path}: meta is not valid JSON ({error})") from None
        if not isinstance(meta, dict):
            raise PlanFileError(f"{path}: meta: expected a JSON object, found a {type(meta).__name__}")
        if meta.get("format") != FORMAT:
            raise PlanFileError(f"{path}: meta does not say format={FORMAT!r}")
        values: dict[str, Any] = {name: contents[name] for name in names}
        for name in _NAME_LISTS:
            if values[name].dtype.kind not in "US" or values[name].ndim != 1:
                raise PlanFileError(f"{path}: {name}: expected a list of names")
            values[name] = [str(n) for n in contents[name]]
        values["meta"] = meta
        check_arrays(values, str(path))
        return cls(**values)


def write_npz_atomically(path: Path, arrays: dict[str, Any],
                         unwritable: Callable[[OSError], Exception]) -> None:
    """Write ``arrays`` as an ``.npz`` at ``path`` atomically (see :func:`write_atomically`)."""
    write_atomically(path, lambda stream: np.savez(stream, **arrays), unwritable)


def write_atomically(path: Path, write: Callable[[BinaryIO], object],
                     unwritable: Callable[[OSError], Exception]) -> None:
    """Write a file at ``path`` by ``write(stream)``: into a new file beside it, flushed, then
    renamed over it, so that a reader sees the old file or the whole new one.

    Args:
        unwritable: Makes the error to raise when the folder cannot be written.

    Temporary files beside ``path`` left by a write that was killed are removed first
    (:func:`remove_orphans`).

    Raises:
        OSError: Writing failed (nothing is left behind).
    """
    remove_orphans(path)
    try:
        descriptor, temporary = _new_file_beside(path)
    except OSError as error:
        raise unwritable(error) from None
    try:
        with os.fdopen(descriptor, "wb") as stream:
            _hold(stream.fileno())
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


_NAME_LISTS = ("actuated_names", "q_names")
"""Fields that are lists of names (stored as string arrays)."""


def _portable(source: Path, folder: Path) -> str:
    """``source`` relative to ``folder`` where it lies beneath it, else its name alone."""
    try:
        return Path(os.path.abspath(source)).relative_to(os.path.abspath(folder)).as_posix()
    except ValueError:
        return source.name


def _joint_unit(joint: pin.JointModel) -> str:
    """Unit of a joint's coordinates: m for a prismatic joint, rad for any other."""
    shortname = joint.shortname()
    return "m" if shortname.startswith("JointModelP") and not shortname.startswith("JointModelPlanar") else "rad"


def configuration_columns(model: pin.Model) -> tuple[list[str], list[str]]:
    """Names and units of the columns of a configuration q of ``model``.

    A 1-DOF joint's column is its name, in m (prismatic) or rad; a continuous joint's two
    columns are ``<name>.cos`` and ``<name>.sin``, unitless; any other joint's columns are
    ``<name>.0``, ``<name>.1``... in its own unit (rad; unitless for a quaternion's).
    """
    names: list[str] = []
    units: list[str] = []
    for index in range(1, model.njoints):
        joint, name = model.joints[index], model.names[index]
        if joint.nq == 1:
            names.append(name)
            units.append(_joint_unit(joint))
        elif joint.nq == 2 and joint.nv == 1:
            names += [f"{name}.cos", f"{name}.sin"]
            units += ["1", "1"]
        else:
            names += [f"{name}.{k}" for k in range(joint.nq)]
            units += [_joint_unit(joint) if joint.nq == joint.nv else "1"] * joint.nq
    return names, units


def array_units(robot: RobotModel) -> dict:
    """The unit of every array of a plan of ``robot`` (a list: per column), and of its limits."""
    joint_units = {robot.model.names[i]: _joint_unit(robot.model.joints[i]) for i in range(1, robot.model.njoints)}
    redundant = [joint_units[name] for name in robot.redundant_names]

    def rate(order: str) -> list[str]:
        return [f"{unit}/{order}" for unit in redundant]

    return {
        "t": "s",
        "pose": ["rad" if name in ANGULAR_COORDINATES else "m" for name in robot.task_coordinates],
        "zeta_ref": redundant, "zeta": redundant, "zeta_vel": rate("s"), "zeta_acc": rate("s^2"),
        "jerk": rate("s^3"),
        "actuated": [joint_units[name] for name in robot.actuated_names],
        "q": configuration_columns(robot.model)[1],
        "type2": "1",
        "det_a": "arbitrary scale: its sign tells the side of a type-II singularity",
        "limits": {"position": redundant, "velocity": rate("s"), "acceleration": rate("s^2"), "jerk": rate("s^3")},
    }


MAX_PLAN_BYTES = 4 << 30
"""Largest plan file member read [bytes] (a plan of :data:`redres.validate.MAX_SAMPLES` samples
needs some hundreds of MB); checked on the zip and npy headers before anything is allocated."""

_SAMPLED = ("t", "pose", "zeta_ref", "zeta", "zeta_vel", "zeta_acc", "actuated", "q", "type2", "det_a")
"""The arrays of one row per sample (n+1 rows); ``jerk`` has one per step (n)."""

_SAME_COLUMNS = ("zeta_ref", "zeta", "zeta_vel", "zeta_acc", "jerk")
"""Arrays of one column per redundant joint."""


def check_arrays(values: dict, where: str) -> None:
    """Check a plan's arrays: numbers, finite, and of shapes that agree (n+1 samples, n jerks,
    one column per redundant joint, one per actuated joint name), increasing times.

    Raises:
        PlanFileError: Naming the array and what is wrong, prefixed by ``where``.
    """
    arrays = {}
    for name in _SAMPLED + ("jerk",):
        array = np.asarray(values[name])
        if array.dtype.kind not in "fiub":
            raise PlanFileError(f"{where}: {name}: expected numbers, found dtype {array.dtype}")
        if array.ndim != (1 if name in ("t", "type2", "det_a") else 2):
            raise PlanFileError(f"{where}: {name}: expected {1 if name in ('t', 'type2', 'det_a') else 2} "
                                f"dimensions, found shape {array.shape}")
        arrays[name] = array
    samples = len(arrays["t"])
    if samples < 2:
        raise PlanFileError(f"{where}: t: expected at least 2 samples, found {samples}")
    for name in _SAMPLED:
        if len(arrays[name]) != samples:
            raise PlanFileError(f"{where}: {name}: {len(arrays[name])} rows, but t has {samples} samples")
    if len(arrays["jerk"]) != samples - 1:
        raise PlanFileError(f"{where}: jerk: {len(arrays['jerk'])} rows, expected one per step ({samples - 1})")
    columns = arrays["zeta"].shape[1]
    for name in _SAME_COLUMNS:
        if arrays[name].shape[1] != columns:
            raise PlanFileError(f"{where}: {name}: {arrays[name].shape[1]} columns, but zeta has {columns}")
    for name, names in (("actuated", "actuated_names"), ("q", "q_names")):
        if arrays[name].shape[1] != len(values[names]):
            raise PlanFileError(f"{where}: {name}: {arrays[name].shape[1]} columns, but {len(values[names])} {names}")
    for name, array in arrays.items():
        if not np.all(np.isfinite(array)):
            row = int(np.argwhere(~np.isfinite(array))[0][0])
            time = f" (t = {arrays['t'][row]:.4g} s)" if name != "t" and np.isfinite(arrays["t"][row]) else ""
            raise PlanFileError(f"{where}: {name}: not finite at row {row}{time}")
    if np.any(np.diff(arrays["t"]) <= 0):
        row = int(np.argmax(np.diff(arrays["t"]) <= 0)) + 1
        raise PlanFileError(f"{where}: t: times must increase, row {row} does not")


_HEADER_READERS = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}


def _read_archive(path: Path) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz``, after checking every member's declared sizes (zip and npy
    headers) against the file and :data:`MAX_PLAN_BYTES`, so that no header makes us allocate."""
    if not zipfile.is_zipfile(path):
        raise ValueError("not a zip archive")
    size = path.stat().st_size
    contents = {}
    with zipfile.ZipFile(path) as archive:
        for info in archive.infolist():
            stored = info.compress_type == zipfile.ZIP_STORED
            if info.file_size > MAX_PLAN_BYTES or (stored and info.file_size > size):
                raise ValueError(f"member {info.filename!r} declares {info.file_size:,} bytes in a file of "
                                 f"{size:,}")
            with archive.open(info) as stream:
                version = np.lib.format.read_magic(stream)
                if version not in _HEADER_READERS:
                    raise ValueError(f"member {info.filename!r}: npy format version {version} is not supported")
                shape, _, dtype = _HEADER_READERS[version](stream)
                if dtype.hasobject:
                    raise ValueError(f"member {info.filename!r} holds Python objects")
                needed = int(np.prod(shape, dtype=object)) * dtype.itemsize
                if needed > info.file_size:
                    raise ValueError(f"member {info.filename!r} declares an array of {needed:,} bytes in "
                                     f"{info.file_size:,}")
            with archive.open(info) as stream:
                name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
                contents[name] = np.lib.format.read_array(stream, allow_pickle=False)
    return contents


def _hold(descriptor: int) -> None:
    """Lock a temporary file while it is written, so :func:`remove_orphans` leaves it alone."""
    if fcntl is not None:
        fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)


def remove_orphans(path: Path) -> list[Path]:
    """Remove the temporary files beside ``path`` that a killed write left (no process holds
    their lock); return them. A write in progress (locked) is left alone."""
    removed = []
    if fcntl is None:  # pragma: no cover: no advisory locks (Windows)
        return removed
    for candidate in path.parent.glob(f".{glob.escape(path.name)}.*.tmp"):
        try:
            descriptor = os.open(candidate, os.O_RDONLY)
        except OSError:
            continue
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
            candidate.unlink(missing_ok=True)
            removed.append(candidate)
        except OSError:
            continue  # a live writer holds it
        finally:
            os.close(descriptor)
    return removed


def _new_file_beside(path: Path) -> tuple[int, Path]:
    """A new, uniquely named file in ``path``'s folder, opened for writing, with the permissions
    of a new file (0666 less the umask; tempfile's files are private to their owner)."""
    while True:  # a name taken already (48 random bits): draw another
        candidate = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
        try:
            return os.open(candidate, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), candidate
        except FileExistsError:
            continue
