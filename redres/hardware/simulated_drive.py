"""Simulated EPOS2 drives on python-can's ``virtual`` bus, for tests and ``--simulated-drives``.

Each drive is a CANopen node (:class:`canopen.LocalNode` serving redres's own EDS) with
the CiA-402 state machine, Profile Position, Homing (method 35, the actual position) and
Interpolated Position Mode: a 64-record FIFO of PVT records interpolated by cubic
Hermite, position feedback by TPDO, heartbeat producer and consumer, EMCY, software
position limits and a following-error window. One thread runs every drive about every
millisecond; their motion follows their own clock (``time.monotonic``), not the number of
ticks, so scheduling jitter delays feedback but does not bend the path.

Faults can be injected at a time into the interpolation (:meth:`SimulatedDrives.inject`):
``emcy`` (an over-current EMCY and a fault), ``heartbeat-loss`` (the drive's heartbeat
stops), ``underflow`` (the drive drops the records it receives, so its FIFO runs dry),
``following-error`` (the motor stalls).
"""

from __future__ import annotations

import struct
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from functools import partial

import can
import canopen
import numpy as np

from . import epos2_objects as od
from .epos2_objects import FAULTS
from .motion_profile import slow_down, step_towards
from .pvt import FIFO_SIZE, hermite, unpack_record

TICK = 1e-3
"""Wanted time between two runs of the drives [s]."""
SWITCH_INTERVAL = 5e-4
"""Python's thread switch interval while drives run [s] (the default 5 ms would let the
host's threads hold the drives' thread off for that long at each wake-up)."""


@dataclass
class _Injection:
    fault: str
    at: float  # [s] into the interpolation
    done: bool = False


@dataclass
class SimulatedDrive:
    """The state of one simulated EPOS2.

    Attributes:
        node: Its CANopen node.
        records: Every PVT record it received, in order of arrival, (qc, rpm, ms).
        moved: Every frame that could set a motor moving (enable operation, a start,
            a target, a record), as (what, value).
        commands: Every controlword it received.
        fill_range: The fewest and most records its FIFO held while interpolating, until
            the closing record (time 0) arrived.
        underflows: Times its FIFO ran dry while interpolating.
    """

    node: canopen.LocalNode
    node_id: int
    encoder_cpt: int
    position: float = 0.0  # demand [qc]
    actual: float = 0.0  # [qc]
    velocity: float = 0.0  # demand [qc/s]
    state: str = "switch on disabled"
    mode: int = 0
    controlword: int = 0
    fifo: deque = field(default_factory=deque)
    ipm_active: bool = False
    ipm_start: float = 0.0
    segment_start: float = 0.0
    target_reached: bool = True
    target: float | None = None
    homed: bool = False
    halted: bool = False
    stalled: bool = False
    drop_records: bool = False
    buffer_errors: int = 0
    last_host_heartbeat: float | None = None
    records: list = field(default_factory=list)
    moved: list = field(default_factory=list)
    fill_range: list = field(default_factory=lambda: [FIFO_SIZE, 0])
    underflows: int = 0
    injections: list = field(default_factory=list)
    commands: list = field(default_factory=list)
    settings: dict = field(default_factory=dict)
    closing_queued: bool = False

    @property
    def statusword(self) -> int:
        word = {"switch on disabled": 0x0140, "ready to switch on": 0x0121, "switched on": 0x0123,
                "operation enabled": 0x0137, "quick stop active": 0x0117, "fault": 0x0108}[self.state]
        if self.target_reached:
            word |= od.TARGET_REACHED
        if self.mode == od.MODE_IPM and self.ipm_active:
            word |= od.MODE_BIT_12
        if self.mode == od.MODE_HOMING and self.homed:
            word |= od.MODE_BIT_12
        return word

    @property
    def rpm_to_counts(self) -> float:
        """Quadcounts per second of one rpm."""
        return 4 * self.encoder_cpt / 60.0


class SimulatedDrives:
    """Simulated EPOS2 drives, one per axis of a hardware file, on one python-can channel.

    Args:
        hardware: The :class:`~redres.hardware.HardwareConfig` (node ids, encoders).
        channel: The ``virtual`` channel to serve on (the host must use the same).
        start: Joint positions the motors start at [rad or m] (default: count 0).

    Use as a context manager (starts and stops the drives' thread and bus).
    """

    def __init__(self, hardware, channel: str, start=None):
        self.hardware = hardware
        self.channel = channel
        self.network = canopen.Network()
        self.drives: dict[str, SimulatedDrive] = {}
        self._lock = threading.RLock()
        self._running = threading.Event()
        self._thread: threading.Thread | None = None
        self.ticks = 0
        """Runs of the drives so far."""
        for j, axis in enumerate(hardware.axes):
            node = canopen.LocalNode(axis.node_id, str(od.EDS))
            drive = SimulatedDrive(node=node, node_id=axis.node_id, encoder_cpt=axis.units.encoder_cpt)
            node.set_data(od.SENSOR, 1, struct.pack("<I", axis.units.encoder_cpt))
            if start is not None:
                drive.position = drive.actual = float(axis.units.counts(start[j]))
            self.drives[axis.actuator] = drive

    def __enter__(self) -> SimulatedDrives:  # noqa: PYI034 (3.10 has no typing.Self)
        # the drives stamp their feedback with the time they sampled it, as a CAN controller would
        self.network.connect(interface="virtual", channel=self.channel, receive_own_messages=False,
                             preserve_timestamps=True)
        for drive in self.drives.values():
            self._attach(drive)
        self._switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch_interval, SWITCH_INTERVAL))
        self._running.set()
        self._thread = threading.Thread(target=self._run, name="simulated EPOS2 drives", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        end = time.monotonic() + 2.0  # let the motors come to rest
        while any(d.velocity and d.state != "operation enabled" or d.halted and d.velocity
                  for d in self.drives.values()) and time.monotonic() < end:
            time.sleep(0.01)
        self._running.clear()
        if self._thread is not None:
            self._thread.join()
        sys.setswitchinterval(self._switch_interval)
        for drive in self.drives.values():
            drive.node.nmt.stop_heartbeat()
        self.network.disconnect()

    def inject(self, fault: str, at: float, actuator: str | None = None) -> None:
        """Inject ``fault`` (one of :data:`FAULTS`) at ``at`` seconds into the interpolation,
        into the drive of ``actuator`` (default: the first axis)."""
        if fault not in FAULTS:
            raise ValueError(f"unknown fault {fault!r}; known: {', '.join(FAULTS)}")
        drive = self.drives[actuator or self.hardware.axes[0].actuator]
        drive.injections.append(_Injection(fault, at))

    def raise_fault(self, actuator: str, code: int) -> None:
        """Put the drive of ``actuator`` in fault now, sending the EMCY ``code`` (as a drive raises one
        at any time, in or outside a run)."""
        self._fault(self.drives[actuator], code)

    def positions(self) -> np.ndarray:
        """The motors' joint positions [rad or m], from their actual counts."""
        return np.array([float(axis.units.position(self.drives[axis.actuator].actual))
                         for axis in self.hardware.axes])

    # ------------------------------------------------------------ the bus
    def _attach(self, drive: SimulatedDrive) -> None:
        node = drive.node
        self.network.add_node(node)
        node.add_read_callback(lambda index, subindex, od: self._read(drive, index, subindex))
        node.add_write_callback(lambda index, subindex, od, data: self._write(drive, index, subindex, data))
        for communication, _, base, _ in (od.RPDO_RECORD, od.RPDO_CONTROL):
            self.network.subscribe(base + drive.node_id, partial(self._rpdo, drive, communication))
        self.network.subscribe(0x700 + self.hardware.host_node_id, self._host_heartbeat)
        node.nmt.state = "PRE-OPERATIONAL"

    def _host_heartbeat(self, cob_id: int, data: bytearray, stamp: float) -> None:
        now = time.monotonic()
        for drive in self.drives.values():
            drive.last_host_heartbeat = now

    def _read(self, drive: SimulatedDrive, index: int, subindex: int):
        with self._lock:
            if index == od.STATUSWORD:
                return drive.statusword
            if index == od.MODE_DISPLAY:
                return drive.mode
            if index == od.POSITION_DEMAND:
                return round(drive.position)
            if index == od.POSITION_ACTUAL:
                return round(drive.actual)
            if index == od.FOLLOWING_ERROR_ACTUAL:
                return int(np.clip(round(drive.position - drive.actual), -32768, 32767))
            if index == od.IPM_BUFFER and subindex == 1:
                return self._buffer_status(drive)
            if index == od.IPM_DATA_CONFIGURATION and subindex == 2:
                return FIFO_SIZE - len(drive.fifo)
        return None

    def _write(self, drive: SimulatedDrive, index: int, subindex: int, data: bytes,
               stamp: float | None = None) -> None:
        """A write by SDO or RPDO; ``stamp``: the frame's time on the bus (``time.time()``)."""
        with self._lock:
            # the node stores the data after this callback: keep the new value now
            drive.settings[(index, subindex)] = self._variable(drive, index, subindex).decode_raw(data)
            if index == od.CONTROLWORD:
                self._controlword(drive, struct.unpack("<H", data)[0], stamp)
            elif index == od.MODE:
                drive.mode = struct.unpack("<b", data)[0]
            elif index == od.IPM_RECORD:
                self._record(drive, data)
            elif index == od.IPM_DATA_CONFIGURATION and subindex == 6 and data[0] == 1:
                drive.fifo.clear()
            elif index == od.TARGET_POSITION:
                drive.moved.append(("target", struct.unpack("<i", data)[0]))

    def _rpdo(self, drive: SimulatedDrive, communication: int, cob_id: int, frame: bytearray, stamp: float) -> None:
        node, data = drive.node, bytes(frame)
        if node.nmt.state != "OPERATIONAL" or self._cob_id(drive, communication) & 0x80000000:
            return
        mapping = communication + 0x200
        entries = [self._mapped(drive, mapping, k) for k in range(1, self._int(drive, mapping, 0) + 1)]
        offset = 0
        for index, subindex, bits in entries:
            self._write(drive, index, subindex, data[offset:offset + bits // 8], stamp)
            offset += bits // 8

    def _cob_id(self, drive: SimulatedDrive, communication: int) -> int:
        return self._int(drive, communication, 1)

    def _mapped(self, drive: SimulatedDrive, mapping: int, k: int) -> tuple[int, int, int]:
        entry = self._int(drive, mapping, k)
        return entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF

    def _send_tpdos(self, drive: SimulatedDrive, now: float, wall: float, due: dict) -> None:
        if drive.node.nmt.state != "OPERATIONAL":
            return
        for communication, mapping, _, _ in (od.TPDO_STATE, od.TPDO_BUFFER):
            cob_id = self._cob_id(drive, communication)
            period = self._int(drive, communication, 5) / 1000.0
            key = (drive.node.id, communication)
            if cob_id & 0x80000000 or period <= 0 or now < due.get(key, 0.0):
                continue
            due[key] = max(due.get(key, 0.0) + period, now)
            payload = b""
            for k in range(1, self._int(drive, mapping, 0) + 1):
                index, subindex, bits = self._mapped(drive, mapping, k)
                raw = drive.node.get_data(index, subindex)
                payload += raw[:bits // 8]
            bus = self.network.bus
            assert bus is not None  # connected while the drives run
            bus.send(can.Message(arbitration_id=cob_id & 0x7FF, data=payload, is_extended_id=False,
                                 timestamp=wall))

    # ------------------------------------------------------------ the drive
    def _controlword(self, drive: SimulatedDrive, word: int, stamp: float | None) -> None:
        previous, drive.controlword = drive.controlword, word
        drive.commands.append(word)
        state = drive.state
        if state == "fault":
            if word & 0x80 and not previous & 0x80:
                drive.state = "switch on disabled"
            return
        command = word & 0x8F
        if command & 0x02 == 0:  # disable voltage
            drive.state = "switch on disabled"
        elif command & 0x07 == 0x02:  # quick stop
            drive.state = "quick stop active" if state == "operation enabled" else "switch on disabled"
        elif command & 0x0F == 0x06:
            drive.state = "ready to switch on"
        elif command & 0x0F == 0x07 and state in ("ready to switch on", "operation enabled"):
            drive.state = "switched on"
        elif command & 0x0F == 0x0F and state in ("switched on", "quick stop active", "operation enabled"):
            if state != "operation enabled":
                drive.moved.append(("enable", word))
            drive.state = "operation enabled"
        if drive.state != "operation enabled":
            drive.ipm_active = False
            drive.target = None
            return
        drive.halted = bool(word & 0x100)
        rising = word & 0x10 and not previous & 0x10
        if drive.mode == od.MODE_IPM and rising and not drive.halted:
            drive.moved.append(("start", word))
            if len(drive.fifo) < 2:
                self._fault(drive, 0xFF0C, underflow=True)
            elif abs(drive.fifo[0][0] - drive.actual) > self._int(drive, od.FOLLOWING_ERROR_WINDOW):
                self._fault(drive, 0x8611)  # the first record is not where the motor is
            else:  # the motion starts when the frame was on the bus, on the drive's clock
                received = time.monotonic() - (0.0 if stamp is None else max(0.0, time.time() - stamp))
                drive.ipm_active, drive.target_reached = True, False
                drive.ipm_start = drive.segment_start = received
        elif drive.mode == od.MODE_IPM and not word & 0x10:
            drive.ipm_active = False
        elif drive.mode == od.MODE_PPM and rising:
            drive.target = float(self._int(drive, od.TARGET_POSITION))
            drive.target_reached = False
            drive.moved.append(("set-point", drive.target))
        elif drive.mode == od.MODE_HOMING and rising:
            offset = self._int(drive, od.HOME_OFFSET)
            shift = offset - drive.actual  # method 35: the actual position becomes the home offset
            drive.actual += shift
            drive.position += shift
            drive.homed = True

    def _int(self, drive: SimulatedDrive, index: int, subindex: int = 0) -> int:
        """A setting's value: as last written, else the EDS default (kept per drive)."""
        key = (index, subindex)
        if key not in drive.settings:
            raw = drive.node.get_data(index, subindex)
            drive.settings[key] = self._variable(drive, index, subindex).decode_raw(raw)
        return drive.settings[key]

    @staticmethod
    def _variable(drive: SimulatedDrive, index: int, subindex: int):
        entry = drive.node.object_dictionary[index]
        return entry if isinstance(entry, canopen.objectdictionary.ODVariable) else entry[subindex]

    def _record(self, drive: SimulatedDrive, data: bytes) -> None:
        record = unpack_record(data)
        drive.records.append(record)
        drive.moved.append(("record", record))
        if drive.drop_records:
            return
        if len(drive.fifo) >= FIFO_SIZE:
            drive.buffer_errors |= od.OVERFLOW_ERROR
            self._fault(drive, 0xFF0C)
            return
        drive.fifo.append(record)
        drive.closing_queued = record[2] == 0

    def _buffer_status(self, drive: SimulatedDrive) -> int:
        fill = len(drive.fifo)
        status = drive.buffer_errors | od.BUFFER_ENABLED
        if drive.ipm_active:
            status |= od.IPM_ACTIVE
        if fill < self._int(drive, od.IPM_BUFFER, 2):
            status |= od.UNDERFLOW_WARNING
        if fill > self._int(drive, od.IPM_BUFFER, 3):
            status |= od.OVERFLOW_WARNING
        return status

    def _fault(self, drive: SimulatedDrive, code: int, underflow: bool = False) -> None:
        if drive.state == "fault":
            return
        if underflow:
            drive.underflows += 1
            drive.buffer_errors |= od.UNDERFLOW_ERROR
        drive.state, drive.ipm_active, drive.target = "fault", False, None
        drive.node.emcy.send(code, 0x01)

    def _run(self) -> None:
        due: dict = {}
        last = time.monotonic()
        while self._running.is_set():
            time.sleep(TICK)
            with self._lock:
                now, wall = time.monotonic(), time.time()
                for drive in self.drives.values():
                    self._tick(drive, now, now - last)
                    self._send_tpdos(drive, now, wall, due)
                self.ticks += 1
            last = now

    def _tick(self, drive: SimulatedDrive, now: float, period: float) -> None:
        self._watch_host(drive, now)
        if drive.ipm_active:
            self._inject(drive, now - drive.ipm_start)
        speed = drive.rpm_to_counts
        if drive.state == "operation enabled" and drive.ipm_active and not drive.halted:
            self._interpolate(drive, now)
        elif drive.state == "operation enabled" and drive.target is not None and not drive.halted:
            drive.position, drive.velocity = (float(v) for v in step_towards(
                drive.position, drive.velocity, drive.target, self._int(drive, od.PROFILE_VELOCITY) * speed,
                self._int(drive, od.PROFILE_ACCELERATION) * speed, period, brake=True))
            if drive.position == drive.target and drive.velocity == 0.0:
                drive.target, drive.target_reached = None, True
        elif drive.velocity:  # halt, quick stop, fault: brake at the quick-stop deceleration
            drive.position, drive.velocity = (float(v) for v in slow_down(
                drive.position, drive.velocity, self._int(drive, od.QUICK_STOP_DECELERATION) * speed, period))
            drive.target_reached = drive.velocity == 0.0
        if not drive.stalled:
            drive.actual = drive.position
        if drive.state == "operation enabled":
            self._check_limits(drive)

    def _interpolate(self, drive: SimulatedDrive, now: float) -> None:
        fifo = drive.fifo
        while fifo and fifo[0][2] and now - drive.segment_start >= fifo[0][2] / 1000.0:
            if len(fifo) < 2:
                break
            drive.segment_start += fifo.popleft()[2] / 1000.0
        if fifo and fifo[0][2] == 0:  # the closing record: there, and stop
            drive.position, drive.velocity = float(fifo[0][0]), 0.0
            fifo.clear()
            drive.ipm_active, drive.target_reached = False, True
            return
        if len(fifo) < 2:
            self._fault(drive, 0xFF0C, underflow=True)
            return
        if not drive.closing_queued:  # the stream goes on: how full the feeder keeps the FIFO
            drive.fill_range[0] = min(drive.fill_range[0], len(fifo))
            drive.fill_range[1] = max(drive.fill_range[1], len(fifo))
        (p0, v0, t0), (p1, v1, _) = fifo[0], fifo[1]
        s = min(now - drive.segment_start, t0 / 1000.0)
        speed = drive.rpm_to_counts
        position, velocity, _ = hermite(p0, v0 * speed, p1, v1 * speed, t0 / 1000.0, s)
        drive.position, drive.velocity = float(position), float(velocity)

    def _check_limits(self, drive: SimulatedDrive) -> None:
        low, high = self._int(drive, od.SOFTWARE_LIMITS, 1), self._int(drive, od.SOFTWARE_LIMITS, 2)
        if not low <= drive.position <= high:
            self._fault(drive, 0xFF09)
        elif abs(drive.position - drive.actual) > self._int(drive, od.FOLLOWING_ERROR_WINDOW):
            self._fault(drive, 0x8611)
        elif abs(drive.velocity) > self._int(drive, od.MAX_PROFILE_VELOCITY) * drive.rpm_to_counts * 1.001:
            self._fault(drive, 0xFF0C)

    def _watch_host(self, drive: SimulatedDrive, now: float) -> None:
        consumer = self._int(drive, od.CONSUMER_HEARTBEAT, 1)
        timeout = (consumer & 0xFFFF) / 1000.0
        if timeout and drive.last_host_heartbeat is not None and now - drive.last_host_heartbeat > timeout:
            drive.last_host_heartbeat = None
            if drive.state in ("operation enabled", "quick stop active"):
                self._fault(drive, 0x8130)

    def _inject(self, drive: SimulatedDrive, elapsed: float) -> None:
        for injection in drive.injections:
            if injection.done or elapsed < injection.at:
                continue
            injection.done = True
            if injection.fault == "emcy":
                self._fault(drive, 0x2310)
            elif injection.fault == "heartbeat-loss":
                drive.node.nmt.stop_heartbeat()
            elif injection.fault == "underflow":
                drive.drop_records = True
            elif injection.fault == "following-error":
                drive.stalled = True
