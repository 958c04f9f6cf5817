"""Interpolated Position Mode records (PVT) and the cubic Hermite between them.

An EPOS2 record is one UNSIGNED64 (object 0x20C1), little-endian on the wire: bytes 0-3
position [qc] (int32), bytes 4-6 velocity [rpm] (int24), byte 7 the time to the next
record [ms] (1-255; 0 closes the motion). Between two records the drive interpolates a
cubic with the records' positions and velocities at its ends (Hermite).
"""

from __future__ import annotations

import numpy as np

FIFO_SIZE = 64
"""Records the EPOS2's interpolation buffer holds."""
MAX_RECORD_MS = 255
"""Longest time one record may span [ms] (an unsigned byte)."""
VELOCITY_FIELD = 2**23 - 1
"""Largest magnitude the record's 24-bit velocity field holds [rpm]."""
POSITION_FIELD = 2**31 - 1
"""Largest magnitude the record's 32-bit position field holds [qc]."""


def pack_record(position_qc: int, velocity_rpm: int, time_ms: int) -> bytes:
    """The 8 bytes of one PVT record.

    Raises:
        ValueError: A field does not fit its width.
    """
    if not (abs(position_qc) <= POSITION_FIELD and abs(velocity_rpm) <= VELOCITY_FIELD and 0 <= time_ms <= 255):
        raise ValueError(f"PVT record out of range: {position_qc} qc, {velocity_rpm} rpm, {time_ms} ms")
    return (int(position_qc).to_bytes(4, "little", signed=True) + int(velocity_rpm).to_bytes(3, "little", signed=True)
            + int(time_ms).to_bytes(1, "little"))


def unpack_record(data: bytes) -> tuple[int, int, int]:
    """Position [qc], velocity [rpm] and time [ms] of a record's 8 bytes."""
    return (int.from_bytes(data[0:4], "little", signed=True), int.from_bytes(data[4:7], "little", signed=True),
            data[7])


def hermite(p0, v0, p1, v1, duration, s):
    """Cubic Hermite between (p0, v0) at s = 0 and (p1, v1) at s = duration.

    Args:
        p0, p1: End positions (any unit u), broadcastable.
        v0, v1: End velocities [u per time unit of ``duration``].
        duration: Segment length (> 0).
        s: Time into the segment, in [0, duration].

    Returns:
        (position, velocity, acceleration) at ``s``.
    """
    tau = np.asarray(s, dtype=float) / duration
    delta = np.asarray(p1, dtype=float) - p0
    m0, m1 = np.asarray(v0, dtype=float) * duration, np.asarray(v1, dtype=float) * duration
    # p(tau) = p0 + m0 tau + c2 tau^2 + c3 tau^3
    c2 = 3.0 * delta - 2.0 * m0 - m1
    c3 = -2.0 * delta + m0 + m1
    position = p0 + tau * (m0 + tau * (c2 + tau * c3))
    velocity = (m0 + tau * (2.0 * c2 + 3.0 * tau * c3)) / duration
    acceleration = (2.0 * c2 + 6.0 * tau * c3) / duration**2
    return position, velocity, acceleration
