"""The log of a run: reference and measured joints over time, written atomically as ``.npz``.

Arrays: ``t`` [s] (samples,), ``reference`` and ``measured`` (samples, actuators) [rad or
m], ``actuated_names``, and ``meta``, a JSON string (backend, hardware file, outcome,
fault text...).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..exceptions import HardwareError
from ..planning.plan_file import write_npz_atomically


class RunLog:
    """Samples of a run, in memory until :meth:`save`.

    Args:
        names: Actuator names (the columns).
    """

    def __init__(self, names: list[str]):
        self.names = list(names)
        self._t: list[float] = []
        self._reference: list[np.ndarray] = []
        self._measured: list[np.ndarray] = []

    def add(self, t: float, reference: np.ndarray, measured: np.ndarray) -> None:
        """Record one sample: time into the run [s], reference and measured joints."""
        self._t.append(float(t))
        self._reference.append(np.array(reference, dtype=float))
        self._measured.append(np.array(measured, dtype=float))

    def __len__(self) -> int:
        return len(self._t)

    def arrays(self) -> dict[str, np.ndarray]:
        """``t``, ``reference`` and ``measured`` as arrays."""
        width = len(self.names)
        return {"t": np.array(self._t), "reference": np.array(self._reference).reshape(-1, width),
                "measured": np.array(self._measured).reshape(-1, width)}

    def save(self, path: str | os.PathLike, meta: dict) -> Path:
        """Write the log to ``path`` atomically (temporary file, flushed, renamed).

        Raises:
            HardwareError: The folder does not exist or cannot be written.
        """
        path = Path(path)
        arrays = dict(self.arrays(), actuated_names=np.array(self.names, dtype=str),
                      meta=np.array(json.dumps(meta, sort_keys=True)))
        write_npz_atomically(path, arrays, lambda error: HardwareError(
            f"{path}: cannot write the run log in folder {path.parent}: {error.strerror}"))
        return path


def load_log(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], list[str], dict]:
    """The arrays, actuator names and meta of a run log written by :meth:`RunLog.save`."""
    with np.load(path, allow_pickle=False) as archive:
        arrays = {key: archive[key] for key in ("t", "reference", "measured")}
        return arrays, [str(n) for n in archive["actuated_names"]], json.loads(str(archive["meta"]))
