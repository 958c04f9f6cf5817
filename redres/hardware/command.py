"""``redres run``: run a plan file on drives (its parser and handler; cli.py registers it)."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import numpy as np

from ..exceptions import ArgumentError

EXAMPLES = """examples:
  redres run plan.npz --backend sim --log run.npz
  redres run plan.npz --backend epos2 --simulated-drives --inject emcy@1.0 --log run.npz
  redres run plan.npz --backend epos2 --hardware my_robot/hardware.toml --log run.npz --plots plots"""


def add_parser(commands) -> argparse.ArgumentParser:
    """Add the ``run`` command to ``commands`` (the subparsers of ``redres``)."""
    from .epos2_objects import FAULTS  # no canopen needed

    summary = "run a plan file on drives (ideal simulated ones, or maxon EPOS2 over CANopen)"
    run = commands.add_parser("run", help=summary, description=summary, epilog=EXAMPLES,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    run.add_argument("plan", help="the plan file (.npz) written by 'redres plan'")
    run.add_argument("--backend", choices=["sim", "epos2"], default="sim",
                     help="sim: ideal in-process drives; epos2: maxon EPOS2 over CANopen (needs the epos2 extra)")
    run.add_argument("--robot", help="the robot the plan was made for, a bundled name or a URDF/xacro file "
                                     "(default: the plan's, a bundled robot)")
    run.add_argument("--hardware", metavar="FILE",
                     help="hardware file (.toml): bus, drives, units; default: the robot's bundled one")
    run.add_argument("--simulated-drives", action="store_true",
                     help="serve --backend epos2 with simulated EPOS2 drives on a virtual CAN bus")
    run.add_argument("--inject", action="append", default=[], metavar="FAULT@SECONDS[:ACTUATOR]",
                     help=f"inject a fault into a simulated drive ({', '.join(FAULTS)}) at a time into the "
                          "trajectory, into the first axis or ACTUATOR's; may repeat")
    run.add_argument("--log", metavar="FILE", help="run log to write (.npz; also written when the run stops early)")
    run.add_argument("--plots", metavar="FOLDER", help="folder for PNG plots of the run (needs the plots extra)")
    run.set_defaults(run=run_command)
    return run


def parse_fault(text: str) -> tuple[str, float, str | None]:
    """``emcy@1.5`` or ``emcy@1.5:zeta_2`` to (fault, seconds, actuator).

    Raises:
        ArgumentError: Not of that form, or an unknown fault.
    """
    from .epos2_objects import FAULTS  # no canopen needed

    fault, _, rest = text.partition("@")
    seconds, _, actuator = rest.partition(":")
    try:
        at = float(seconds)
    except ValueError:
        at = -1.0
    if fault not in FAULTS or not at >= 0.0:
        raise ArgumentError(f"--inject {text}: expected FAULT@SECONDS[:ACTUATOR], FAULT one of {', '.join(FAULTS)}, "
                            "SECONDS >= 0")
    return fault, at, actuator or None


def run_command(args: argparse.Namespace) -> None:
    """The handler of ``redres run``."""
    from ..cli import ProgressBar
    from ..model import load
    from ..planning import Plan
    from .run_log import load_log
    from .runner import run_plan

    faults = [parse_fault(text) for text in args.inject]
    if args.hardware is not None and not Path(args.hardware).is_file():
        raise ArgumentError(f"--hardware {args.hardware}: no such file")
    for option, value in (("--log", args.log),):
        if value is not None and not Path(value).parent.is_dir():
            raise ArgumentError(f"{option} {value}: folder {Path(value).parent} does not exist")
    if args.plots and importlib.util.find_spec("matplotlib") is None:
        raise ArgumentError("--plots needs matplotlib: pip install 'redres[plots]'")
    plan = Plan.load(args.plan)
    robot = load(args.robot or plan.meta["robot"],
                 **({"variant": plan.meta["variant"]} if plan.meta.get("variant") else {}))
    for fault, _, actuator in faults:
        if actuator is not None and actuator not in robot.actuated_names:
            raise ArgumentError(f"--inject {fault}: no actuator {actuator!r}; actuators: "
                                f"{', '.join(robot.actuated_names)}")
    log = args.log if args.log or not args.plots else str(Path(args.plots) / "run.npz")
    if args.plots:
        Path(args.plots).mkdir(parents=True, exist_ok=True)
    report = run_plan(plan, robot, backend=args.backend, hardware=args.hardware,
                      simulated_drives=args.simulated_drives, faults=faults, log=log, progress=ProgressBar())
    where = f"{args.backend}" + (" on simulated drives" if args.simulated_drives else "")
    error = np.abs(report.final - report.planned)
    worst = int(np.argmax(error))
    print(f"ran {args.plan} ({len(robot.actuated_names)} axes, {where}): completed; {report.samples} samples; "
          f"largest final error {error[worst]:.3g} on {robot.actuated_names[worst]} [m or rad]")
    if report.log is not None:
        print(f"  wrote {report.log}")
    if args.plots:
        from .run_plots import plot_run

        arrays, names, _ = load_log(log)
        for path in plot_run(arrays, names, robot, Path(args.plots)):
            print(f"  wrote {path}")
