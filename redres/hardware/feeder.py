"""The feeder: streams each axis's PVT records so that every drive's FIFO stays near a
target fill while the drives interpolate."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .pvt import pack_record


def encode_records(counts: np.ndarray, rpm: np.ndarray, times_ms: np.ndarray) -> list[bytes]:
    """One axis's records: knot k's position [qc] and velocity [rpm] with the time to knot k+1
    [ms], and the closing record (time 0) at the last knot."""
    spans = np.r_[np.diff(times_ms), 0].astype(int)
    return [pack_record(int(c), int(r), int(s)) for c, r, s in zip(counts, rpm, spans)]


class RecordFeeder:
    """Keeps ``target`` records queued in every drive while a trajectory runs.

    A drive drops record k once its interpolation passes knot k+1; the feeder counts the
    records of each axis it sent less those its clock says the drive has passed, and tops
    each FIFO up to ``target``.

    Args:
        records: Per axis, its encoded records (:func:`encode_records`).
        times_ms: The knots' times [ms] (shared by all axes).
        target: Records to keep queued in each FIFO.
        send: ``send(axis, record)`` puts one record on the bus.
    """

    def __init__(self, records: list[list[bytes]], times_ms: np.ndarray, target: int,
                 send: Callable[[int, bytes], None]):
        self.records, self.target, self.send = records, target, send
        self._ends = np.asarray(times_ms[1:], dtype=float) / 1e3  # record k is passed at knot k+1 [s]
        self.sent = [0] * len(records)
        self.fill_range = [target, 0]
        """Fewest and most records the feeder counted in a FIFO after a top-up while running."""

    def preload(self) -> None:
        """Fill every FIFO to the target before the start."""
        self.top_up(None)

    def top_up(self, elapsed: float | None) -> int:
        """Send what each FIFO lacks at ``elapsed`` seconds into the run (None: before the
        start); return the records sent."""
        passed = 0 if elapsed is None else int(np.searchsorted(self._ends, elapsed, side="right"))
        count = 0
        for axis, records in enumerate(self.records):
            while self.sent[axis] < len(records) and self.sent[axis] - passed < self.target:
                self.send(axis, records[self.sent[axis]])
                self.sent[axis] += 1
                count += 1
            if elapsed is not None and self.sent[axis] < len(records):
                fill = self.sent[axis] - passed
                self.fill_range = [min(self.fill_range[0], fill), max(self.fill_range[1], fill)]
        return count

    @property
    def done(self) -> bool:
        """Every record of every axis sent."""
        return all(sent == len(records) for sent, records in zip(self.sent, self.records))
