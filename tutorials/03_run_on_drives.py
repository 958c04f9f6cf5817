"""Run the 3PRRR's pick-and-place plan on drives: first on the ideal ``sim`` backend, then
on six simulated maxon EPOS2 drives over a virtual CAN bus (the ``epos2`` backend, as on
the real robot), and read the run logs back.

Run: python tutorials/03_run_on_drives.py   (needs the epos2 extra: pip install 'redres[epos2]')
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

import redres
from redres.hardware import bundled_hardware, load_hardware, load_log
from redres.hardware.runner import run_plan


def main() -> None:
    robot = redres.load("3prrr", variant="3PRRR")
    plan = redres.plan(robot)  # the default task: 2 s, dt = 2 ms
    hardware = load_hardware(bundled_hardware("3prrr"), robot)  # node ids, encoders, limits
    zeta_1 = hardware.axis("zeta_1").units
    print(f"zeta_1: {zeta_1.counts_per_unit / 1e3:.1f} qc/mm, 0.1 m/s = {float(zeta_1.rpm(0.1)):.0f} rpm")
    with tempfile.TemporaryDirectory() as folder:
        for backend, simulated in (("sim", False), ("epos2", True)):
            log = Path(folder) / f"{backend}.npz"
            report = run_plan(plan, robot, backend, simulated_drives=simulated, log=log)
            arrays, names, meta = load_log(log)
            counts = np.abs([hardware.axis(n).units.counts_per_unit for n in names])  # qc per m or rad
            tracking = (np.abs(arrays["measured"] - arrays["reference"]) * counts).max()
            final = (np.abs(report.final - report.planned) * counts).max()
            print(f"{backend}: {meta['outcome']}, {len(arrays['t'])} samples, largest tracking error "
                  f"{tracking:.1f} qc, final error {final:.2f} qc")
        # a fault in the middle of the run: every axis halts, the log keeps what was measured
        log = Path(folder) / "fault.npz"
        try:
            run_plan(plan, robot, "epos2", simulated_drives=True, faults=[("emcy", 1.0, "zeta_2")], log=log)
        except redres.RedresError as error:
            print(f"stopped: {error}")
        arrays, _, meta = load_log(log)
        print(f"fault log: {meta['outcome']}, samples up to t = {arrays['t'][-1]:.2f} s")


if __name__ == "__main__":
    main()
