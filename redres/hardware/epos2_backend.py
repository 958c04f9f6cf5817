"""The ``epos2`` backend: maxon EPOS2 drives over CANopen (``canopen`` on ``python-can``,
any of its interfaces: socketcan, pcan, ixxat, kvaser, virtual).

Configuration writes every object it relies on (limits, PDO mappings, heartbeats) by
SDO; the move to the first point runs in Profile Position Mode; the trajectory streams
in Interpolated Position Mode, records by RPDO, feedback by TPDO. Any fault of any axis
(an EMCY, a fault in a statusword, a buffer error, a missing heartbeat) halts every axis.
"""

from __future__ import annotations

import struct
import time
from collections import deque
from functools import partial

import can
import canopen
import numpy as np
from canopen.network import PeriodicMessageTask

from ..exceptions import DriveFault, HardwareError
from . import epos2_objects as od
from .feeder import RecordFeeder, encode_records
from .interface import DriveBackend, SampleCallback

SDO_TIMEOUT = 1.0
"""How long the host waits for an SDO answer [s]."""
STATE_TPDO_MS, BUFFER_TPDO_MS = 4, 10
"""Event timers of the feedback TPDOs [ms]: positions at 250 Hz, buffer status at 100 Hz."""
LOOP = 2e-3
"""The feeder's period [s]."""

_FORMATS = {od.CONTROLWORD: "<H", od.STATUSWORD: "<H", od.MODE: "<b", od.POSITION_ACTUAL: "<i",
            od.TARGET_POSITION: "<i", od.SOFTWARE_LIMITS: "<i", od.MAX_PROFILE_VELOCITY: "<I",
            od.PROFILE_VELOCITY: "<I", od.PROFILE_ACCELERATION: "<I", od.PROFILE_DECELERATION: "<I",
            od.QUICK_STOP_DECELERATION: "<I", od.MAX_ACCELERATION: "<I", od.FOLLOWING_ERROR_WINDOW: "<I",
            od.IPM_SUBMODE: "<h", od.IPM_BUFFER: "<H", od.IPM_DATA_CONFIGURATION: "<B", od.SENSOR: "<I",
            od.CONSUMER_HEARTBEAT: "<I", od.PRODUCER_HEARTBEAT: "<H", od.HOMING_METHOD: "<b",
            od.HOME_OFFSET: "<i", 0x1000: "<I"}


class Epos2Backend(DriveBackend):
    """EPOS2 drives, one per axis of a hardware file.

    Args:
        names: Actuator names (the robot's order; each needs an axis in ``hardware``).
        hardware: The :class:`~redres.hardware.HardwareConfig`.
        homing_method: The homing method :meth:`home` uses (0x6098; 35: the actual
            position becomes the home offset).
    """

    def __init__(self, names: list[str], hardware=None, homing_method: int = 35):
        super().__init__(names)
        if hardware is None:
            raise HardwareError("the epos2 backend needs a hardware file (--hardware)")
        self.hardware = hardware
        self.axes = [hardware.axis(name) for name in names]
        self.homing_method = homing_method
        self.network: canopen.Network | None = None
        self.nodes: list[canopen.RemoteNode] = []
        self._heartbeat_task: PeriodicMessageTask | None = None
        self._faults: deque = deque()
        self._emcy: dict[int, str] = {}
        self._heartbeats: dict[int, float] = {}
        self._counts = np.zeros(len(names))
        self._statusword = [0] * len(names)
        self._rows: deque = deque()
        self._run_start: float | None = None

    # ------------------------------------------------------------ connection
    def _net(self) -> canopen.Network:
        if self.network is None:
            raise HardwareError("epos2: not connected (use the backend as a context manager, or connect())")
        return self.network

    def _where(self, j: int) -> str:
        return f"{self.axes[j].actuator} (node {self.axes[j].node_id})"

    def connect(self) -> None:
        hardware = self.hardware
        bus = f"{hardware.interface} channel {hardware.channel!r}"
        network = canopen.Network()
        try:
            network.connect(interface=hardware.interface, channel=hardware.channel, bitrate=hardware.bitrate)
        except (can.CanError, OSError, ValueError, ImportError) as error:
            raise HardwareError(f"cannot open the CAN bus ({bus}): {error}") from None
        self.network = network
        try:
            self._find_nodes(bus)
        except BaseException:
            self._release()
            raise

    def _find_nodes(self, bus: str) -> None:
        """Add every axis's node, check that it answers and that its encoder is the file's."""
        network = self._net()
        for j, axis in enumerate(self.axes):
            node = network.add_node(axis.node_id, canopen.ObjectDictionary())
            node.sdo.RESPONSE_TIMEOUT = SDO_TIMEOUT
            self.nodes.append(node)
            try:
                self._read(j, 0x1000, 0)
            except HardwareError:
                raise HardwareError(f"{self._where(j)} does not answer on {bus}: check its power, the wiring and "
                                    "termination, its node id and the bitrate") from None
            encoder = self._read(j, od.SENSOR, 1)
            if encoder != axis.units.encoder_cpt:
                raise HardwareError(f"{self._where(j)}: the drive's encoder has {encoder} counts per turn "
                                    f"(0x2210:1), the hardware file says encoder_cpt = {axis.units.encoder_cpt}")
            node.emcy.add_callback(partial(self._on_emcy, j))
            network.subscribe(0x700 + axis.node_id, partial(self._on_heartbeat, j))
            network.subscribe(od.TPDO_STATE[2] + axis.node_id, partial(self._on_state, j))
            network.subscribe(od.TPDO_BUFFER[2] + axis.node_id, partial(self._on_buffer, j))

    def close(self) -> None:
        if self.network is None:
            return
        try:
            for j in range(len(self.nodes)):
                self._control(j, od.SHUTDOWN)
            for node in self.nodes:
                node.nmt.state = "PRE-OPERATIONAL"
        finally:
            self._release()

    def _release(self) -> None:
        """Stop the host's heartbeat and let the bus go."""
        if self._heartbeat_task is not None:
            self._heartbeat_task.stop()
            self._heartbeat_task = None
        self._net().disconnect()
        self.network, self.nodes = None, []

    # ------------------------------------------------------------ SDO and PDO helpers
    def _read(self, j: int, index: int, subindex: int) -> int:
        try:
            data = self.nodes[j].sdo.upload(index, subindex)
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as error:
            raise HardwareError(f"{self._where(j)}: reading 0x{index:04X}:{subindex}: {error}") from None
        fmt = _FORMATS.get(index, "<I")
        return struct.unpack(fmt, data[:struct.calcsize(fmt)])[0]

    def _write(self, j: int, index: int, subindex: int, value: int, fmt: str | None = None) -> None:
        fmt = fmt or _FORMATS[index]
        try:
            self.nodes[j].sdo.download(index, subindex, struct.pack(fmt, int(value)))
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as error:
            raise HardwareError(f"{self._where(j)}: writing 0x{index:04X}:{subindex} = {value}: {error}") from None

    def _map(self, j: int, pdo, transmit: bool) -> None:
        communication, mapping, base, entries = pdo
        cob_id = base + self.axes[j].node_id
        self._write(j, communication, 1, cob_id | 0x80000000, "<I")  # off while remapped
        self._write(j, mapping, 0, 0, "<B")
        for k, (index, subindex, bits) in enumerate(entries, start=1):
            self._write(j, mapping, k, (index << 16) | (subindex << 8) | bits, "<I")
        self._write(j, mapping, 0, len(entries), "<B")
        self._write(j, communication, 2, 255, "<B")
        if transmit:
            self._write(j, communication, 3, 0, "<H")
            self._write(j, communication, 5, STATE_TPDO_MS if pdo is od.TPDO_STATE else BUFFER_TPDO_MS, "<H")
        self._write(j, communication, 1, cob_id, "<I")

    def _control(self, j: int, word: int) -> None:
        """A controlword by RPDO (all axes within microseconds of each other)."""
        self._net().send_message(od.RPDO_CONTROL[2] + self.axes[j].node_id, struct.pack("<H", word))

    # ------------------------------------------------------------ feedback
    def _on_emcy(self, j: int, error) -> None:
        if error.code:
            text = od.emcy_text(error.code)
            self._emcy[j] = text
            self._faults.append((j, text))

    def _on_heartbeat(self, j: int, cob_id: int, data: bytearray, stamp: float) -> None:
        self._heartbeats[j] = time.monotonic()

    def _on_state(self, j: int, cob_id: int, data: bytearray, stamp: float) -> None:
        statusword, counts = struct.unpack("<Hi", bytes(data[:6]))
        self._statusword[j], self._counts[j] = statusword, counts
        if statusword & od.FAULT_BIT and self._run_start is not None:
            self._faults.append((j, self._emcy.get(j, f"fault (statusword 0x{statusword:04X})")))
        if j == len(self.axes) - 1 and self._run_start is not None:  # a row per round of feedback
            self._rows.append((stamp - self._run_start, self._measured()))

    def _on_buffer(self, j: int, cob_id: int, data: bytearray, stamp: float) -> None:
        status = struct.unpack("<H", bytes(data[:2]))[0]
        if status & od.UNDERFLOW_ERROR:
            self._faults.append((j, "interpolation buffer underflow (0x20C4:1)"))
        elif status & od.OVERFLOW_ERROR:
            self._faults.append((j, "interpolation buffer overflow (0x20C4:1)"))

    def _measured(self) -> np.ndarray:
        return np.array([float(axis.units.position(c)) for axis, c in zip(self.axes, self._counts)])

    def _check(self, when: str) -> None:
        """Raise DriveFault (after halting every axis) if any axis faulted or fell silent."""
        timeout = self.hardware.heartbeat_timeout_ms / 1e3
        now = time.monotonic()
        if not self._faults:
            for j in range(len(self.axes)):
                if j in self._heartbeats and now - self._heartbeats[j] > timeout:
                    self._faults.append((j, f"heartbeat lost (none for {self.hardware.heartbeat_timeout_ms} ms)"))
                    break
        if self._faults:
            j, text = self._faults[0]
            self.halt()
            if text.startswith(od.emcy_text(0xFF0C)):
                text += self._buffer_cause(j)
            raise DriveFault(f"{self._where(j)} {when}: {text}; every axis halted", axis=self.axes[j].actuator,
                             time=None if self._run_start is None else time.time() - self._run_start)

    def _buffer_cause(self, j: int) -> str:
        """What the buffer status says of an interpolation error, if the drive still answers."""
        try:
            status = self._read(j, od.IPM_BUFFER, 1)
        except HardwareError:
            return ""
        causes = [name for bit, name in ((od.UNDERFLOW_ERROR, "buffer underflow"),
                                         (od.OVERFLOW_ERROR, "buffer overflow")) if status & bit]
        return f" ({', '.join(causes) or 'no buffer error'}; 0x20C4:1 = 0x{status:04X})"

    def _wait(self, what: str, done, timeout: float) -> None:
        end = time.monotonic() + timeout
        while not done():
            self._check(f"while {what}")
            if time.monotonic() > end:
                self.halt()
                raise DriveFault(f"{what}: not done after {timeout:.1f} s; every axis halted")
            time.sleep(0.01)

    # ------------------------------------------------------------ the interface
    def configure(self, limits) -> None:
        hardware = self.hardware
        for node in self.nodes:
            node.nmt.state = "PRE-OPERATIONAL"
        for j, axis in enumerate(self.axes):
            k = limits.names.index(axis.actuator)
            ends = sorted(int(c) for c in axis.units.counts([limits.lower[k], limits.upper[k]]))
            self._write(j, od.SOFTWARE_LIMITS, 1, ends[0])
            self._write(j, od.SOFTWARE_LIMITS, 2, ends[1])
            rpm = axis.max_velocity_rpm
            self._write(j, od.MAX_PROFILE_VELOCITY, 0, int(rpm))
            self._write(j, od.MAX_ACCELERATION, 0, int(np.ceil(axis.max_acceleration_rpm_s)))
            self._write(j, od.FOLLOWING_ERROR_WINDOW, 0, hardware.following_error_qc)
            self._write(j, od.QUICK_STOP_DECELERATION, 0, int(hardware.quick_stop_rpm_s))
            self._write(j, od.PROFILE_VELOCITY, 0, int(min(hardware.approach_rpm, rpm)))
            self._write(j, od.PROFILE_ACCELERATION, 0, int(hardware.approach_rpm_s))
            self._write(j, od.PROFILE_DECELERATION, 0, int(hardware.approach_rpm_s))
            self._write(j, od.IPM_SUBMODE, 0, -1)
            self._write(j, od.IPM_BUFFER, 2, 4)
            self._write(j, od.IPM_BUFFER, 3, 60)
            self._map(j, od.RPDO_RECORD, transmit=False)
            self._map(j, od.RPDO_CONTROL, transmit=False)
            self._map(j, od.TPDO_STATE, transmit=True)
            self._map(j, od.TPDO_BUFFER, transmit=True)
            self._write(j, od.CONSUMER_HEARTBEAT, 1, (hardware.host_node_id << 16) | hardware.heartbeat_timeout_ms)
            self._write(j, od.PRODUCER_HEARTBEAT, 0, hardware.heartbeat_ms)
        self._heartbeat_task = self._net().send_periodic(0x700 + hardware.host_node_id, bytes([0x05]),
                                                         hardware.heartbeat_ms / 1e3)
        for node in self.nodes:
            node.nmt.state = "OPERATIONAL"

    def enable(self) -> None:
        for j in range(len(self.axes)):
            statusword = self._read(j, od.STATUSWORD, 0)
            if statusword & od.FAULT_BIT:
                raise HardwareError(f"{self._where(j)} is in fault ({self._emcy.get(j, 'no EMCY seen')}): "
                                    "clear it (fault_reset) and look into its cause first")
            for word, state in ((od.SHUTDOWN, "ready to switch on"), (od.SWITCH_ON, "switched on"),
                                (od.ENABLE_OPERATION, "operation enabled")):
                self._write(j, od.CONTROLWORD, 0, word)
                self._wait(f"enabling {self._where(j)}",
                           lambda j=j, state=state: od.state_of(self._read(j, od.STATUSWORD, 0)) == state, 2.0)

    def home(self) -> None:
        for j in range(len(self.axes)):
            self._write(j, od.MODE, 0, od.MODE_HOMING)
            self._write(j, od.HOMING_METHOD, 0, self.homing_method)
            self._write(j, od.HOME_OFFSET, 0, self.axes[j].units.offset_qc)
            self._write(j, od.CONTROLWORD, 0, od.START)
        for j in range(len(self.axes)):
            self._wait(f"homing {self._where(j)}",
                       lambda j=j: self._read(j, od.STATUSWORD, 0) & od.MODE_BIT_12, 30.0)
            self._write(j, od.CONTROLWORD, 0, od.ENABLE_OPERATION)

    def move_to(self, position: np.ndarray) -> None:
        targets = [int(axis.units.counts(p)) for axis, p in zip(self.axes, position)]
        longest = 0.0
        for j, (axis, target) in enumerate(zip(self.axes, targets)):
            self._write(j, od.MODE, 0, od.MODE_PPM)
            self._write(j, od.TARGET_POSITION, 0, target)
            speed = float(axis.units.counts_per_second(self.hardware.approach_rpm))
            rate = float(axis.units.counts_per_second(self.hardware.approach_rpm_s))
            distance = abs(target - self._read(j, od.POSITION_ACTUAL, 0))
            longest = max(longest, distance / speed + 2.0 * speed / rate)
        for j in range(len(self.axes)):
            self._write(j, od.CONTROLWORD, 0, od.NEW_SET_POINT_IMMEDIATE)
        for j in range(len(self.axes)):
            self._wait(f"moving {self._where(j)} to the first point",
                       lambda j=j: self._read(j, od.STATUSWORD, 0) & od.TARGET_REACHED, longest + 5.0)
            self._write(j, od.CONTROLWORD, 0, od.ENABLE_OPERATION)
        for j, target in enumerate(targets):
            actual = self._read(j, od.POSITION_ACTUAL, 0)
            if abs(actual - target) > self.hardware.following_error_qc:
                raise HardwareError(f"{self._where(j)} stopped at {actual} qc, not at the first point {target} qc")

    def records(self, trajectory) -> tuple[list[list[bytes]], np.ndarray]:
        """Every axis's PVT records of ``trajectory`` and the knots' times [ms]."""
        times_ms = np.rint(trajectory.t * 1e3).astype(int)
        records = [encode_records(axis.units.counts(trajectory.position[:, j]),
                                  np.rint(axis.units.rpm(trajectory.velocity[:, j])), times_ms)
                   for j, axis in enumerate(self.axes)]
        return records, times_ms

    def execute(self, trajectory, on_sample: SampleCallback | None = None, stats: dict | None = None) -> None:
        records, times_ms = self.records(trajectory)
        for j in range(len(self.axes)):
            self._write(j, od.MODE, 0, od.MODE_IPM)
            self._write(j, od.IPM_DATA_CONFIGURATION, 6, 0)
            self._write(j, od.IPM_DATA_CONFIGURATION, 6, 1)  # clear the FIFO
        record_cob = [od.RPDO_RECORD[2] + axis.node_id for axis in self.axes]
        feeder = RecordFeeder(records, times_ms, self.hardware.buffer_target,
                              lambda j, record: self._net().send_message(record_cob[j], record))
        feeder.preload()
        self._rows.clear()
        self._run_start = time.time()
        for j in range(len(self.axes)):
            self._control(j, od.START)
        try:
            while True:
                self._check(f"at t = {time.time() - self._run_start:.3f} s")
                elapsed = time.time() - self._run_start
                feeder.top_up(elapsed)
                while self._rows:
                    t, measured = self._rows.popleft()
                    if on_sample is not None and t >= 0.0:
                        on_sample(t, measured)
                if feeder.done and elapsed > trajectory.duration and all(
                        s & od.TARGET_REACHED and not s & od.MODE_BIT_12 for s in self._statusword):
                    break
                if elapsed > trajectory.duration + 2.0:
                    self.halt()
                    raise DriveFault(f"the drives did not end the trajectory {2.0:.0f} s after its "
                                     f"{trajectory.duration:.3f} s; every axis halted")
                time.sleep(LOOP)
        finally:
            self._run_start = None
            if stats is not None:
                stats.update(sent=list(feeder.sent), fill_range=list(feeder.fill_range))
        for j in range(len(self.axes)):
            self._control(j, od.ENABLE_OPERATION)

    def positions(self) -> np.ndarray:
        return np.array([float(axis.units.position(self._read(j, od.POSITION_ACTUAL, 0)))
                         for j, axis in enumerate(self.axes)])

    def halt(self) -> None:
        if self.network is not None:
            for j in range(len(self.axes)):
                self._control(j, od.HALT)

    def quick_stop(self) -> None:
        for j in range(len(self.axes)):
            self._control(j, od.QUICK_STOP)

    def fault_reset(self) -> None:
        self._faults.clear()
        self._emcy.clear()
        for j in range(len(self.axes)):
            self._write(j, od.CONTROLWORD, 0, 0)
            self._write(j, od.CONTROLWORD, 0, od.FAULT_RESET)
