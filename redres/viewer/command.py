"""``redres view ROBOT [--variant V] [--plan PLAN ...] [--html FILE] [--speed S]``.

Everything a user can get wrong (a plan that does not load, a plan of another robot, a
bad speed) is checked before the meshcat server starts. With ``--html`` the command
writes the standalone page and ends; without it, it prints the server's URL, waits for a
browser, plays the plans, then follows the sliders until Ctrl-C. The server is stopped
when the command ends, however it ends.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
from pathlib import Path

from ..exceptions import ArgumentError, PlanFileError
from ..planning.plan_file import Plan
from .colormap import DEFAULT_SCALE

EXAMPLES = """examples:
  redres view 3prrr
  redres view 3prrr --plan plan.npz --speed 0.5
  redres view 3prrr --plan 3rrr.npz --plan 3prrr.npz --html compare.html"""


def add_parser(commands) -> argparse.ArgumentParser:
    """Add the ``view`` command to the ``redres`` command's subparsers."""
    summary = "look at a robot and its plans in meshcat (3-D, in a browser), with sliders"
    view = commands.add_parser("view", help=summary, description=summary, epilog=EXAMPLES,
                               formatter_class=argparse.RawDescriptionHelpFormatter)
    view.add_argument("robot", help="bundled robot name or URDF/xacro path")
    view.add_argument("--variant", help="xacro 'variant' argument (default: each plan's own variant)")
    view.add_argument("--plan", action="append", default=[], metavar="PLAN",
                      help="plan file (.npz) to play; repeat it to show plans side by side (e.g. 3RRR and 3PRRR)")
    view.add_argument("--html", metavar="FILE", help="write the standalone page (with the plans' animation) and end")
    view.add_argument("--speed", type=float, default=1.0, help="playback speed, 1 = real time (default 1)")
    view.add_argument("--scale", type=float, default=DEFAULT_SCALE,
                      help=f"1/cond(A) at and above which the platform is green (default {DEFAULT_SCALE:g})")
    view.set_defaults(run=run)
    return view


def _robots(args: argparse.Namespace, plans: list[tuple[str, Plan]]) -> list:
    """The robot to show each plan on (one robot at home without plans); checks that they match."""
    from ..model import load
    from ..model.description import read_description
    from ..model.loading import resolve
    from .view import check_plan

    if plans:  # a plan of another robot: said before the robot is loaded in the plan's variant
        name = read_description(resolve(args.robot)).name
        for path, plan in plans:
            if plan.meta.get("robot") != name:
                raise PlanFileError(f"{path}: a plan of robot {plan.meta.get('robot')}, not of the robot viewed "
                                    f"({name})")
    loaded: dict[str | None, object] = {}

    def robot(variant: str | None):
        if variant not in loaded:
            loaded[variant] = load(args.robot, variant=variant) if variant else load(args.robot)
        return loaded[variant]

    if not plans:
        return [robot(args.variant)]
    robots = []
    for path, plan in plans:
        shown = robot(args.variant or plan.meta.get("variant"))
        check_plan(shown, plan, path)
        robots.append(shown)
    return robots


def run(args: argparse.Namespace) -> None:
    """Run ``redres view``."""
    for name in ("speed", "scale"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            raise ArgumentError(f"--{name} must be a positive number, got {value}")
    if args.html and not Path(args.html).parent.is_dir():
        raise ArgumentError(f"--html {args.html}: folder {Path(args.html).parent} does not exist")
    if importlib.util.find_spec("meshcat") is None:
        raise ArgumentError("redres view needs meshcat: pip install 'redres[viewer]'")
    plans = [(path, Plan.load(path)) for path in args.plan]
    robots = _robots(args, plans)

    from .page import write_html
    from .server import ViewerServer
    from .sliders import Sliders
    from .view import show

    with ViewerServer() as server:
        print(f"meshcat: {server.web_url}", flush=True)
        motions: list[Plan | None] = [plan for _, plan in plans] or [None]
        if args.html:
            show(server, robots, motions, speed=args.speed, live=False, scale=args.scale)
            print(f"wrote {write_html(server.visualizer, args.html)}")
            return
        print("waiting for a browser to open it...", flush=True)
        assert server.visualizer is not None  # started by the with block
        server.visualizer.wait()
        scenes = show(server, robots, motions, speed=args.speed, scale=args.scale)
        last = plans[0][1].q[-1] if plans else None
        print("sliders: the redundant joints and the task coordinates (Open Controls); Ctrl-C to stop", flush=True)
        Sliders(server, scenes[0], last).run()
