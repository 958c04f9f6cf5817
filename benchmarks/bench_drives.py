"""Benchmark of the EPOS2 feeder on simulated drives over python-can's virtual bus.

Run: ``.venv/bin/python benchmarks/bench_drives.py`` (needs the epos2 extra; ~30 s).
Prints, for the 3PRRR's pick-and-place plan at the hardware file's record period and for
a 2 s sine on all six axes at shorter periods: the records per second each axis needs and
what the feeder sent, the fewest and most records the drives' 64-record FIFOs held while
interpolating until the stream's last record (and the feeder's own count), underflows, and the feedback rows per second.
Drives and host share one Python process (threads) on a shared machine: the figures are
noisy; a run that faults says where. No asserts.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

import redres
from redres.exceptions import DriveFault
from redres.hardware import JointTrajectory, axis_limits, bundled_hardware, check_trajectory, load_hardware
from redres.hardware.epos2_backend import Epos2Backend
from redres.hardware.pvt import FIFO_SIZE
from redres.hardware.simulated_drive import SimulatedDrives
from redres.hardware.trajectory import trajectory_from_plan


def sine(names, start, period: float, duration: float = 2.0) -> JointTrajectory:
    """Every axis swings 0.05 (m or rad) about its start at 0.5 Hz, knots every ``period`` s."""
    t = np.round(np.arange(0.0, duration + 1e-9, period), 6)
    phase = 2 * np.pi * 0.5 * t[:, None]
    velocity = np.broadcast_to(0.05 * np.pi * np.cos(phase), (len(t), len(names))).copy()
    return JointTrajectory(t=t, position=start + 0.05 * np.sin(phase), velocity=velocity, names=list(names))


def run(label: str, trajectory: JointTrajectory, hardware, limits, channel: str) -> None:
    hardware = dataclasses.replace(hardware, interface="virtual", channel=channel)
    check_trajectory(trajectory, limits, hardware)
    period = float(trajectory.t[1] - trajectory.t[0])
    rows, stats, outcome = [], {}, "completed"
    drives = SimulatedDrives(hardware, channel, start=trajectory.position[0])
    with drives, Epos2Backend(trajectory.names, hardware=hardware) as backend:
        backend.configure(limits)
        backend.enable()
        backend.move_to(trajectory.position[0])
        begin = time.perf_counter()
        try:
            backend.execute(trajectory, on_sample=lambda t, m: rows.append(t), stats=stats)
        except DriveFault as error:
            outcome = f"FAULT: {error}"
        wall = time.perf_counter() - begin
    fills = np.array([d.fill_range for d in drives.drives.values()])
    sent = np.array(stats.get("sent", [0]))
    low, high = (f"{fills[:, 0].min():5d}", f"{fills[:, 1].max():5d}") if fills[:, 1].max() else ("    -", "    -")
    print(f"{label:<26} {period * 1e3:5.0f} ms {1 / period:7.0f} {sent.min() / wall:9.0f} "
          f"{low} {high}/{FIFO_SIZE} "
          f"{stats['fill_range'][0]:3d}-{stats['fill_range'][1]:<3d} "
          f"{sum(d.underflows for d in drives.drives.values()):4d} {len(rows) / max(wall, 1e-9):7.0f}  {outcome}")


def main() -> None:
    robot = redres.load("3prrr", variant="3PRRR")
    plan = redres.plan(robot)
    hardware = load_hardware(bundled_hardware("3prrr"), robot)
    limits = axis_limits(robot, hardware)
    print(f"6 simulated EPOS2 drives, virtual bus, feeder target {hardware.buffer_target} records per FIFO")
    print(f"{'trajectory':<26} {'record':>8} {'needed':>7} {'fed':>9} {'FIFO min':>8} {'max':>5}    "
          f"{'feeder':>7} {'underflows':>4} {'rows':>7}")
    print(f"{'':<26} {'period':>8} {'rec/s':>7} {'rec/s/axis':>9}")
    plan_trajectory = trajectory_from_plan(plan, hardware.record_period_ms / 1e3)
    run("pick-and-place plan", plan_trajectory, hardware, limits, "bench-plan")
    for period in (0.010, 0.005, 0.002, 0.001):
        run("sine, all axes", sine(robot.actuated_names, np.zeros(len(robot.actuated_names)), period), hardware,
            limits, f"bench-{period}")


if __name__ == "__main__":
    main()
