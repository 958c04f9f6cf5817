"""The redres command line: inspect, plan, compare.

Every argument is checked before any work; a user error prints one line
(``redres: error: ...``) and exits with status 2; it never prints a traceback.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import sys
import tempfile
import warnings
from pathlib import Path
from typing import NoReturn

import numpy as np

from . import __version__
from .allocator import keep_freed_memory
from .exceptions import ArgumentError, RedresError
from .formats import PARAMETRISATIONS


class ProgressBar:
    """A one-line progress bar on stderr (only when stderr is a terminal)."""

    def __init__(self, stream=sys.stderr):
        self.stream = stream
        self.enabled = stream.isatty()
        self._last: tuple[str, int] | None = None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        percent = int(100 * done / max(total, 1))
        if self._last == (stage, percent):
            return
        self._last = (stage, percent)
        bar = "#" * (percent // 4)
        self.stream.write(f"\r{stage:>22} [{bar:<25}] {percent:3d}%")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()


def _load(args: argparse.Namespace):
    from .model import load

    coordinates = args.task_coordinates.replace(",", " ").split() if args.task_coordinates else None
    fixed = args.fixed_joints.replace(",", " ").split() if args.fixed_joints else None
    return load(args.robot, trust_xacro=args.trust_xacro, task_frame=args.task_frame, task_coordinates=coordinates,
                fixed_joints=fixed, **({"variant": args.variant} if args.variant else {}))


def _check_robot(args: argparse.Namespace) -> None:
    """The robot names a bundled robot or a description file, and ``--variant`` one of its variants."""
    from .model.loading import resolve
    from .model.variants import match_variant

    match_variant(resolve(args.robot), args.variant)


def _check_writable(option: str, folder: Path) -> None:
    """``folder`` (existing) takes a new file: tried with a temporary one."""
    try:
        with tempfile.TemporaryFile(dir=folder, prefix=".redres-check-"):
            pass
    except OSError as error:
        raise ArgumentError(f"{option}: cannot write in folder {folder} ({error.strerror})") from None


def _check_output_file(option: str, value: str) -> None:
    """``value`` can be written as a file: not a folder, in an existing folder that takes files."""
    path = Path(value)
    if path.is_dir():
        raise ArgumentError(f"{option} {value}: is a folder; name a file in it, e.g. {path / 'plan.npz'}")
    if not path.parent.is_dir():
        raise ArgumentError(f"{option} {value}: folder {path.parent} does not exist")
    _check_writable(option, path.parent)


def _check_output_folder(option: str, value: str) -> None:
    """``value`` can be a folder: an existing folder, or a new one under an existing folder that takes files."""
    path = Path(value)
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        what = "is a file" if existing == path else f"is under {existing}, a file"
        raise ArgumentError(f"{option} {value}: {what}; name a folder")
    _check_writable(option, existing)


def _check_input_file(option: str, value: str | None) -> None:
    if value is not None and not Path(value).is_file():
        raise ArgumentError(f"{option} {value}: no such file")


def _check_plotting(option: str) -> None:
    if importlib.util.find_spec("matplotlib") is None:
        raise ArgumentError(f"{option} needs matplotlib: pip install 'redres[plots]'")


def _inspect_data(robot) -> dict:
    lower, upper = robot.lower, robot.upper
    joints = []
    for name in robot.joint_names:
        joint = robot.model.joints[robot.model.getJointId(name)]
        kind = ("actuated" if name in robot.actuated_names else
                "task" if name in robot.task_joint_names else "passive")
        bounded = joint.nq == joint.nv  # a 'continuous' joint (cos, sin) has no position limits
        low, high = (float(limit[joint.idx_q]) if bounded else np.nan for limit in (lower, upper))
        joints.append({"name": name, "role": kind, "redundant": name in robot.redundant_names,
                       "type": joint.shortname(), "lower": low if np.isfinite(low) else None,
                       "upper": high if np.isfinite(high) else None,
                       "velocity": float(robot.velocity_limit[joint.idx_v])})
    for name in robot.locked_names:
        joints.append({"name": name, "role": "locked", "redundant": False, "type": "fixed",
                       "lower": None, "upper": None, "velocity": None})
    return {
        "robot": robot.name, "variant": robot.variant,
        "source": str(robot.description.source) if robot.description.source else None,
        "nq": robot.model.nq, "nv": robot.model.nv, "joints": joints,
        "actuated": robot.actuated_names, "redundant": robot.redundant_names,
        "loops": [{"name": loop.name, "type": loop.type, "rows": int(loop.size), "kept": loop.kept.tolist()}
                  for loop in robot.loops],
        "structural_rank": int(robot.structural_rank),
        "mobility": robot.mobility.__dict__,
        "task": {"frame": robot.task_frame, "coordinates": robot.task_coordinates,
                 "reference": robot.equations.task.reference,
                 "characteristic_length": robot.equations.task.characteristic_length,
                 "joints": robot.task_joint_names},
        "working_mode": {"blocks": [list(b.joints) for b in robot.mode_blocks], "home": list(robot.home_mode),
                         "cuts": [b.cut for b in robot.mode_blocks]},  # a leg's point block: its cut
        "idle_freedoms": [{"held": f.held, "joints": list(f.joints)} for f in robot.idle_freedoms],
        "home": {"pose": robot.pose(robot.q_home).tolist(), "actuated": robot.actuated(robot.q_home).tolist()},
    }


def _print_inspect(data: dict) -> None:
    variant = f" (variant {data['variant']})" if data["variant"] else ""
    print(f"robot {data['robot']}{variant}  from {data['source']}")
    mobility = data["mobility"]
    print(f"  mobility: mechanism {mobility['mechanism']} DOF, end-effector {mobility['end_effector']} DOF, "
          f"{mobility['actuators']} actuators, redundancy {mobility['redundancy']}, "
          f"{mobility['idle']} idle freedoms")
    for freedom in data["idle_freedoms"]:
        print(f"    idle: moves {', '.join(freedom['joints'])}; resolved by holding {freedom['held']}")
    task = data["task"]
    print(f"  task: frame {task['frame']!r}, coordinates {' '.join(task['coordinates'])} in frame "
          f"{task['reference'] or 'world'}, characteristic length {task['characteristic_length']:g} m"
          + (f" (tree joints {' '.join(task['joints'])})" if task["joints"] else ""))
    home = data["home"]
    print("  home: task " + " ".join(f"{c}={v:.6g}" for c, v in zip(task["coordinates"], home["pose"]))
          + "; actuators " + " ".join(f"{n}={v:.6g}" for n, v in zip(data["actuated"], home["actuated"])))
    print(f"  loops: {len(data['loops'])}, structural rank {data['structural_rank']} (nv = {data['nv']})")
    for loop in data["loops"]:
        print(f"    {loop['name']:<16} {loop['type']:<10} {loop['rows']} rows, independent: {loop['kept']}")
    mode = data["working_mode"]
    print("  working mode blocks (home signs): "
          + ", ".join((f"leg at {c}: " if c else "") + f"[{' '.join(b)}]={s:+d}"
                      for b, s, c in zip(mode["blocks"], mode["home"], mode["cuts"])))
    print(f"  {'joint':<12} {'role':<9} {'type':<10} {'lower':>10} {'upper':>10} {'velocity':>10}")
    for joint in data["joints"]:
        role = joint["role"] + ("*" if joint["redundant"] else "")
        limits = ""  # a locked joint: none
        if joint["velocity"] is not None:  # position limits, none for a continuous joint, then velocity
            position = " ".join(f"{'-':>10}" if joint[side] is None else f"{joint[side]:>10.4g}"
                                for side in ("lower", "upper"))
            limits = f"{position} {joint['velocity']:>10.4g}"
        print(f"  {joint['name']:<12} {role:<9} {joint['type']:<10} {limits}")
    print("  (* redundant: the redundancy parameters; SI units: m, rad, m/s, rad/s)")


def _command_inspect(args: argparse.Namespace) -> None:
    _check_robot(args)
    data = _inspect_data(_load(args))
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        _print_inspect(data)


def _summary(plan) -> str:
    """The closing summary."""
    timing = plan.meta["timing"]
    total = sum(timing.values())
    lines = [f"plan {plan.meta['robot']} {plan.meta.get('variant') or ''} task {plan.meta['task']}: "
             f"{len(plan.t) - 1} steps of {plan.meta['dt'] * 1e3:g} ms"]
    lines += [f"  {stage:<20} {seconds * 1e3:9.1f} ms" for stage, seconds in timing.items()]
    lines.append(f"  {'total':<20} {total * 1e3:9.1f} ms")
    if plan.zeta.shape[1]:
        projection = plan.meta["gradient_projection"]
        missed = ("; above it: the task's own time step cannot resolve the flow there, e.g. where it jumps"
                  if projection["error"] > projection["accuracy"] else "")
        if projection.get("parametrisation") == "null_space":
            lines.append(f"  reference by eq. 2 (null space) on {projection['knots']} knots, the path held to "
                         f"{projection['residual']:.2g} (m, rad)")
        else:
            lines.append(f"  reference on {projection['knots']} knots, local error estimate {projection['error']:.2g} "
                         f"(accuracy {projection['accuracy']:.2g}, SI{missed})")
        smoothing = plan.meta["smoothing"]
        lines.append(f"  smoothing cost {smoothing['cost']:.6g} ({smoothing['method']}, "
                     f"{smoothing['iterations']} iterations)" + (f": {smoothing['fallback']}" if smoothing['fallback']
                                                                 else ""))
        lines.append(f"  max |a| {np.abs(plan.zeta_acc).max():.4g}, max |jerk| {np.abs(plan.jerk).max():.4g}, "
                     f"max |v| {np.abs(plan.zeta_vel).max():.4g} (SI)")
    else:
        lines.append("  no redundancy: the plan is the inverse kinematics along the task (no gradient projection, "
                     "no smoothing)")
    worst = int(np.argmin(plan.type2))
    crossings = int(np.sum(np.diff(np.sign(plan.det_a)) != 0))
    lines.append(f"  worst inverse condition of A {plan.type2[worst]:.4g} at t = {plan.t[worst]:.3f} s; "
                 f"det A changes sign {crossings} times")
    lines.append(f"  loop residual {plan.meta['loop_residual']:.2g} m")
    return "\n".join(lines)


def _speed_warnings(robot, plan) -> list[str]:
    """A line per actuated joint whose speed along ``plan`` (central differences of its inputs) passes
    the description's velocity limit: the smoothing bounds the redundant joints only."""
    speeds = np.abs(np.gradient(plan.actuated, plan.t, axis=0))
    limits = robot.velocity_limit[robot.actuated_v]
    lines = []
    for name, speed, limit in zip(robot.actuated_names, speeds.T, limits):
        peak, unit = int(np.argmax(speed)), robot.actuated_units[name]
        if np.isfinite(limit) and limit > 0 and speed[peak] > limit * (1 + 1e-9):
            lines.append(f"  warning: {name} reaches {speed[peak]:.4g} {unit}/s at t = {plan.t[peak]:.3f} s, "
                         f"{speed[peak] / limit:.3g}x its velocity limit {limit:.4g} (the smoothing bounds the "
                         "redundant joints only; redres run's pre-flight check refuses this plan)")
    return lines


def _end_warning(robot, plan) -> list[str]:
    """A line if ``plan`` ends with an actuator still moving (the last central difference of its inputs
    beyond 1 % of its velocity limit, or 1e-3 m/s or rad/s without one): the smoothing prices the final
    velocity (c_fv), it does not hold it at 0, and a drive stops at the last point at once."""
    speeds = np.abs(np.gradient(plan.actuated, plan.t, axis=0, edge_order=2)[-1])
    limits = robot.velocity_limit[robot.actuated_v]
    thresholds = np.where(np.isfinite(limits) & (limits > 0), 0.01 * limits, 1e-3)
    moving = [(name, speed) for name, speed, threshold in zip(robot.actuated_names, speeds, thresholds)
              if speed > threshold]
    if not moving:
        return []
    name, speed = max(moving, key=lambda item: item[1])
    return [f"  warning: the plan ends with {len(moving)} actuator(s) still moving ({name} at {speed:.3g} "
            f"{robot.actuated_units[name]}/s): the final velocity is a cost (c_fv), not a constraint, and "
            "drives stop at the last point at once"]


def _command_plan(args: argparse.Namespace) -> None:
    from .planning import plan

    _check_robot(args)
    _check_input_file("--task", args.task)
    _check_input_file("--config", args.config)
    _check_output_file("--out", args.out)
    if args.plots:
        _check_output_folder("--plots", args.plots)
        _check_plotting("--plots")
    keep_freed_memory()
    robot = _load(args)
    config = None
    if args.parametrisation:  # the config's (the robot's default one, or --config) with its form replaced
        from .planning.config import load_config
        from .planning.pipeline import default_config

        config = load_config(args.config) if args.config else default_config(robot)
        config.parametrisation = args.parametrisation
    result = plan(robot, args.task, config or args.config, progress=ProgressBar())  # None: the robot's defaults
    out = result.save(args.out)
    print(_summary(result))
    for line in _speed_warnings(robot, result) + _end_warning(robot, result):
        print(line)
    print(f"  wrote {out}")
    if args.plots:
        from .plots import plot_plan

        limits = {name: (float(robot.lower[i]), float(robot.upper[i]))
                  for name, i in zip(robot.actuated_names, robot.actuated_q)}
        for path in plot_plan(result, Path(args.plots), robot.actuated_units, limits, loops=bool(robot.loops)):
            print(f"  wrote {path}")


def _command_compare(args: argparse.Namespace) -> None:
    from .model.arm_sidecar import ARM_SIDECAR
    from .model.loading import resolve

    description = resolve(args.robot)
    _check_input_file("--task", args.task)
    _check_input_file("--config", args.config)
    _check_output_folder("--out", args.out)
    if description.name == ARM_SIDECAR:  # a serial arm: its parametrisations and no self-motion, a table
        _compare_arm(args)
        return
    _check_plotting("compare")
    from .planning.compare import compare_variants
    from .plots import plot_comparison

    keep_freed_memory()
    comparison = compare_variants(args.robot, task_file=args.task, config_file=args.config, progress=ProgressBar())
    print("\n".join(comparison.table()))
    for path in plot_comparison(comparison, Path(args.out)):
        print(f"  wrote {path}")


def _compare_arm(args: argparse.Namespace) -> None:
    """``redres compare`` of a serial arm: the table on the terminal and in ``compare.txt``."""
    from .planning.compare import compare_arm, write_table

    keep_freed_memory()
    lines = compare_arm(args.robot, task_file=args.task, config_file=args.config).table()
    print("\n".join(lines))
    print(f"  wrote {write_table(lines, Path(args.out))}")


def _variants_help() -> str:
    """The bundled robots' variants, for the help of ``--variant``."""
    from .model.loading import bundled_robots
    from .model.variants import declared_variants

    listed = []
    for name, path in bundled_robots().items():
        variants = declared_variants(path)
        if variants.names:
            listed.append(f"{name}: {', '.join(variants.names)} (default {variants.default})")
    return ("variant of the robot, any case" + (f"; {'; '.join(listed)}" if listed else "")
            + "; a robot of your own declares its variants in <redres><variants names=...>")


_DESCRIPTION = """redres: redundancy resolution of kinematically redundant robots.

Plan the inputs of every actuator of a closed-chain robot along an end-effector task
(gradient projection, smoothing under actuator limits, inverse kinematics), written as
a self-describing plan file. Bundled robots: see 'redres inspect --help'."""

_EXAMPLES = {
    "inspect": "example:\n  redres inspect 3prrr --variant 3rrr\n  redres inspect path/to/robot.urdf.xacro --json",
    "plan": "examples:\n  redres plan 3prrr --out plan.npz --plots plots\n"
            "  redres plan 3prrr --variant PRRR+2RRR --task my_task.toml --config my_plan.toml --out prrr.npz",
    "compare": "example:\n  redres compare 3prrr --out compare",
}


def _add_robot_arguments(command: argparse.ArgumentParser, variants: str) -> None:
    from .model.loading import bundled_robots

    command.add_argument("robot", help=f"a bundled robot ({', '.join(bundled_robots()) or 'none found'}), "
                                       "or a URDF/xacro file or its folder")
    command.add_argument("--variant", help=variants)
    command.add_argument("--trust-xacro", action="store_true",
                         help="expand a xacro file that is not bundled (it runs Python: see docs/security.md)")
    command.add_argument("--task-frame", help="task frame, where the description names none")
    command.add_argument("--task-coordinates", help="its task coordinates, e.g. 'x y rz'")
    command.add_argument("--fixed-joints", help="joints to freeze at 0 and no longer actuate, as robot.yaml's FIXED "
                                                "(e.g. one leg of a biped)")


class _OneLineParser(argparse.ArgumentParser):
    """argparse's parser, whose errors are one line (argparse prints its usage block first)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``redres`` command."""
    parser = _OneLineParser(prog="redres", description=_DESCRIPTION,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"redres {__version__}",
                        help="print the version and exit")
    parser.add_argument("--debug", action="store_true", help="on an unexpected error, print its traceback")
    debug = _OneLineParser(add_help=False)  # --debug after the command too
    debug.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, summary: str) -> argparse.ArgumentParser:
        return commands.add_parser(name, help=summary, description=summary, epilog=_EXAMPLES.get(name),
                                   formatter_class=argparse.RawDescriptionHelpFormatter, parents=[debug])

    variants = _variants_help()
    inspect = command("inspect", "show a robot's joints, loops, mobility and limits")
    _add_robot_arguments(inspect, variants)
    inspect.add_argument("--json", action="store_true", help="print JSON instead of a table")
    inspect.set_defaults(run=_command_inspect)

    planner = command("plan", "plan all actuator inputs along a task and write the plan file")
    _add_robot_arguments(planner, variants)
    planner.add_argument("--task", help="task file (.toml or .csv); default: the robot's default task")
    planner.add_argument("--config", help="planning config (.toml): costs, weights, limits; default: the "
                                          "robot's plan.toml, else the paper's weights")
    planner.add_argument("--out", default="plan.npz", help="plan file to write (default plan.npz); its folder "
                                                           "must exist")
    planner.add_argument("--plots", metavar="FOLDER", help="folder to write PNG plots into (created if missing; "
                                                           "needs the plots extra)")
    planner.add_argument("--parametrisation", choices=PARAMETRISATIONS,
                         help="how the redundancy is parametrised (overrides the config's [redundancy] "
                              "parametrisation): joints, or null_space (eq. 2, serial arms; docs/arms.md)")
    planner.set_defaults(run=_command_plan)

    compare = command("compare", "plan every variant of a bundled robot on one task; a table and plots")
    compare.add_argument("robot", help="a bundled robot that declares variants")
    compare.add_argument("--task", help="task file (.toml or .csv); default: each variant's default task")
    compare.add_argument("--config", help="planning config (.toml); default: each variant's own")
    compare.add_argument("--out", default="compare", metavar="FOLDER",
                         help="folder for the table and plots (default compare/, created if missing)")
    compare.set_defaults(run=_command_compare)

    from .hardware.command import add_parser as add_run_parser
    add_run_parser(commands)
    from .viewer.command import add_parser as add_view_parser
    add_view_parser(commands)
    return parser


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split())


def _warn_in_one_line(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings on the command line: ``redres: warning: ...``, one line, no source line."""
    print(f"redres: warning: {_one_line(message)}", file=sys.stderr if file is None else file)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status.

    2: bad input (a :class:`RedresError`, one line); 130: interrupted (Ctrl-C); 1: the machine
    (a file system error, out of memory) or an unexpected error, one line with its type and a
    hint to run with ``--debug``, which prints the traceback instead. A closed pipe (``| head``)
    ends quietly.
    """
    args = build_parser().parse_args(argv)
    warnings.showwarning = _warn_in_one_line
    try:
        args.run(args)
        sys.stdout.flush()
    except RedresError as error:
        if args.debug:
            raise
        print(f"redres: error: {_one_line(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("redres: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away: nothing more to say, to anyone
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    # the last line of defence of the command line: any other exception is one line too
    except Exception as error:  # noqa: BLE001
        if args.debug:
            raise
        kind = "out of memory" if isinstance(error, MemoryError) else f"unexpected {type(error).__name__}"
        print(f"redres: error: {kind}: {_one_line(error) or '(no message)'} (run with --debug for the trace)",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
