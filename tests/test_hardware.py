"""Running plans on drives: units, the hardware file, trajectories, the pre-flight check,
the run log and the ``sim`` backend."""

from __future__ import annotations

import dataclasses
import math
import re
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from bundled import load_variant

import redres
from redres.cli import build_parser, main
from redres.exceptions import (
    BackendNotFound,
    ConfigError,
    DriveFault,
    HardwareError,
    NotWithinLimits,
)
from redres.hardware import (
    AxisUnits,
    JointTrajectory,
    RunLog,
    SimBackend,
    axis_limits,
    bundled_hardware,
    check_trajectory,
    load_hardware,
    load_log,
    open_backend,
    trajectory_from_plan,
)
from redres.hardware.epos2_objects import HALT
from redres.hardware.pvt import hermite, pack_record, unpack_record
from redres.hardware.runner import run_plan
from redres.hardware.simulated_drive import SimulatedDrives

HARDWARE = bundled_hardware("3prrr")


@pytest.fixture(scope="session")
def robot():
    return load_variant("3PRRR")


@pytest.fixture(scope="session")
def plan(robot):
    return redres.plan(robot)


@pytest.fixture(scope="session")
def hardware(robot):
    return load_hardware(HARDWARE, robot)


# ------------------------------------------------------------------ units
def test_rotary_axis_counts_and_rpm_by_hand():
    theta = AxisUnits(reduction=3.5, encoder_cpt=1024)
    # 4 * 1024 qc per motor turn, 3.5 motor turns per joint turn: 4096 * 3.5 / (2 pi) qc/rad
    assert theta.counts_per_unit == pytest.approx(2281.6453, abs=1e-4)  # 14336 / 6.283185
    assert theta.counts(1.0) == 2282 and theta.counts(-1.0) == -2282
    assert theta.counts(2 * math.pi) == 14336  # one joint turn: 3.5 motor turns of 4096 qc
    assert theta.position(14336) == pytest.approx(2 * math.pi, abs=1e-12)
    assert theta.rpm(1.0) == pytest.approx(33.4225, abs=1e-4)  # 3.5 * 60 / (2 pi)
    assert theta.velocity(1200 * 3.5) == pytest.approx(125.6637, abs=1e-4)  # 1200 rpm at the output


def test_ball_screw_axis_counts_and_rpm_by_hand():
    zeta = AxisUnits(reduction=3.5 * 2 * math.pi / 0.010, encoder_cpt=1024)
    assert zeta.counts_per_unit == pytest.approx(1_433_600.0, rel=1e-12)  # 1433.6 qc/mm
    assert zeta.counts(0.600) == 860_160  # the 600 mm stroke
    assert zeta.position(1434) == pytest.approx(1434 / 1_433_600, rel=1e-12)
    assert zeta.rpm(0.100) == pytest.approx(2100.0, rel=1e-12)  # 100 mm/s: 21 rpm per mm/s
    assert zeta.velocity(4200.0) == pytest.approx(0.2, rel=1e-12)
    assert zeta.counts_per_second(2100.0) == pytest.approx(143_360.0, rel=1e-12)  # 100 mm/s * 1433.6 qc/mm


def test_direction_and_offset_both_ways():
    zeta = AxisUnits(reduction=3.5 * 2 * math.pi / 0.010, encoder_cpt=1024, direction=-1, offset_qc=1000)
    assert zeta.counts(0.001) == 1000 - 1434  # -1433.6 from 1000, rounded
    assert zeta.counts(0.0) == 1000
    assert zeta.position(1000 - 14336) == pytest.approx(0.010, rel=1e-12)
    assert zeta.rpm(0.1) == pytest.approx(-2100.0, rel=1e-12)
    assert zeta.velocity(-2100.0) == pytest.approx(0.1, rel=1e-12)
    x = np.linspace(-0.25, 0.25, 101)
    assert np.abs(zeta.position(zeta.counts(x)) - x).max() <= 0.5 / 1_433_600 + 1e-15  # half a count


def test_pvt_record_layout():
    data = pack_record(-860_160, -4200, 10)
    assert len(data) == 8 and data[7] == 10
    assert data[0:4] == (-860_160).to_bytes(4, "little", signed=True)
    assert data[4:7] == (-4200 & 0xFFFFFF).to_bytes(3, "little")
    assert unpack_record(data) == (-860_160, -4200, 10)
    assert int.from_bytes(data, "little") >> 56 == 10  # MSB to LSB: time | velocity | position
    with pytest.raises(ValueError):
        pack_record(0, 2**23, 10)


def test_hermite_meets_its_ends_and_a_cubic():
    p, v, a = hermite(1.0, 2.0, 3.0, -1.0, 0.5, np.array([0.0, 0.5]))
    assert np.allclose(p, [1.0, 3.0]) and np.allclose(v, [2.0, -1.0])
    cubic = np.polynomial.Polynomial([1.0, -2.0, 0.5, 3.0])  # reproduced exactly from its ends
    s = np.linspace(0.0, 0.7, 9)
    p, v, a = hermite(cubic(0.0), cubic.deriv()(0.0), cubic(0.7), cubic.deriv()(0.7), 0.7, s)
    assert np.allclose(p, cubic(s)) and np.allclose(v, cubic.deriv()(s)) and np.allclose(a, cubic.deriv(2)(s))


# ------------------------------------------------------------------ the hardware file
def test_bundled_hardware_file(robot, hardware):
    assert [a.actuator for a in hardware.axes] == robot.actuated_names
    assert [a.node_id for a in hardware.axes] == [1, 2, 3, 4, 5, 6]
    assert hardware.axes[3].units.counts(0.001) == 1434  # 1433.6 qc/mm through the description's reduction


def test_hardware_file_of_a_variant_with_locked_carriages():
    three_rrr = load_variant("3RRR")
    hardware = load_hardware(HARDWARE, three_rrr)
    assert [a.actuator for a in hardware.axes] == ["theta_1", "theta_2", "theta_3"]


def _edited(tmp_path, old: str, new: str):
    path = tmp_path / "hardware.toml"
    text = HARDWARE.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old, new, message", [
    ('actuator = "zeta_3"', 'actuator = "zeta_9"', "no actuator 'zeta_9'"),
    ("node_id = 6", "node_id = 5", "node_id 5 is also the drive of 'zeta_2'"),
    ('actuator = "zeta_3"', 'actuator = "zeta_2"', "'zeta_2' has two drives"),
    ("node_id = 6", "node_id = 100", "is the host's"),
    ("lead_m = 0.010\n", "lead_m = 0.005\n", "mechanicalReduction is 2199.11"),
    ("encoder_cpt = 1024           # 1433.6", "encoder_count = 1024  # 1433.6", "unknown keys ['encoder_count']"),
    ("direction = 1\noffset_qc = 0\nmax_velocity_rpm = 4500      # 0.214",
     ("direction = 2\noffset_qc = 0\nmax_velocity_rpm = 4500      # 0.214"), "direction must be 1 or -1"),
    ("record_period_ms = 10", "record_period_ms = 300", "record_period_ms must be in [1, 255]"),
])
def test_hardware_file_errors_name_the_fault(tmp_path, robot, old, new, message):
    path = _edited(tmp_path, old, new)
    with pytest.raises(ConfigError) as error:
        load_hardware(path, robot)
    assert message in str(error.value) and str(path) in str(error.value)


def test_hardware_file_without_an_actuators_drive(tmp_path, robot):
    text = HARDWARE.read_text()
    path = tmp_path / "hardware.toml"
    path.write_text(text[:text.rindex("[[axis]]")])
    with pytest.raises(ConfigError, match=r"no \[\[axis\]\] for actuators \['zeta_3'\]"):
        load_hardware(path, robot)


# ------------------------------------------------------------------ trajectories and the pre-flight check
def test_trajectory_knots_are_plan_samples_and_cubics_follow_the_plan(plan):
    trajectory = trajectory_from_plan(plan, 0.010)
    assert trajectory.t[1] == pytest.approx(0.010) and trajectory.duration == pytest.approx(plan.t[-1])
    knots = np.searchsorted(plan.t, trajectory.t - 1e-12)
    assert np.array_equal(trajectory.position, plan.actuated[knots])
    between = trajectory.sample(plan.t)[0]  # every plan sample, most of them between knots
    assert np.abs(between - plan.actuated).max() < 2e-6  # [m, rad]
    velocity = np.gradient(plan.actuated, plan.t, axis=0)  # first order, independent of the knots
    assert np.abs(trajectory.sample(plan.t)[1] - velocity).max() < 0.02


def test_plan_passes_the_pre_flight_check(robot, plan, hardware):
    check_trajectory(trajectory_from_plan(plan, 0.010), axis_limits(robot, hardware), hardware)


def _faster(trajectory, factor):
    return JointTrajectory(t=trajectory.t / factor, position=trajectory.position,
                           velocity=trajectory.velocity * factor, names=trajectory.names)


def test_pre_flight_refuses_a_plan_beyond_a_speed_limit(robot, plan, hardware):
    trajectory = trajectory_from_plan(plan, 0.010)
    with pytest.raises(NotWithinLimits) as error:  # twice as fast: zeta_1 at 0.4 m/s
        check_trajectory(_faster(trajectory, 2.0), axis_limits(robot, hardware), hardware)
    assert error.value.joint == "zeta_1" and "velocity" in str(error.value) and "m/s" in str(error.value)
    fastest = np.argmax(np.abs(trajectory.velocity[:, 3]) > 0.1)  # the first knot past half the limit
    assert error.value.time == pytest.approx(trajectory.t[fastest] / 2.0, abs=0.01)


def test_pre_flight_refuses_positions_and_accelerations(robot, plan, hardware):
    trajectory = trajectory_from_plan(plan, 0.010)
    limits = axis_limits(robot, hardware)
    shifted = trajectory.position.copy()
    shifted[:, 5] += 0.25 - shifted[:, 5].max()  # zeta_3 reaches 0.25 m, past its 0.2492 m stroke
    moved = JointTrajectory(trajectory.t, shifted, trajectory.velocity, trajectory.names)
    with pytest.raises(NotWithinLimits, match=r"zeta_3: position 0\.249\d* m at .* outside its limits "
                       r"\[-0\.2492, 0\.2492\] m") as error:
        check_trajectory(moved, limits, hardware)
    first = trajectory.t[np.argmax(shifted[:, 5] > 0.2492)]  # the first knot past the stroke
    assert first - 0.010 <= error.value.time <= first
    fast = dataclasses.replace(limits, velocity=limits.velocity * 10, drive_velocity=limits.drive_velocity * 10)
    with pytest.raises(NotWithinLimits, match="zeta_1: acceleration"):  # 1.25 times faster: 0.83 * 1.56 m/s^2
        check_trajectory(_faster(trajectory, 1.25), fast, hardware)


def test_pre_flight_refuses_records_the_drives_cannot_carry(robot, plan, hardware):
    limits = axis_limits(robot, hardware)
    with pytest.raises(NotWithinLimits, match="not a whole millisecond"):  # 10 ms knots / 0.8 = 12.5 ms
        check_trajectory(_faster(trajectory_from_plan(plan, 0.010), 0.8), limits, hardware)
    with pytest.raises(NotWithinLimits, match="spans 300 ms"):
        check_trajectory(trajectory_from_plan(plan, 0.300), limits, hardware)


# ------------------------------------------------------------------ the run log and the backends
def test_run_log_written_whole_and_read_back(tmp_path):
    log = RunLog(["a", "b"])
    for k in range(5):
        log.add(0.01 * k, [k, -k], [k + 0.5, -k])
    path = log.save(tmp_path / "run.npz", {"outcome": "completed"})
    arrays, names, meta = load_log(path)
    assert names == ["a", "b"] and meta == {"outcome": "completed"}
    assert np.allclose(arrays["t"], 0.01 * np.arange(5)) and arrays["measured"][3].tolist() == [3.5, -3.0]
    assert [p.name for p in tmp_path.iterdir()] == ["run.npz"]  # no temporary file left
    with pytest.raises(HardwareError, match="cannot write the run log"):
        log.save(tmp_path / "missing" / "run.npz", {})


def test_sim_backend_runs_the_plan(robot, plan, hardware):
    trajectory = trajectory_from_plan(plan, 0.010)
    limits = axis_limits(robot, hardware)
    samples = []
    with open_backend("sim", trajectory.names) as drives:
        drives.configure(limits)
        drives.enable()
        drives.move_to(trajectory.position[0])
        assert np.array_equal(drives.positions(), plan.actuated[0])
        drives.execute(trajectory, lambda t, measured: samples.append((t, measured)))
        final = drives.positions()
    t = np.array([s[0] for s in samples])
    measured = np.array([s[1] for s in samples])
    assert np.all(np.diff(t) > 0) and t[-1] == pytest.approx(plan.t[-1])
    assert np.abs(measured - trajectory.sample(t)[0]).max() < 1e-6
    assert np.array_equal(final, plan.actuated[-1])


def test_sim_backend_keeps_to_its_limits_and_stops_on_exit(robot, plan, hardware):
    limits = axis_limits(robot, hardware)
    trace: list[np.ndarray] = []
    drives = SimBackend(robot.actuated_names, on_step=trace.append)  # the positions after every period
    halts = []
    drives.halt = lambda: halts.append(True)  # what the context manager calls on the way out
    with pytest.raises(RuntimeError), drives:
            drives.configure(limits)
            drives.enable()
            start = drives.positions()
            target = start + np.r_[1.0, 0, 0, 0.1, 0, 0]
            trace.append(start)
            drives.move_to(target)
            assert np.allclose(trace[-1], target, atol=1e-12) and np.array_equal(drives.positions(), trace[-1])
            raise RuntimeError("stop")
    assert halts == [True]
    speed = np.abs(np.diff(trace, axis=0)) / 1e-3
    assert np.all(speed <= limits.drive_velocity + 1e-9) and speed[:, 3].max() > 0.9 * limits.drive_velocity[3]
    acceleration = np.abs(np.diff(speed, axis=0)) / 1e-3
    assert np.all(acceleration <= limits.acceleration * (1 + 1e-9))


def test_unknown_backend_and_missing_extra(monkeypatch):
    with pytest.raises(BackendNotFound, match="known: epos2, sim"):
        open_backend("ethercat", ["a"])
    monkeypatch.setitem(sys.modules, "canopen", None)  # as if not installed
    for module in ("epos2_backend", "simulated_drive"):
        monkeypatch.delitem(sys.modules, f"redres.hardware.{module}", raising=False)
    with pytest.raises(BackendNotFound, match=r"pip install 'redres\[epos2\]'"):
        open_backend("epos2", ["a"])
    assert "run" in build_parser().format_help()  # the command line needs no extra to start


# ------------------------------------------------------------------ EPOS2 over CANopen, on simulated drives
_CHANNEL = iter(range(10**6))


def _virtual(tmp_path, text: str | None = None) -> tuple[str, Path]:
    """A copy of the bundled hardware file on a new virtual channel; its channel and path."""
    channel = f"redres-test-{next(_CHANNEL)}"
    text = (text or HARDWARE.read_text()).replace('interface = "socketcan"', 'interface = "virtual"').replace(
        'channel = "can0"', f'channel = "{channel}"')
    path = tmp_path / f"{channel}.toml"
    path.write_text(text)
    return channel, path


def test_plan_runs_on_six_simulated_epos2_drives(tmp_path, robot, plan):
    channel, path = _virtual(tmp_path)
    hardware = load_hardware(path, robot)
    trajectory = trajectory_from_plan(plan, hardware.record_period_ms / 1e3)
    # the motors start 20 mrad / 2 mm from the first point: the move there runs in Profile Position Mode
    away = np.r_[0.02, 0.02, 0.02, 2e-3, 2e-3, 2e-3]
    drives = SimulatedDrives(hardware, channel, start=trajectory.position[0] - away)
    report = run_plan(plan, robot, "epos2", hardware=path, simulated_drives=drives, log=tmp_path / "run.npz")
    times_ms = np.rint(trajectory.t * 1e3).astype(int)
    for j, axis in enumerate(hardware.axes):
        drive = drives.drives[axis.actuator]
        counts = axis.units.counts(trajectory.position[:, j])
        rpm = np.rint(axis.units.rpm(trajectory.velocity[:, j])).astype(int)
        spans = np.r_[np.diff(times_ms), 0]
        assert drive.records == list(zip(counts.tolist(), rpm.tolist(), spans.tolist())), axis.actuator  # all, in order
        # no underflow; the feeder kept the FIFO between the drive's warning levels (4 and 60 records)
        assert drive.underflows == 0 and drive.fill_range[0] >= 4 and drive.fill_range[1] <= 60
        assert abs(drive.actual - axis.units.counts(plan.actuated[-1, j])) <= 1  # within one quadcount
    assert np.all(np.abs(report.final - plan.actuated[-1]) * [a.units.counts_per_unit for a in hardware.axes] <= 1.0)
    arrays, names, meta = load_log(tmp_path / "run.npz")
    assert names == robot.actuated_names and meta["outcome"] == "completed" and meta["backend"] == "epos2"
    t = arrays["t"]
    assert t[0] < 0.02 and t[-1] > trajectory.duration - 0.02 and np.median(np.diff(t)) <= 0.010  # 100 Hz or more
    error_qc = np.abs(arrays["measured"] - arrays["reference"]) * np.abs([a.units.counts_per_unit
                                                                         for a in hardware.axes])
    assert error_qc.max() <= hardware.following_error_qc


@pytest.mark.parametrize("fault, text", [("emcy", "EMCY 0x2310 over-current"), ("heartbeat-loss", "heartbeat lost"),
                                         ("underflow", "underflow"), ("following-error", "following error")])
def test_injected_fault_halts_every_axis_and_keeps_the_log(tmp_path, robot, plan, fault, text):
    channel, path = _virtual(tmp_path)
    hardware = load_hardware(path, robot)
    trajectory = trajectory_from_plan(plan, hardware.record_period_ms / 1e3)
    drives = SimulatedDrives(hardware, channel, start=trajectory.position[0])
    drives.inject(fault, 0.5, "zeta_1")  # zeta_1 moves at its 0.2 m/s then
    log = tmp_path / "run.npz"
    with pytest.raises(DriveFault) as error:
        run_plan(plan, robot, "epos2", hardware=path, simulated_drives=drives, log=log)
    message = str(error.value)
    assert "\n" not in message and message.startswith("zeta_1 (node 4)") and text in message
    assert "every axis halted" in message and error.value.axis == "zeta_1"
    for name, drive in drives.drives.items():
        assert drive.velocity == 0.0, name  # at rest
        assert drive.state == "fault" or HALT in drive.commands, name  # faulted, or told to halt
        assert len(drive.records) < len(trajectory.t)  # stopped before the end of the stream
    arrays, _, meta = load_log(log)  # on disk, whole
    assert meta["outcome"] == "fault" and meta["fault"] == message
    assert arrays["t"].shape[0] == arrays["measured"].shape[0] == arrays["reference"].shape[0] > 25
    assert 0.45 < arrays["t"][-1] < 0.5 + hardware.heartbeat_timeout_ms / 1e3 + 0.5


def test_command_line_run_and_fault_exit(tmp_path, robot, plan, capsys):
    plan_file = plan.save(tmp_path / "plan.npz")
    assert main(["run", str(plan_file), "--backend", "sim", "--log", str(tmp_path / "sim.npz"),
                 "--plots", str(tmp_path / "plots")]) == 0
    assert "completed" in capsys.readouterr().out
    for name in ("run_joints.png", "run_pose.png"):
        assert (tmp_path / "plots" / name).read_bytes().startswith(b"\x89PNG")
    arrays, _, meta = load_log(tmp_path / "sim.npz")
    assert meta["outcome"] == "completed" and np.abs(arrays["measured"] - arrays["reference"]).max() < 1e-6
    status = main(["run", str(plan_file), "--backend", "epos2", "--simulated-drives", "--inject", "emcy@0.3:theta_2",
                   "--log", str(tmp_path / "epos2.npz")])
    error = capsys.readouterr().err
    assert status == 2 and error.count("\n") == 1 and "theta_2 (node 2)" in error and "over-current" in error
    assert load_log(tmp_path / "epos2.npz")[2]["outcome"] == "fault"
    assert main(["run", str(plan_file), "--inject", "sparks@1"]) == 2
    assert "FAULT one of emcy, heartbeat-loss, underflow, following-error" in capsys.readouterr().err


def _faster_plan(plan, factor):
    return dataclasses.replace(plan, t=plan.t / factor)


@pytest.mark.parametrize("case", ["beyond a limit", "unknown actuator", "duplicate node id", "unreachable bus",
                                  "other encoder"])
def test_refused_runs_send_no_motion(tmp_path, robot, plan, case):
    channel, path = _virtual(tmp_path)
    hardware = load_hardware(path, robot)
    drives = SimulatedDrives(hardware, channel, start=plan.actuated[0])
    run, expected = plan, (NotWithinLimits, ConfigError, ConfigError, HardwareError, HardwareError)[
        ["beyond a limit", "unknown actuator", "duplicate node id", "unreachable bus", "other encoder"].index(case)]
    if case == "beyond a limit":
        run, message = _faster_plan(plan, 2.0), "zeta_1: velocity"
    elif case == "unknown actuator":
        path.write_text(path.read_text().replace('actuator = "zeta_3"', 'actuator = "zeta_4"'))
        message = "no actuator 'zeta_4'"
    elif case == "duplicate node id":
        path.write_text(path.read_text().replace("node_id = 6", "node_id = 2"))
        message = "node_id 2 is also the drive of 'theta_2'"
    elif case == "unreachable bus":
        path.write_text(path.read_text().replace(f'channel = "{channel}"', 'channel = "nobody-listens"'))
        message = "theta_1 (node 1) does not answer on virtual channel 'nobody-listens'"
    else:  # the file says 2048 counts per turn, the drive has 1024
        path.write_text(path.read_text().replace("encoder_cpt = 1024", "encoder_cpt = 2048", 1))
        message = ("theta_1 (node 1): the drive's encoder has 1024 counts per turn (0x2210:1), the hardware file says "
                   "encoder_cpt = 2048")
    with drives:
        with pytest.raises(expected, match=re.escape(message)):
            run_plan(run, robot, "epos2", hardware=path)
        time.sleep(0.05)
    for drive in drives.drives.values():
        assert drive.moved == [] and drive.records == [] and drive.commands == []  # not a controlword


def test_a_bus_that_cannot_be_opened(tmp_path, robot, plan):
    path = tmp_path / "hardware.toml"
    path.write_text(HARDWARE.read_text().replace('channel = "can0"', 'channel = "no-such-can9"'))
    with pytest.raises(HardwareError, match="cannot open the CAN bus \\(socketcan channel 'no-such-can9'\\)"):
        run_plan(plan, robot, "epos2", hardware=path)


def test_epos2_homing_quick_stop_and_fault_reset(tmp_path, robot):
    channel, path = _virtual(tmp_path)
    hardware = load_hardware(path, robot)
    limits = axis_limits(robot, hardware)
    start = np.r_[0.3, -0.2, 0.1, 0.01, -0.02, 0.03]
    drives = SimulatedDrives(hardware, channel, start=start)
    with drives, open_backend("epos2", robot.actuated_names, hardware=hardware) as backend:
        backend.configure(limits)
        backend.enable()
        assert np.allclose(backend.positions(), start, atol=1e-3)  # within a count
        backend.home()  # method 35: where the motors stand becomes joint zero (the offsets of the file)
        assert np.array_equal(backend.positions(), np.zeros(6))
        backend.quick_stop()
        time.sleep(0.05)
        assert all(d.state == "quick stop active" for d in drives.drives.values())
        drives.raise_fault("theta_3", 0x2310)  # a fault outside a run, as a drive would raise one
        time.sleep(0.05)
        with pytest.raises(HardwareError, match=r"theta_3 \(node 3\) is in fault \(EMCY 0x2310 over-current\)"):
            backend.enable()
        backend.fault_reset()
        backend.enable()
        assert all(d.state == "operation enabled" for d in drives.drives.values())
