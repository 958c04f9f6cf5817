"""Accuracy and time of the gradient projection's reference, against scipy's Radau.

Run: python benchmarks/bench_reference.py [--variant 3PRRR] [--accuracies 1e-4 1e-6 1e-8].
On the bundled pick-and-place, the flow zeta' = grad H is integrated once by scipy's
Radau (rtol 1e-10, atol 1e-12, the task's poses interpolated by a cubic spline between
the 2 ms samples), then by redres at each asked accuracy; prints the knots, the time, the
largest local error estimate and the largest error against Radau. Asserts nothing.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.integrate
import scipy.interpolate

import redres
from redres.costs import KinematicPoints, build_cost
from redres.planning.pipeline import default_config, default_task
from redres.redundancy import gradient_projection


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variant", default="3PRRR")
    parser.add_argument("--accuracies", nargs="*", type=float, default=[1e-4, 1e-5, 1e-6, 1e-7, 1e-8])
    args = parser.parse_args()
    robot = redres.load("3prrr", variant=args.variant)
    task, config = default_task(robot), default_config(robot)
    cost = build_cost(robot, config.costs, config.cost_options)
    start = gradient_projection(robot, cost, task, accuracy=1.0)  # the start's maximum, shared by all
    poses = scipy.interpolate.CubicSpline(task.time, task.poses)
    last = {"q": start.q_knots[0]}

    def right_side(t: float, zeta: np.ndarray) -> np.ndarray:
        last["q"] = robot.inverse_kinematics(poses(t), zeta, q_guess=last["q"], mode=robot.home_mode)
        return cost.evaluate(KinematicPoints(robot, last["q"]))[1][0]

    clock = time.perf_counter()
    exact = scipy.integrate.solve_ivp(right_side, (task.time[0], task.time[-1]), start.zeta[0], method="Radau",
                                      t_eval=task.time, rtol=1e-10, atol=1e-12)
    print(f"{args.variant}: scipy Radau {time.perf_counter() - clock:.1f} s, {exact.nfev} evaluations")
    print(f"{'accuracy':>9} {'knots':>6} {'time [ms]':>10} {'estimate':>9} {'error':>9}")
    for accuracy in args.accuracies:
        gradient_projection(robot, cost, task, accuracy=accuracy)  # warm
        clock = time.perf_counter()
        reference = gradient_projection(robot, cost, task, accuracy=accuracy)
        elapsed = (time.perf_counter() - clock) * 1e3
        error = np.abs(reference.zeta - exact.y.T).max()
        print(f"{accuracy:>9.0e} {len(reference.knots):>6} {elapsed:>10.0f} {reference.error:>9.2e} {error:>9.2e}")


if __name__ == "__main__":
    main()
