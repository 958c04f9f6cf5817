"""Plans as self-describing files: an ``.npz`` of arrays plus a JSON ``meta`` string.

A plan is written atomically (a temporary file in the same folder, flushed, then
renamed), so a reader never sees half a plan; the file gets the permissions of any new
file (0666 less the umask).
"""

from __future__ import annotations

import json
import os
import secrets
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import BinaryIO

import numpy as np

from ..exceptions import PlanFileError

FORMAT = "redres-plan"
FORMAT_VERSION = 1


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
        q: Configurations, (n+1, nq).
        type2: Inverse condition number of A along the plan (0 at a type-II singularity), (n+1,).
        det_a: det A along the plan, (n+1,).
        meta: robot, variant, task, dt, weights, limits, working mode, version, the gradient
            projection's accuracy and knots, timing...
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
    meta: dict = field(default_factory=dict)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the plan to ``path`` (``.npz``) atomically; return the path.

        Raises:
            PlanFileError: The folder does not exist or cannot be written.
        """
        path = Path(path)
        if not path.parent.is_dir():
            raise PlanFileError(f"{path}: folder {path.parent} does not exist")
        arrays = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("meta", "actuated_names")}
        arrays["actuated_names"] = np.array(self.actuated_names, dtype=str)
        meta = dict(self.meta, format=FORMAT, format_version=FORMAT_VERSION)
        arrays["meta"] = np.array(json.dumps(meta, sort_keys=True))
        write_npz_atomically(path, arrays, lambda error: PlanFileError(
            f"{path}: cannot write in folder {path.parent}: {error.strerror}"))
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Plan":
        """Read a plan written by :meth:`save`.

        Raises:
            PlanFileError: Missing, truncated, or not a redres plan (names the missing key).
        """
        path = Path(path)
        if path.is_file() and not zipfile.is_zipfile(path):
            raise PlanFileError(f"{path}: not a readable .npz plan (not a zip archive)")
        try:
            with np.load(path, allow_pickle=False) as archive:
                contents = {key: archive[key] for key in archive.files}
        except FileNotFoundError:
            raise PlanFileError(f"{path}: no such plan file") from None
        except (OSError, ValueError, zipfile.BadZipFile) as error:
            raise PlanFileError(f"{path}: not a readable .npz plan ({error})") from None
        names = [f.name for f in fields(cls)]
        missing = [name for name in names if name not in contents]
        if missing:
            raise PlanFileError(f"{path}: not a redres plan, missing keys {missing}")
        try:
            meta = json.loads(str(contents["meta"]))
        except json.JSONDecodeError as error:
            raise PlanFileError(f"{path}: meta is not valid JSON ({error})") from None
        if meta.get("format") != FORMAT:
            raise PlanFileError(f"{path}: meta does not say format={FORMAT!r}")
        values = {name: contents[name] for name in names}
        values["actuated_names"] = [str(n) for n in contents["actuated_names"]]
        values["meta"] = meta
        return cls(**values)


def write_npz_atomically(path: Path, arrays: dict[str, np.ndarray],
                         unwritable: Callable[[OSError], Exception]) -> None:
    """Write ``arrays`` as an ``.npz`` at ``path`` atomically (see :func:`write_atomically`)."""
    write_atomically(path, lambda stream: np.savez(stream, **arrays), unwritable)


def write_atomically(path: Path, write: Callable[[BinaryIO], object],
                     unwritable: Callable[[OSError], Exception]) -> None:
    """Write a file at ``path`` by ``write(stream)``: into a new file beside it, flushed, then
    renamed over it, so that a reader sees the old file or the whole new one.

    Args:
        unwritable: Makes the error to raise when the folder cannot be written.

    Raises:
        OSError: Writing failed (nothing is left behind).
    """
    try:
        descriptor, temporary = _new_file_beside(path)
    except OSError as error:
        raise unwritable(error) from None
    try:
        with os.fdopen(descriptor, "wb") as stream:
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _new_file_beside(path: Path) -> tuple[int, Path]:
    """A new, uniquely named file in ``path``'s folder, opened for writing, with the permissions
    of a new file (0666 less the umask; tempfile's files are private to their owner)."""
    while True:  # a name taken already (48 random bits): draw another
        candidate = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
        try:
            return os.open(candidate, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), candidate
        except FileExistsError:
            continue
