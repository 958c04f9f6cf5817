"""The Panda's reach task by redres's plan (both redundancy parametrisations: (a) the joint
panda_joint3 as zeta, (b) the null-space form of eq. 2) and by two outside yardsticks, side by side.

Yardsticks: (1) a plain resolved-rate controller with a null-space gradient,
q' = J+ (x'_d + K e) + (I - J+ J) k grad H, H the same joint-limit criterion as redres's
``joint_limit_margin`` (Liegeois), written here from Pinocchio alone; (2) pink's differential
inverse kinematics (``pip install pin-pink``, the ``bench`` extra): a frame task plus a
posture task towards home, solved by its QP with the model's joint limits, as its users
write it. Every method is measured on the same arm model, read apart from redres (the URDF
of example-robot-data, gripper locked): path error by Pinocchio's forward kinematics (max
position [m] and orientation [rad]), joint-limit margin (smallest distance of any joint to
its limits along the path [rad]), smallest Yoshikawa manipulability sqrt(det(J J^T)) of the
hand's 6x7 world-aligned Jacobian, the largest joint speed, acceleration and jerk (finite
differences of the samples over dt, dt^2, dt^3, any joint), and time (best of --repeats; redres's plan from a loaded
robot, the Numba kernels compiled by a first run).

Run: python benchmarks/bench_arms.py [--repeats N]. Prints a table; asserts nothing.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin

import redres
from redres.planning.pipeline import default_config
from redres.tasks import Task, load_task

URDF = "panda_description/urdf/panda.urdf"
FRAME = "panda_hand_tcp"
ARM_JOINTS = [f"panda_joint{k}" for k in range(1, 8)]
GAIN = 50.0          # [1/s] the resolved-rate controller's pose feedback K
NULL_GAIN = 20.0     # [rad/s] its null-space gain k (redres's plan.toml weighs joint_limit_margin by 20)
POSTURE_COST = 1e-3  # pink's posture task cost, against 1 for the frame task


def arm_model(home: dict[str, float]) -> tuple[pin.Model, np.ndarray]:
    """The Panda of example-robot-data with its fingers locked, and its home configuration (7,)."""
    root = importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots")
    full = pin.buildModelFromUrdf(str(Path(str(root)) / URDF))
    fingers = [full.getJointId(name) for name in full.names if "finger" in name]
    model = pin.buildReducedModel(full, fingers, pin.neutral(full))
    assert [model.names[i] for i in range(1, model.njoints)] == ARM_JOINTS
    return model, np.array([home.get(name, 0.0) for name in ARM_JOINTS])


def desired_placements(model: pin.Model, q_home: np.ndarray, task: Task) -> list[pin.SE3]:
    """The hand's placements in the world along the task (displacements from its home pose)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q_home)
    home = data.oMf[model.getFrameId(FRAME)].copy()
    return [home * pin.SE3(pin.exp3(pose[3:]), pose[:3]) for pose in task.poses]


def limit_gradient(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """Gradient of H = -(1/n) sum ((q_i - mid_i) / range_i)^2 [1/rad]."""
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    return -2.0 / len(q) * (q - 0.5 * (lower + upper)) / (upper - lower) ** 2


def resolved_rate(model: pin.Model, q_home: np.ndarray, targets: list[pin.SE3], dt: float) -> np.ndarray:
    """Resolved-rate path with the null-space gradient of the joint-limit criterion, shape (n+1, 7)."""
    data, frame = model.createData(), model.getFrameId(FRAME)
    q, path = q_home.copy(), [q_home.copy()]
    for now, after in zip(targets[:-1], targets[1:]):
        jacobian = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        placement = data.oMf[frame]
        error = np.concatenate([now.translation - placement.translation,
                                pin.log3(now.rotation @ placement.rotation.T)])
        feedforward = np.concatenate([(after.translation - now.translation) / dt,
                                      pin.log3(after.rotation @ now.rotation.T) / dt])
        pseudo_inverse = np.linalg.pinv(jacobian)
        velocity = (pseudo_inverse @ (feedforward + GAIN * error)
                    + (np.eye(model.nv) - pseudo_inverse @ jacobian) @ (NULL_GAIN * limit_gradient(model, q)))
        q = pin.integrate(model, q, velocity * dt)
        path.append(q.copy())
    return np.array(path)


def pink_path(model: pin.Model, q_home: np.ndarray, targets: list[pin.SE3], dt: float) -> np.ndarray:
    """pink's differential IK: a frame task on the hand plus a posture task to home, shape (n+1, 7)."""
    import pink
    from pink.tasks import FrameTask, PostureTask

    configuration = pink.Configuration(model, model.createData(), q_home.copy())
    hand = FrameTask(FRAME, position_cost=1.0, orientation_cost=1.0)
    posture = PostureTask(cost=POSTURE_COST)
    posture.set_target(q_home)
    path = [q_home.copy()]
    for target in targets[1:]:
        hand.set_target(target)
        velocity = pink.solve_ik(configuration, [hand, posture], dt, solver="proxqp")
        configuration.integrate_inplace(velocity, dt)
        path.append(configuration.q.copy())
    return np.array(path)


def figures(model: pin.Model, path: np.ndarray, targets: list[pin.SE3], dt: float) -> tuple[float, ...]:
    """(max position error [m], max orientation error [rad], joint-limit margin [rad], min manipulability,
    max joint speed [rad/s], acceleration [rad/s^2], jerk [rad/s^3])."""
    data, frame = model.createData(), model.getFrameId(FRAME)
    position, orientation, manipulability = 0.0, 0.0, np.inf
    for q, target in zip(path, targets):
        jacobian = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        pin.framesForwardKinematics(model, data, q)
        reached = data.oMf[frame]
        position = max(position, float(np.linalg.norm(reached.translation - target.translation)))
        orientation = max(orientation, float(np.linalg.norm(pin.log3(reached.rotation.T @ target.rotation))))
        manipulability = min(manipulability, float(np.sqrt(np.linalg.det(jacobian @ jacobian.T))))
    margin = float(np.minimum(path - model.lowerPositionLimit, model.upperPositionLimit - path).min())
    rates = [float(np.abs(np.diff(path, order, axis=0)).max() / dt ** order) for order in (1, 2, 3)]
    return (position, orientation, margin, manipulability, *rates)


def best_time(run: Callable[[], np.ndarray], repeats: int) -> tuple[np.ndarray, float]:
    """The result of ``run`` and its best wall time over ``repeats`` runs [s]."""
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = run()
        seconds.append(time.perf_counter() - start)
    return result, min(seconds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    robot = redres.load("panda")
    assert robot.description.source is not None  # the bundled arm.toml
    task = load_task(robot.description.source.parent / "tasks" / "reach.toml")
    home = dict(zip(robot.actuated_names, robot.actuated(robot.q_home)))
    model, q_home = arm_model(home)
    targets = desired_placements(model, q_home, task)
    columns = [robot.actuated_names.index(name) for name in ARM_JOINTS]

    def redres_path(parametrisation: str) -> np.ndarray:
        config = replace(default_config(robot), parametrisation=parametrisation)
        return redres.plan(robot, config=config).q[:, robot.actuated_q][:, columns]

    redres_path("joints")  # a first run: caches warmed
    methods: dict[str, Callable[[], np.ndarray]] = {
        "redres (a) joints": lambda: redres_path("joints"),
        "redres (b) null space": lambda: redres_path("null_space"),
        "resolved rate + null space": lambda: resolved_rate(model, q_home, targets, task.dt)}
    try:
        import pink  # noqa: F401
        methods["pink (frame + posture)"] = lambda: pink_path(model, q_home, targets, task.dt)
    except ImportError:
        print("pink is not installed (pip install pin-pink): its row is left out")
    print(f"Panda reach task: {len(task.time)} samples, dt = {task.dt * 1e3:g} ms, {task.time[-1]:g} s; "
          f"times best of {args.repeats}")
    print(f"{'method':<28} {'pos. err [m]':>12} {'rot. err [rad]':>14} {'limit margin [rad]':>18} "
          f"{'min manip.':>10} {'max |v|':>8} {'max |a|':>8} {'max |jerk|':>10} {'time [ms]':>9}")
    for name, run in methods.items():
        path, seconds = best_time(run, args.repeats)
        position, orientation, margin, manipulability, speed, acceleration, jerk = figures(model, path, targets,
                                                                                            task.dt)
        print(f"{name:<28} {position:>12.2e} {orientation:>14.2e} {margin:>18.4f} {manipulability:>10.4f} "
              f"{speed:>8.3f} {acceleration:>8.3f} {jerk:>10.4g} {seconds * 1e3:>9.0f}")


if __name__ == "__main__":
    main()
