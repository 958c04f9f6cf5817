"""The cost ``self_clearance`` on the Panda: time per configuration, and the plan of the fold task.

(1) Time per configuration of ``SelfClearance.evaluate`` (value and gradient, the 44 link pairs,
their distances exact to round-off) at configurations
along the fold (the hand folded back beside the shoulder, panda_joint3 held at 0, where some pairs
are within the activation distance) and at random configurations around home; beside it, coal's
``computeDistances`` alone (a yardstick: what the cost took before its distances were its own). (2)
The plan of the fold task (3 s, dt = 2 ms) with ``self_clearance = 1.0`` (activation 0.05 m), and
without it. Each figure is the best and the median of --repeats runs; the machine these were
measured on is shared (2 cores, several engineers): figures are noisy, compare the best and runs
taken side by side. Also prints how many pairs are within the activation distance per configuration
(the pairs whose gradients are summed), which does not depend on the load.

Run: python benchmarks/bench_clearance.py [--repeats N] [--no-plan]. Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

import redres
from redres.costs import COSTS, KinematicPoints
from redres.tasks import load_task

FOLD_POSE = [-0.345, -0.207, 0.095, -0.164, -2.304, 0.256]
"""The hand's displacement from home [m, rad] of the fold task (tests/test_clearance.py's)."""


def _timed(run: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Best and median wall time [s] of ``repeats`` runs of ``run``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times), float(np.median(times))


def _configurations(robot) -> dict[str, np.ndarray]:
    """Configurations along the fold (panda_joint3 = 0) and at random around home."""
    q, fold = robot.q_home, []
    for s in np.linspace(0.0, 1.0, 61):
        q = robot.inverse_kinematics(s * np.array(FOLD_POSE), np.zeros(1), q_guess=q)
        fold.append(q)
    generator = np.random.default_rng(1)
    random = robot.q_home + generator.uniform(-0.8, 0.8, (60, robot.model.nq))
    return {"fold (61)": np.array(fold), "random (60)": random}


def _per_configuration(robot, repeats: int) -> None:
    cost = COSTS.get("self_clearance")(robot)
    print(f"self_clearance on the Panda: {len(cost.geometry.collisionPairs)} pairs, activation "
          f"{cost.activation} m; time per configuration [us], best / median of {repeats}")
    print(f"{'configurations':<14} {'evaluate':>18} {'coal alone':>18} {'pairs < d_a':>12}")
    for name, qs in _configurations(robot).items():
        points = KinematicPoints(robot, qs)
        cost.evaluate(points)
        best, median = _timed(lambda points=points: cost.evaluate(points), repeats)
        coal_best, coal_median = _timed(lambda qs=qs: _coal_distances(cost, qs), repeats)
        within = 0
        for q in qs:
            pin.updateGeometryPlacements(cost.model, cost.data, cost.geometry, cost.geometry_data, q)
            within += len(cost._pairs_within(cost.activation))
        scale = 1e6 / len(qs)
        print(f"{name:<14} {best * scale:>8.0f} / {median * scale:<8.0f} {coal_best * scale:>8.0f} / "
              f"{coal_median * scale:<8.0f} {within / len(qs):>12.2f}")


def _coal_distances(cost, qs: np.ndarray) -> None:
    """coal's distances of every pair at each configuration of ``qs`` (the geometry placed first)."""
    for q in qs:
        pin.updateGeometryPlacements(cost.model, cost.data, cost.geometry, cost.geometry_data, q)
        pin.computeDistances(cost.geometry, cost.geometry_data)


def _plan(robot, repeats: int) -> None:
    folder = Path(robot.description.source).parent
    with tempfile.TemporaryDirectory() as directory:
        task_file, config_file = Path(directory) / "fold.toml", Path(directory) / "plan.toml"
        task_file.write_text('name = "fold"\ncoordinates = ["x", "y", "z", "rx", "ry", "rz"]\ndt = 0.002\n'
                             f'profile = "quintic"\nposes = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0], {FOLD_POSE}]\n'
                             "durations = [3.0]\n")
        config_file.write_text((folder / "plan.toml").read_text().replace("[smoothing]", (
            "self_clearance = 1.0\n[cost_options.self_clearance]\nactivation = 0.05\n[smoothing]")))
        task = load_task(task_file)
        redres.plan(robot, task)  # kernels compiled, caches warm
        print(f"\nPanda fold plan (1501 samples), best / median of {repeats} [s]")
        for name, run in (("with self_clearance", lambda: redres.plan(robot, task, config_file)),
                          ("without", lambda: redres.plan(robot, task))):
            best, median = _timed(run, repeats)
            print(f"{name:<20} {best:8.3f} / {median:<8.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-plan", action="store_true", help="only the time per configuration")
    arguments = parser.parse_args()
    robot = redres.load("panda")
    _per_configuration(robot, arguments.repeats)
    if not arguments.no_plan:
        _plan(robot, max(1, arguments.repeats // 2))


if __name__ == "__main__":
    main()
