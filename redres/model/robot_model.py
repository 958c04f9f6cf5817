r"""The closed-chain robot model: a Pinocchio tree, its loop cuts and its actuators.

:class:`RobotModel` is the public face of the model package; its work is done in modules of one
job each:

* :mod:`~redres.model.analysis`: the analysis at load time (joints, task, home, independent loop
  rows, idle freedoms, mobility), run once, and :mod:`~redres.model.mode_blocks`: the working
  mode's blocks;
* :mod:`~redres.model.equations`: the closure equations (kept loop rows and task rows);
* :mod:`~redres.model.newton`: Newton on them, compiled where it can be;
* :mod:`~redres.model.inverse_kinematics`: inverse and forward kinematics, paths, working mode;
* :mod:`~redres.model.differential`: A, B, J, tangent maps, J's derivatives in the redundant joints;
* :mod:`~redres.model.kinematics_data`: the per-call data (frames evaluated, last answers reused).

As with Pinocchio's Model and Data, the model (this object's attributes, its equations and index
sets) is built once at load and never changes; what changes with use is in :attr:`RobotModel.data`.

Every method takes one configuration ``q`` of shape (nq,) or N of them, shape (N, nq), and answers
with the same leading shape: a whole trajectory is evaluated at once, in numpy
(:mod:`redres.model.tree_kinematics`), with no Python loop over its steps.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from ..exceptions import ConfigError
from . import analysis, differential, inverse_kinematics, mode_blocks, turns
from .analysis import IdleFreedom, Mobility
from .description import RobotDescription
from .differential import RedundancyDerivatives, batch
from .equations import ClosureEquations
from .inverse_kinematics import ModeSigns
from .kinematics_data import KinematicsData
from .mode_blocks import ModeBlock

__all__ = ["IdleFreedom", "Mobility", "ModeBlock", "RedundancyDerivatives", "RobotModel"]


class RobotModel:
    """A closed-chain robot built from a :class:`RobotDescription`.

    Attributes:
        name: Robot name; ``variant``: the xacro ``variant`` argument, if any.
        model: Pinocchio model (the cut tree, with cut frames added).
        loops: Loop constraints, with the independent rows each keeps. ``rows``: the independent
            constraint rows kept (indices into all rows of all cuts); ``structural_rank``: their number.
        joint_names, actuated_names, redundant_names, passive_names, locked_names: joint sets
            (``joints``: all of them, with their indices).
        actuated_v, actuated_q, redundant_v, redundant_q: their velocity and configuration indices.
        reductions: gear ratios of the actuators; actuated_units: "m" or "rad" by actuator name.
        lower, upper, velocity_limit: the tree's limits.
        task_frame, task_coordinates: the end-effector task (``task``: with its Jacobian rows).
        mobility: See :class:`Mobility`. ``q_home``: assembled home configuration.
        idle_freedoms: The motions left free with the actuators locked and the task held, and the
            coordinate each holds (:class:`~redres.model.analysis.IdleFreedom`).
        mode_blocks: See :class:`ModeBlock`. ``home_mode``: their signs at home.
        limited_joints: The joints whose limits the inverse kinematics holds: the actuated ones and
            the passive ones with position limits in the description
            (:class:`~redres.model.inverse_kinematics.LimitedJoints`).
        angle_q: Configuration indices that are angles (a turn is the same placement): the
            inverse and forward kinematics return the turn nearest their guess, and paths continuous.
        equations: The closure equations; ``layout``: the kinematics' velocity index sets.
        data: The per-call data (:class:`~redres.model.kinematics_data.KinematicsData`).

    Raises:
        DescriptionError: (or a subclass) for every inconsistency of the description.
    """

    def __init__(self, description: RobotDescription):
        self.description = description
        self.name = description.name
        self.variant = description.args.get("variant")
        source = str(description.source) if description.source else "<string>"
        self.model, loops = analysis.build_tree(description, source)
        self.joints = analysis.resolve_joints(self.model, description, source)
        self.joint_names = self.joints.names
        self.actuated_names, self.redundant_names = self.joints.actuated_names, self.joints.redundant_names
        self.passive_names, self.locked_names = self.joints.passive_names, self.joints.locked_names
        self.actuated_v, self.actuated_q = self.joints.actuated_v, self.joints.actuated_q
        self.redundant_v, self.redundant_q = self.joints.redundant_v, self.joints.redundant_q
        self.reductions, self.actuated_units = self.joints.reductions, self.joints.actuated_units
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        self.velocity_limit = self.model.velocityLimit.copy()
        self.task = analysis.resolve_task(self.model, description, source)
        self.task_frame, self.task_coordinates, self.task_frame_id = (self.task.frame, self.task.coordinates,
                                                                       self.task.frame_id)
        every_row = ClosureEquations(self.model.nv, tuple(loops), self.task.measure)
        self.data = KinematicsData(self.model, self.task.frame_id, every_row, source)
        self.q_home = analysis.assemble_home(self.data, self.joints, description, source)
        samples = analysis.sample_configurations(self.data, self.q_home)
        self.rows = analysis.select_rows(self.data, samples, source)
        self.structural_rank = len(self.rows)
        measure = self.task.measure
        if measure.turns_about_z_only(self.data.states(np.array(samples)).rotations[:, 0]):
            measure = replace(measure, planar_motion=True)
        self.equations = every_row.keeping(self.rows, measure)
        self.loops = list(self.equations.loops)
        self.data.use(self.equations)
        self.idle_freedoms = analysis.find_idle_freedoms(self.data, self.joints, self.q_home, source)
        self.mobility = analysis.check_mobility(self.data, self.joints, self.task, samples, self.idle_freedoms,
                                                source)
        self.layout = analysis.velocity_layout(self.data, self.joints, self.idle_freedoms, samples)
        self.task_joint_names = self.layout.task_joint_names
        self.mode_blocks = mode_blocks.find_mode_blocks(self.data, self.joints, self.layout, samples)
        self.mode_signs = ModeSigns(self.mode_blocks)
        self.home_mode = self.working_mode(self.q_home)
        self.limited_joints = inverse_kinematics.LimitedJoints.of(self)
        self.angle_q = turns.angle_coordinates(self.model)

    # ------------------------------------------------------------ configurations and frames

    def integrate(self, q: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """q (+) velocity for configurations (N, nq) and tangents (N, nv)."""
        return self.data.tree.integrate(q, velocity)

    def difference(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        """The tangents (N, nv) that :meth:`integrate` takes configurations ``q`` to ``target`` (N, nq) with."""
        return self.data.tree.difference(q, target)

    def loop_residual(self, q: np.ndarray) -> np.ndarray:
        """All loop-closure rows at ``q`` (translation [m], rotation [rad]), shape (..., sum of sizes)."""
        configurations, single = batch(q)
        residual = self.equations.loop_residual(self.data.states(configurations), full=True)
        return residual[0] if single else residual

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Independent loop-constraint rows' Jacobian at ``q``, shape (..., structural rank, nv)."""
        configurations, single = batch(q)
        jacobian = self.equations.loop_terms(self.data.states(configurations))[1]
        return jacobian[0] if single else jacobian

    def pose(self, q: np.ndarray) -> np.ndarray:
        """Task coordinates of the end-effector at ``q`` (SI: m, rad), shape (..., m)."""
        configurations, single = batch(q)
        values = self.equations.task_terms(self.data.states(configurations))[0]
        return values[0] if single else values

    def check_task_coordinates(self, coordinates: Sequence[str], task: str, poses: np.ndarray | None = None,
                               times: np.ndarray | None = None) -> None:
        """Check that a task's coordinates are this robot's task coordinates, in their order, and
        that its ``poses`` (N, m), if given, are orientations (rotation vectors below pi).

        Args:
            coordinates: The task's coordinate names. task: The task's name, for the message.
            poses, times: Its poses and their times [s] (N,), for the message.

        Raises:
            ConfigError: They differ (naming both), or a pose is not an orientation (naming it).
        """
        if tuple(coordinates) != tuple(self.task_coordinates):
            raise ConfigError(f"task {task!r} has coordinates {list(coordinates)} but robot "
                              f"{self.name!r} has {self.task_coordinates}")
        found = None if poses is None else self.equations.task.unrepresentable(poses)
        if found:
            where = f"pose {found[0]}" if times is None else f"t = {times[found[0]]:.4f} s"
            raise ConfigError(f"task {task!r}: {where}: {found[1]}")

    def actuated(self, q: np.ndarray) -> np.ndarray:
        """Actuated joint values at ``q`` in ``actuated_names`` order [m or rad], shape (..., actuators)."""
        return np.asarray(q, dtype=float)[..., self.actuated_q]

    def redundant(self, q: np.ndarray) -> np.ndarray:
        """Redundant joint values at ``q`` in ``redundant_names`` order [m or rad], shape (..., redundancy)."""
        return np.asarray(q, dtype=float)[..., self.redundant_q]

    def track_frames(self, frames: list[str]) -> None:
        """Evaluate ``frames`` with the kinematics from now on (for :meth:`frame_positions`).

        Raises:
            FrameNotFound: If a frame does not exist.
        """
        self.data.track_frames(frames)

    def frame_positions(self, q: np.ndarray, frames: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """World positions [m] of ``frames`` at ``q`` and their Jacobians.

        Returns:
            Positions (..., F, 3) and Jacobians (..., F, 3, nv).

        Raises:
            FrameNotFound: If a frame does not exist.
        """
        configurations, single = batch(q)
        positions, jacobians = self.data.frame_positions(configurations, frames)
        return (positions[0], jacobians[0]) if single else (positions, jacobians)

    # ------------------------------------------------------------ inverse and forward kinematics

    def working_mode(self, q: np.ndarray) -> tuple[int, ...]:
        """Sign of each mode block's determinant at one configuration ``q`` (see :class:`ModeBlock`)."""
        return inverse_kinematics.working_mode(self, q)

    def solve_inverse_kinematics(self, poses: np.ndarray, redundant: np.ndarray, q_guess: np.ndarray,
                                 mode: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Inverse kinematics of N poses at once, without raising: (q (N, nq), reached (N,)).

        ``reached[k]`` is False where Newton from ``q_guess[k]`` did not close the loops,
        ended in another working mode than ``mode``, or put a limited joint outside its limits
        (the actuated joints and the passive ones with limits, :attr:`limited_joints`).
        """
        return inverse_kinematics.solve_batch(self, poses, redundant, q_guess, mode)

    def inverse_kinematics(self, pose, redundant=(), q_guess: np.ndarray | None = None,
                           mode: tuple[int, ...] | None = None) -> np.ndarray:
        """Configuration that puts the task frame at ``pose`` with the redundant joints at ``redundant``.

        Newton from ``q_guess`` (default: the home configuration) on the loop and task rows.

        Args:
            pose: Task coordinates (SI), shape (m,).
            redundant: Redundant joint values [m or rad], shape (redundancy,).
            q_guess: Warm start, shape (nq,).
            mode: Working mode to keep; default the mode of ``q_guess`` (home: ``home_mode``).

        Returns:
            The configuration q, shape (nq,), loops closed to 1e-12, its actuated joints and the
            passive joints with limits (:attr:`limited_joints`) within their limits (to
            :data:`~redres.model.inverse_kinematics.LIMIT_TOLERANCE`).

        Raises:
            InputError: Wrong shapes, NaN or inf, or a rotation vector of pi or more.
            PoseUnreachable: No closed configuration; names the loop that stays open and by how much.
            WorkingModeChanged: Newton converged in another working mode.
            NotWithinLimits: The solution puts an actuated or a limited passive joint outside its
                limits (names it).
        """
        return inverse_kinematics.solve_one(self, pose, redundant, q_guess, mode)

    def inverse_kinematics_path(self, poses: np.ndarray, redundant: np.ndarray, q_start: np.ndarray | None = None,
                                mode: tuple[int, ...] | None = None, times: np.ndarray | None = None,
                                q_guess: np.ndarray | None = None) -> np.ndarray:
        """Inverse kinematics along a path, keeping one working mode.

        All steps are solved at once, each from ``q_guess`` (a nearby configuration per
        step, e.g. a plan's reference) or else from ``q_start`` (default: home). The steps
        that this does not bring to the working mode are then solved in order, each from
        the step before it.

        Args:
            poses: Task poses, shape (n+1, m). redundant: Redundant values, shape (n+1, Nr).
            q_start: Warm start of every step when ``q_guess`` is not given, shape (nq,).
            mode: Working mode to keep (default: the home mode).
            times: Times [s] for error messages, shape (n+1,).
            q_guess: Warm starts of every step, shape (n+1, nq).

        Returns:
            Configurations, shape (n+1, nq).

        Raises:
            PoseUnreachable, WorkingModeChanged, NotWithinLimits: naming the time (or step) where
                it happens (and the joint).
        """
        return inverse_kinematics.solve_path(self, poses, redundant, q_start, mode, times, q_guess)

    def forward_kinematics(self, actuated, q_guess: np.ndarray | None = None) -> np.ndarray:
        """Closed configuration with the actuated joints at ``actuated``.

        Args:
            actuated: Actuated joint values in ``actuated_names`` order [m or rad].
            q_guess: Warm start (default: home), shape (nq,).

        Raises:
            InputError: Wrong shape, NaN or inf. ClosureNotSatisfied: Newton did not converge.
        """
        return inverse_kinematics.forward(self, actuated, q_guess)

    # ------------------------------------------------------------ differential maps

    def velocity_maps(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""Tangent maps of the inverse kinematics at closed configurations ``q``.

        Returns:
            ``(dq_dpose, dq_dredundant)``: velocities :math:`\dot q` per unit task
            velocity, shape (..., nv, m), and per unit redundant velocity, (..., nv, redundancy).

        Raises:
            numpy.linalg.LinAlgError: At a type-I singularity.
        """
        return differential.velocity_maps(self, q)

    def singularity_matrices(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The matrices A (..., m, m) and B (..., m, actuators) with A dX/dt = B dTheta/dt at ``q``.

        Type-II (parallel) singularity: A loses rank; type-I (serial): B loses rank.
        """
        return differential.singularity_matrices(self, q)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Closed-chain Jacobian J = A^-1 B, dX/dt = J dTheta/dt, shape (..., m, actuators)."""
        a_matrix, b_matrix = self.singularity_matrices(q)
        return np.linalg.solve(a_matrix, b_matrix)

    def singularity_indicators(self, q: np.ndarray) -> dict[str, np.ndarray | float]:
        """Inverse condition numbers (0 at a singularity) and det A at ``q``.

        Returns:
            ``{"type2": 1/cond(A), "type1": 1/cond(B), "det_a": det(A), "sigma_j": ...}``
            where ``sigma_j`` is the smallest singular value of J; floats for one
            configuration, arrays (N,) for N.
        """
        return differential.singularity_indicators(self, q)

    def redundancy_derivatives(self, q: np.ndarray, curvatures: bool | int = False) -> RedundancyDerivatives:
        r"""J and its derivatives with respect to the redundant joints at fixed pose.

        From the inverse kinematics' maps :math:`\Phi = dq/d(X, \zeta)`: with
        :math:`P = \partial\theta/\partial X` and :math:`Q = \partial\theta/\partial\zeta`
        (theta: the other actuators), :math:`J = [P^{-1}, -P^{-1} Q]` in actuator order, the
        same J as :math:`A^{-1}B`. Along :math:`v_j = \partial q/\partial\zeta_j`, with
        :math:`dC` the derivative of C = [K; T] (the Jacobians' time variations along
        :math:`v_j`), :math:`d\Phi = -S^{-1} dC\,\Phi` on the unknown rows, so
        :math:`dJ_\theta = -J_\theta\, dP\, J_\theta` and
        :math:`dJ_\zeta = -(dJ_\theta Q + J_\theta\, dQ)`; the redundant columns of
        :math:`d\Phi` are the second derivatives of q in zeta.

        Args:
            q: Closed configurations, shape (..., nq).
            curvatures: Also compute W: True for every configuration, an int k for the first k
                of the batch (W then has k rows).

        Returns:
            See :class:`~redres.model.differential.RedundancyDerivatives`.

        Raises:
            numpy.linalg.LinAlgError: At a singularity (the forward or inverse kinematics
                is singular there).
        """
        return differential.redundancy_derivatives(self, q, curvatures)

    def __repr__(self) -> str:
        variant = f" variant={self.variant}" if self.variant else ""
        return (f"RobotModel({self.name}{variant}: nv={self.model.nv}, loops={len(self.loops)}, "
                f"actuated={self.actuated_names}, redundant={self.redundant_names})")
