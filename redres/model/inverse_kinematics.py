r"""Inverse and forward kinematics of a closed chain, and its working mode.

* inverse kinematics :math:`q(X, \zeta)` by Newton on the loop rows and the task rows, with the
  redundant joints fixed, keeping the working mode (for one pose, N poses, or a path);
* forward kinematics :math:`q(\Theta)` by Newton on the loop rows, actuators fixed.

The working mode is read off the block-triangular form of the inverse-kinematics Jacobian (one
diagonal block per leg for a parallel robot, :class:`~redres.model.mode_blocks.ModeBlock`): the
sign of each block's determinant can only change through a type-I singularity of that block.
Where one block holds several legs coupled through a platform, each leg's point block adds its
own sign (:func:`~redres.model.mode_blocks.leg_point_blocks`), so the mode is checked per leg.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..exceptions import NotWithinLimits, PoseUnreachable, WorkingModeChanged
from ..validate import finite_array
from . import newton, turns
from .analysis import worst_loop
from .mode_blocks import ModeBlock

if TYPE_CHECKING:
    from .robot_model import RobotModel


class ModeSigns:
    """The signs of the mode blocks' determinants, one batched determinant per block size."""

    def __init__(self, blocks: list[ModeBlock]):
        self.count = len(blocks)
        self.groups = []
        for size in sorted({len(b.rows) for b in blocks}):
            members = np.array([i for i, b in enumerate(blocks) if len(b.rows) == size])
            self.groups.append((members, np.array([blocks[i].rows for i in members]),
                                np.array([blocks[i].columns for i in members])))

    def __call__(self, matrix: np.ndarray) -> np.ndarray:
        """Signs for inverse-kinematics Jacobians (N, rows, unknown), shape (N, blocks)."""
        signs = np.zeros((len(matrix), self.count), dtype=int)
        for members, rows, columns in self.groups:
            signs[:, members] = np.sign(np.linalg.det(matrix[:, rows[:, :, None], columns[:, None, :]]))
        return signs


def working_mode(robot: RobotModel, q: np.ndarray) -> tuple[int, ...]:
    """Sign of each mode block's determinant at one configuration ``q`` (nq,)."""
    data = robot.data
    matrix = data.equations.system(data.states(np.asarray(q, dtype=float)[None]))[1][:, :, robot.layout.unknown_v]
    return tuple(int(s) for s in robot.mode_signs(matrix)[0])


def check_inputs(robot: RobotModel, poses: np.ndarray, redundant: np.ndarray) -> None:
    """Poses (..., m) and redundant values (..., redundancy) of matching shapes, finite.

    Raises:
        InputError: Otherwise, naming the coordinates or joints expected.
    """
    m, nr = len(robot.task_coordinates), len(robot.redundant_names)
    finite_array(poses, f"pose ({m} values: {' '.join(robot.task_coordinates)})", poses.shape[:-1] + (m,))
    finite_array(redundant, f"redundant ({nr} values per pose: {' '.join(robot.redundant_names)})",
                 poses.shape[:-1] + (nr,))
    robot.equations.task.check_poses(poses)


LIMIT_TOLERANCE = 1e-9
"""[m, rad] How far past its limit a joint of an inverse-kinematics solution may be (numerical noise of
the solvers, e.g. a smoother's box constraints met to 1e-10); farther is an error."""


@dataclass(frozen=True)
class LimitedJoints:
    """The joints whose limits the inverse kinematics holds: every actuated joint, then the passive
    joints that the description gives position limits (one-degree-of-freedom revolute or prismatic
    joints; a side its ``<limit>`` leaves out is unbounded).

    Attributes:
        names: Joint names; ``kinds``: "actuated" or "passive" for each.
        q: Their configuration indices. lower, upper: Their limits [m or rad].
    """

    names: tuple[str, ...]
    kinds: tuple[str, ...]
    q: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    @staticmethod
    def of(robot: RobotModel) -> LimitedJoints:
        """The limited joints of ``robot`` (read once, at load)."""
        passive = []
        for name in robot.passive_names:
            spec, joint = robot.description.joints.get(name), robot.model.joints[robot.model.getJointId(name)]
            if (spec is not None and spec.type in ("revolute", "prismatic") and joint.nq == 1
                    and (spec.lower is not None or spec.upper is not None)):
                passive.append((name, joint.idx_q))
        names = tuple(robot.actuated_names) + tuple(name for name, _ in passive)
        q = np.concatenate([np.asarray(robot.actuated_q, dtype=int), np.array([i for _, i in passive], dtype=int)])
        return LimitedJoints(names, ("actuated",) * len(robot.actuated_names) + ("passive",) * len(passive), q,
                             robot.lower[q], robot.upper[q])


def nearest_turns(robot: RobotModel, q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``q`` (..., nq) with each angle coordinate moved by whole turns to lie nearest ``reference``'s
    (same shape or (nq,)) within the joint's limits (:func:`~redres.model.turns.nearest_turns`)."""
    return turns.nearest_turns(q, reference, robot.angle_q, robot.lower, robot.upper, LIMIT_TOLERANCE)


def within_limits(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Whether the limited joints (:class:`LimitedJoints`) of configurations (N, nq) are within their limits,
    shape (N,)."""
    limited = robot.limited_joints
    values = q[:, limited.q]
    return np.all((values >= limited.lower - LIMIT_TOLERANCE) & (values <= limited.upper + LIMIT_TOLERANCE), axis=1)


def check_limits(robot: RobotModel, q: np.ndarray, pose: np.ndarray) -> None:
    """Raise NotWithinLimits naming the first limited joint of configuration ``q`` (nq,) past its limits
    (the actuated joints first)."""
    limited = robot.limited_joints
    for name, kind, index, lower, upper in zip(limited.names, limited.kinds, limited.q, limited.lower, limited.upper):
        value = q[index]
        if not lower - LIMIT_TOLERANCE <= value <= upper + LIMIT_TOLERANCE:
            raise NotWithinLimits(
                f"pose {np.array2string(pose, precision=5)}: the inverse kinematics puts {kind} joint {name!r} "
                f"at {value:.6g}, {_beyond(value, lower, upper)} its limits [{lower:.6g}, {upper:.6g}]",
                joint=name, value=float(value),
                lower=float(lower), upper=float(upper))


def _beyond(value: float, lower: float, upper: float) -> str:
    """'0.0001 below' / '3.3e-07 above': by how much ``value`` is outside [lower, upper] (rounded
    values may print equal to the limit)."""
    return f"{lower - value:.2g} below" if value < lower else f"{value - upper:.2g} above"


def solve_batch(robot: RobotModel, poses: np.ndarray, redundant: np.ndarray, q_guess: np.ndarray,
                mode: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Inverse kinematics of N poses at once, without raising: (q (N, nq), reached (N,))."""
    q = np.array(q_guess, dtype=float)
    q[:, robot.redundant_q] = redundant
    q, converged, matrices, _ = newton.solve(robot.data, q, robot.layout.unknown_v, poses)
    reached = converged & np.all(robot.mode_signs(matrices) == np.asarray(mode), axis=1) & within_limits(robot, q)
    return q, reached


def solve_one(robot: RobotModel, pose: np.ndarray, redundant: np.ndarray, q_guess: np.ndarray | None,
              mode: tuple[int, ...] | None) -> np.ndarray:
    """See :meth:`RobotModel.inverse_kinematics`."""
    pose = finite_array(pose, "pose").reshape(-1)
    redundant = finite_array(redundant, "redundant").reshape(-1)
    check_inputs(robot, pose, redundant)
    q = (robot.q_home if q_guess is None else finite_array(q_guess, "q_guess", (robot.model.nq,))).copy()
    if mode is None:
        mode = robot.home_mode if q_guess is None else working_mode(robot, q)
    q[robot.redundant_q] = redundant
    solved, converged, matrices, _ = newton.solve(robot.data, q[None], robot.layout.unknown_v, pose[None])
    solved = nearest_turns(robot, solved, q)
    if not converged[0]:
        raise PoseUnreachable(f"pose {np.array2string(pose, precision=5)} is out of reach: "
                              f"{open_loop(robot, solved[0], pose)}", pose=pose)
    reached = tuple(int(s) for s in robot.mode_signs(matrices)[0])
    if reached != tuple(mode):
        changed = [f"the leg at cut {b.cut!r} (joints {', '.join(b.joints)})" if b.cut else
                   f"the chain of joints ({', '.join(b.joints)})"
                   for b, s, t in zip(robot.mode_blocks, reached, mode) if s != t]
        raise WorkingModeChanged(
            f"pose {np.array2string(pose, precision=5)}: the inverse kinematics left the working mode "
            f"in {'; '.join(changed)}; start nearer (q_guess) or pass mode=")
    check_limits(robot, solved[0], pose)
    return solved[0]


def solve_path(robot: RobotModel, poses: np.ndarray, redundant: np.ndarray, q_start: np.ndarray | None,
               mode: tuple[int, ...] | None, times: np.ndarray | None, q_guess: np.ndarray | None) -> np.ndarray:
    """See :meth:`RobotModel.inverse_kinematics_path`."""
    poses = finite_array(poses, "poses", (None, len(robot.task_coordinates)))
    redundant = finite_array(redundant, "redundant").reshape(len(poses), -1)
    check_inputs(robot, poses, redundant)
    mode = robot.home_mode if mode is None else tuple(mode)
    start = robot.q_home if q_start is None else np.asarray(q_start, dtype=float)
    guess = np.broadcast_to(start, (len(poses), len(start))) if q_guess is None else q_guess
    path, reached = solve_batch(robot, poses, redundant, guess, mode)
    for k in np.flatnonzero(~reached):
        previous = path[k - 1] if k else start
        try:
            path[k] = solve_one(robot, poses[k], redundant[k], previous, mode)
        except (PoseUnreachable, WorkingModeChanged, NotWithinLimits) as error:
            raise _at_step(error, int(k), times) from None
    # Each step was solved from its own guess: an angle may have come out whole turns away from
    # the step before. The path is the continuous one from the start, within the limits.
    angles = robot.angle_q
    path[:, angles] = np.unwrap(np.vstack([start[angles], path[:, angles]]), axis=0)[1:]
    outside = np.flatnonzero(~within_limits(robot, path))
    if outside.size:
        first = int(outside[0])
        try:
            check_limits(robot, path[first], poses[first])
        except NotWithinLimits as error:
            raise _at_step(error, first, times) from None
    return path


def _at_step(error: PoseUnreachable | WorkingModeChanged | NotWithinLimits, k: int,
             times: np.ndarray | None) -> PoseUnreachable | WorkingModeChanged | NotWithinLimits:
    """``error`` of step ``k`` of a path, its message led by the time (or the step)."""
    where = f"t = {times[k]:.4f} s" if times is not None else f"step {k}"
    if isinstance(error, NotWithinLimits):
        return NotWithinLimits(f"{where}: {error}", joint=error.joint, value=error.value, lower=error.lower,
                               upper=error.upper, time=None if times is None else float(times[k]))
    return type(error)(f"{where}: {error}")


def open_loop(robot: RobotModel, q: np.ndarray, pose: np.ndarray) -> str:
    """Minimise the closure error by damped least squares, the pose held; say which loop stays open.

    A robot without loops (a serial arm) can only miss the pose itself: then say by how much.
    """
    data, unknown_v = robot.data, robot.layout.unknown_v
    weights = np.ones(len(robot.rows) + len(robot.task_coordinates))
    if robot.loops:
        weights[len(robot.rows):] = 1e4  # hold the pose: the gap shows in the loops
    damping, step = 1e-3, np.zeros(robot.model.nv)

    def system(at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        residual, matrix = data.equations.system(data.states(at[None]), pose[None])
        return weights * residual[0], weights[:, None] * matrix[0][:, unknown_v]

    residual, matrix = system(q)
    for _ in range(300):  # Levenberg-Marquardt
        step[unknown_v] = np.linalg.solve(matrix.T @ matrix + damping * np.eye(matrix.shape[1]), -matrix.T @ residual)
        trial = data.tree.integrate(q[None], step[None])[0]
        trial_residual, trial_matrix = system(trial)
        if trial_residual @ trial_residual < residual @ residual:
            q, residual, matrix = trial, trial_residual, trial_matrix
            damping = max(damping / 3.0, 1e-12)
        else:
            damping *= 5.0
        if np.abs(step).max() < 1e-12:
            break
    if not robot.loops:
        return (f"the task frame stays {np.linalg.norm(residual):.4g} (m, rad) off the pose at best: "
                f"out of reach, or beyond a singularity of the arm{_held_joints_hint(robot, q, pose)}")
    return f"loop {worst_loop(data, q).replace('open by', 'stays open by at least')} m"


def _held_joints_hint(robot: RobotModel, q: np.ndarray, pose: np.ndarray) -> str:
    """Where a serial arm's joints but the redundant ones are singular and all its joints are not: a
    singularity of the joint parametrisation, not of the arm (empty otherwise)."""
    if not robot.redundant_names:
        return ""
    matrix = robot.data.equations.system(robot.data.states(q[None]), pose[None])[1][0]

    def inverse_condition(columns: np.ndarray) -> float:
        values = np.linalg.svd(matrix[:, columns], compute_uv=False)
        return float(values[-1] / values[0]) if values[0] > 0 else 0.0

    held, whole = inverse_condition(robot.layout.unknown_v), inverse_condition(robot.actuated_v)
    if held < 1e-6 <= 1e-3 * whole:
        return (f"; here the joints but {', '.join(robot.redundant_names)} are singular (1/cond {held:.2g}) and "
                f"the whole arm is not ({whole:.2g}): a singularity of the joint parametrisation, which "
                "parametrisation = \"null_space\" (--parametrisation null_space) does not have")
    return ""


def forward(robot: RobotModel, actuated, q_guess: np.ndarray | None) -> np.ndarray:
    """See :meth:`RobotModel.forward_kinematics`."""
    actuated = finite_array(np.ravel(actuated), f"actuated ({len(robot.actuated_names)} values)",
                            (len(robot.actuated_names),))
    q = (robot.q_home if q_guess is None else finite_array(q_guess, "q_guess", (robot.model.nq,))).copy()
    q[robot.actuated_q] = actuated
    return nearest_turns(robot, newton.close(robot.data, q, robot.layout.passive_v)[0], q)
