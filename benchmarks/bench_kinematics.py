"""Time per call of the inverse kinematics and of J: generic (redres) against the closed forms.

Run: python benchmarks/bench_kinematics.py. Prints a table; asserts nothing about time.
Both are timed per call (one pose) and per pose in a batch of 1000 poses (a trajectory);
the batch also times H1-H3 with their gradients (Table 2 weights). The closed forms
(tests/reference/prrr_closed_form.py) are the paper's eqs. 13-18 in numpy, vectorised.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import redres
from redres.costs import PAPER_WEIGHTS, KinematicPoints, build_cost

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference import prrr_closed_form as cf  # noqa: E402

ACTIVE = {"3RRR": (), "PRRR+2RRR": (0,), "2PRRR+RRR": (0, 1), "3PRRR": (0, 1, 2)}


def _per_call(function, repeats: int) -> float:
    """Median over 5 rounds of the mean time per call [us]."""
    rounds = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(repeats):
            function()
        rounds.append((time.perf_counter() - start) / repeats * 1e6)
    return float(np.median(rounds))


def main() -> None:
    print(f"{'variant':<11} {'IK warm':>8} {'IK cold':>8} {'J':>6} {'IK/pose':>8} {'J/pose':>7} {'H/pose':>7} "
          f"{'IK closed':>10} {'IK closed/pose':>15} {'J closed':>9}   [us]")
    generator = np.random.default_rng(0)
    for variant, active in ACTIVE.items():
        robot = redres.load("3prrr", variant=variant)
        pose = np.array([0.02, -0.01, 0.1])
        redundant = np.full(len(active), 0.03)
        q = robot.inverse_kinematics(pose, redundant)
        nearby = pose + np.array([1e-4, -1e-4, 1e-4])
        warm = _per_call(lambda: robot.inverse_kinematics(nearby, redundant, q_guess=q, mode=robot.home_mode), 300)
        cold = _per_call(lambda: robot.inverse_kinematics(pose, redundant), 100)
        jacobian = _per_call(lambda: robot.jacobian(q), 300)
        poses = pose + generator.uniform(-0.01, 0.01, (1000, 3))
        batch_redundant = np.broadcast_to(redundant, (1000, len(redundant)))
        solved = robot.inverse_kinematics_path(poses, batch_redundant, q_start=q)
        shifted = poses + 1e-4
        batch_ik = _per_call(lambda: robot.solve_inverse_kinematics(shifted, batch_redundant, solved,
                                                                    robot.home_mode), 3) / 1000
        batch_j = _per_call(lambda: robot.jacobian(solved + 0.0), 3) / 1000  # a new array: no cached kinematics
        cost = build_cost(robot, PAPER_WEIGHTS) if active else None
        batch_h = (_per_call(lambda: cost.evaluate(KinematicPoints(robot, solved + 0.0)), 3) / 1000
                   if active else float("nan"))
        zeta = np.zeros(3)
        zeta[list(active)] = redundant
        theta_home = np.array([robot.q_home[robot.model.joints[robot.model.getJointId(f"theta_{i}")].idx_q]
                               for i in (1, 2, 3)])
        beta_home = theta_home + np.array([robot.q_home[robot.model.joints[robot.model.getJointId(f"beta_{i}")].idx_q]
                                           for i in (1, 2, 3)])
        mode = cf.working_mode(theta_home, beta_home)
        closed_ik = _per_call(lambda: cf.inverse_kinematics(pose, zeta, mode), 300)
        batch = _per_call(lambda: cf.inverse_kinematics(poses, np.broadcast_to(zeta, (1000, 3)), mode), 10) / 1000
        theta, beta = cf.inverse_kinematics(pose, zeta, mode)
        closed_j = _per_call(lambda: cf.jacobian(pose, zeta, theta, beta, active), 300)
        print(f"{variant:<11} {warm:>8.1f} {cold:>8.1f} {jacobian:>6.1f} {batch_ik:>8.1f} {batch_j:>7.1f} "
              f"{batch_h:>7.1f} {closed_ik:>10.1f} {batch:>15.2f} {closed_j:>9.1f}")
    print("IK warm: Newton from a solution 1e-4 away; IK cold: from home; /pose: in a batch of 1000 poses "
          "(IK from solutions 1e-4 away); H: H1-H3 and their gradients.")


if __name__ == "__main__":
    main()
