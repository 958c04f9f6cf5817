"""Time per call of the inverse kinematics and of J: generic (redres) against the closed forms;
then the compiled kinematics of each Pinocchio joint type and of loop cuts with rotation rows
against the Pinocchio path.

Run: python benchmarks/bench_kinematics.py [--joints-only]. Prints tables; asserts nothing about
time. Both are timed per call (one pose) and per pose in a batch of 1000 poses (a trajectory);
the batch also times H1-H3 with their gradients (Table 2 weights). The closed forms
(tests/reference/prrr_closed_form.py) are the paper's eqs. 13-18 in numpy, vectorised.

The joint and cut tables are paired runs: each round times the compiled path and the other
one back to back, in alternating order, so that the shared machine's slow phases hit both;
they print the medians over rounds and the median of the per-round ratios.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import redres
from redres.costs import PAPER_WEIGHTS, KinematicPoints, build_cost
from redres.model import newton
from redres.model.equations import ClosureEquations
from redres.model.tree_kinematics import TreeKinematics

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference import prrr_closed_form as cf  # noqa: E402
from reference.spatial_loops import spatial_loop_urdf  # noqa: E402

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


def _paired(first, second, repeats: int, rounds: int = 7) -> tuple[float, float, float]:
    """Medians of the time per call [us] of ``first`` and ``second`` over rounds that time both back
    to back (alternating which goes first), and the median of their per-round ratios."""
    times = []
    for k in range(rounds):
        pair = {}
        for which in ((0, 1) if k % 2 == 0 else (1, 0)):
            function = (first, second)[which]
            start = time.perf_counter()
            for _ in range(repeats):
                function()
            pair[which] = (time.perf_counter() - start) / repeats * 1e6
        times.append((pair[0], pair[1]))
    a, b = np.array(times).T
    return float(np.median(a)), float(np.median(b)), float(np.median(b / a))


def _composite() -> pin.JointModel:
    joint = pin.JointModelComposite()
    joint.addJoint(pin.JointModelRX(), pin.SE3.Identity())
    joint.addJoint(pin.JointModelPY(), pin.SE3(pin.rpy.rpyToMatrix(0.2, 0.1, 0.0), np.array([0.0, 0.05, 0.0])))
    return joint


JOINTS = {
    "revolute RZ": pin.JointModelRZ, "spherical": pin.JointModelSpherical, "free-flyer": pin.JointModelFreeFlyer,
    "planar": pin.JointModelPlanar, "universal": lambda: pin.JointModelUniversal(np.array([0.0, 0.0, 1.0]),
                                                                                 np.array([1.0, 0.0, 0.0])),
    "spherical ZYX": pin.JointModelSphericalZYX, "translation": pin.JointModelTranslation,
    "helical HX": lambda: pin.JointModelHX(0.1),
    "helical unaligned": lambda: pin.JointModelHelicalUnaligned(np.array([0.36, 0.48, 0.8]), 0.1),
    "composite R+P": _composite,
}
"""Each table row: a chain of six joints of the type."""


def _chain(make) -> pin.Model:
    """Six joints of one type in a chain, placed by fixed rotations and offsets, a frame on the last three."""
    model, parent = pin.Model(), 0
    for k in range(6):
        placement = pin.SE3(pin.rpy.rpyToMatrix(0.3 * k, -0.2, 0.1 * k), np.array([0.1, 0.02 * k, -0.05]))
        parent = model.addJoint(parent, make(), placement, f"j{k}")
        if k >= 3:
            model.addFrame(pin.Frame(f"f{k}", parent, pin.SE3(np.eye(3), np.array([0.05, 0.0, 0.02])),
                                     pin.FrameType.OP_FRAME))
    return model


def joint_table() -> None:
    """Placements, Jacobians and one Jacobian variation of each chain at 1000 configurations."""
    print("\nPer configuration at 1000 configurations: placements and LWA Jacobians of 3 frames, then one "
          "Jacobian variation (chains of 6 joints)")
    print(f"{'joint type':<18} {'nv':>3} {'compiled':>9} {'Pinocchio path':>15} {'ratio':>6}   [us]")
    rng = np.random.default_rng(0)
    for name, make in JOINTS.items():
        model = _chain(make)
        frames = [f for f in range(model.nframes) if model.frames[f].type == pin.FrameType.OP_FRAME]
        compiled, reference = TreeKinematics(model, frames), TreeKinematics(model, frames)
        reference._vectorized = False  # Pinocchio, configuration by configuration
        q = np.array([pin.integrate(model, pin.neutral(model), rng.standard_normal(model.nv)) for _ in range(1000)])
        velocity = rng.standard_normal((1000, 1, model.nv))

        def run(tree: TreeKinematics, q: np.ndarray = q, velocity: np.ndarray = velocity) -> None:
            tree.jacobian_variation(tree.evaluate(q), velocity)

        fast, slow, ratio = _paired(lambda: run(compiled), lambda: run(reference), 1, rounds=5)  # noqa: B023
        print(f"{name:<18} {model.nv:>3} {fast / 1000:>9.2f} {slow / 1000:>15.1f} {ratio:>6.0f}")


def cut_table() -> None:
    """The inverse kinematics of 1000 poses of two-leg spatial loops whose cuts keep rotation rows."""
    print("\nInverse kinematics per pose, 1000 poses from home (Newton, ~4 evaluations): spatial loops whose "
          "cut keeps its rotation rows")
    print(f"{'cut':<9} {'rows':>4} {'compiled Newton':>16} {'numpy Newton':>13} {'ratio':>6} "
          f"{'numpy + Pinocchio':>18} {'ratio':>6}   [us]")
    with tempfile.TemporaryDirectory() as folder:
        for kind in ("revolute", "fixed"):
            path = Path(folder) / f"{kind}.urdf"
            path.write_text(spatial_loop_urdf(kind))
            robots = [redres.load(path) for _ in range(3)]
            general = ClosureEquations(robots[1].model.nv, robots[1].equations.loops, robots[1].equations.task)
            robots[1].data.use(general)  # the rows in numpy, the frames compiled (before rotation rows compiled)
            robots[2].data.use(general)
            robots[2].data.tree._vectorized = False  # and the frames from Pinocchio
            rng = np.random.default_rng(1)
            poses = robots[0].pose(robots[0].q_home) + rng.uniform(-0.005, 0.005, (1000, 2))
            guess = np.broadcast_to(robots[0].q_home, (1000, robots[0].model.nq))
            solvers = [lambda robot=robot, guess=guess, poses=poses: newton.solve(
                robot.data, guess, robot.layout.unknown_v, poses) for robot in robots]
            assert all(s()[1].all() for s in solvers)
            fast, numpy_newton, ratio = _paired(solvers[0], solvers[1], 1, rounds=5)
            _, pinocchio_path, pinocchio_ratio = _paired(solvers[0], solvers[2], 1, rounds=3)
            rows = robots[0].equations.loop_count
            print(f"{kind:<9} {rows:>4} {fast / 1000:>16.2f} {numpy_newton / 1000:>13.1f} {ratio:>6.1f} "
                  f"{pinocchio_path / 1000:>18.1f} {pinocchio_ratio:>6.0f}")
    print("numpy Newton: the same frames compiled, the loop rows and the iteration in numpy (the path of "
          "rotation rows before); numpy + Pinocchio: Pinocchio's frames too. Shared, loaded machine: paired "
          "runs, medians of 5 (3) rounds.")


def main() -> None:
    if "--joints-only" not in sys.argv:
        prrr_table()
    joint_table()
    cut_table()


def prrr_table() -> None:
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
