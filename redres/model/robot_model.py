r"""The closed-chain robot model: a Pinocchio tree, its loop cuts and its actuators.

At load time the model finds, at a few random assembled configurations, the
structural rank of the loop constraints (planar robots have rows that vanish
identically), keeps an independent row set, and checks the mobility against the
actuators and the task. Everything after that is generic closed-chain kinematics:

* inverse kinematics :math:`q(X, \zeta)` by Newton on the loop rows and the task rows,
  with the redundant joints fixed, keeping the working mode;
* forward kinematics :math:`q(\Theta)` by Newton on the loop rows, actuators fixed;
* the singularity matrices of DESIGN.md: with the constraint Jacobian split into
  end-effector, actuated and passive columns and :math:`N` an orthonormal basis of the
  left null space of the passive block, :math:`A = N^T K_x`, :math:`B = -N^T K_a` and
  :math:`J = A^{-1} B` (so that :math:`A \dot X = B \dot\Theta`).

The working mode is read off the block-triangular form of the inverse-kinematics
Jacobian (one diagonal block per leg for a parallel robot): the sign of each block's
determinant can only change through a type-I singularity of that block.

Every method takes one configuration ``q`` of shape (nq,) or N of them, shape (N, nq),
and answers with the same leading shape: a whole trajectory is evaluated at once, in
numpy (:mod:`redres.model.tree_kinematics`), with no Python loop over its steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin
import scipy.linalg
import scipy.sparse
from scipy.sparse.csgraph import connected_components, maximum_bipartite_matching

from ..exceptions import (ClosureNotSatisfied, DescriptionError, FrameNotFound, JointNotFound, MobilityMismatch,
                          PoseUnreachable, WorkingModeChanged)
from . import closure_kernels, map_kernels
from .closure import LoopConstraint
from .description import RobotDescription
from .tree_kinematics import FrameStates, TreeKinematics

TASK_COORDINATES = {"x": 0, "y": 1, "z": 2, "rz": 5}
"""Supported task coordinates: world position components and the planar angle about z."""

_RANK_SAMPLES = 4
_NEWTON_TOLERANCE = 1e-12  # [m, rad] residual max-norm of a converged inverse kinematics
_NEWTON_ITERATIONS = 30  # evaluations per configuration at most
_ACCEPT_STEP = 1e-6  # [m, rad] a Newton step this small converges without a new evaluation
_LARGEST_STEP = 10.0  # [m, rad] a Newton step this large fails (Newton left its basin)


@dataclass(frozen=True)
class Mobility:
    """Degrees of freedom of a closed-chain mechanism.

    Attributes:
        mechanism: DOF of the closed chain (nv minus the structural rank of the loops).
        end_effector: DOF of the task frame on the closed chain.
        actuators: Number of actuated joints.
        redundancy: Degree of kinematic redundancy (actuators - end_effector).
    """

    mechanism: int
    end_effector: int
    actuators: int
    redundancy: int


@dataclass(frozen=True)
class ModeBlock:
    """A diagonal block of the inverse-kinematics Jacobian's block-triangular form.

    Attributes:
        rows: Row indices in the stacked (loop rows, task rows) system.
        columns: Column indices among the inverse kinematics' unknown velocities.
        joints: Names of the joints of ``columns``.
    """

    rows: np.ndarray
    columns: np.ndarray
    joints: tuple[str, ...]


def _oriented_left_null_space(matrix: np.ndarray) -> np.ndarray:
    """Orthonormal bases N (N, r, r - p) of the left null spaces of full-column-rank matrices (N, r, p).

    The last r - p columns of a complete QR factor (Householder: orthogonal to the columns
    whatever the rank). Oriented so that det([matrix | N]) > 0: any two such bases differ
    by a rotation, so det(N^T K_x) does not depend on the factorisation's choices and
    changes sign only where it passes through zero.
    """
    null = np.linalg.qr(matrix, mode="complete")[0][:, :, matrix.shape[2]:].copy()
    if null.shape[2]:
        flip = np.linalg.det(np.concatenate([matrix, null], axis=2)) < 0
        null[flip, :, 0] *= -1.0
    return null


def _batch(q) -> tuple[np.ndarray, bool]:
    """Configurations as an (N, nq) array, and whether one configuration (nq,) was given."""
    q = np.asarray(q, dtype=float)
    return (q[None], True) if q.ndim == 1 else (q, False)


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angle wrapped to [-pi, pi) [rad]."""
    return (angle + np.pi) % (2 * np.pi) - np.pi


class RobotModel:
    """A closed-chain robot built from a :class:`RobotDescription`.

    Attributes:
        name: Robot name; ``variant``: the xacro ``variant`` argument, if any.
        model: Pinocchio model (the cut tree, with cut frames added).
        loops: Loop constraints. ``rows``: independent constraint rows kept.
        actuated_names, redundant_names, passive_names, locked_names: joint sets.
        task_frame, task_coordinates: the end-effector task.
        mobility: See :class:`Mobility`. ``q_home``: assembled home configuration.
        mode_blocks: See :class:`ModeBlock`. ``home_mode``: their signs at home.

    Raises:
        DescriptionError: (or a subclass) for every inconsistency of the description.
    """

    def __init__(self, description: RobotDescription):
        self.description = description
        self.name = description.name
        self.variant = description.args.get("variant")
        source = str(description.source) if description.source else "<string>"
        self._source = source
        try:
            self.model = pin.buildModelFromXML(description.urdf)
        except (RuntimeError, ValueError) as error:
            raise DescriptionError(f"Pinocchio could not build the tree: {error}", file=source) from None
        self.loops = [LoopConstraint(spec, self.model, (1 + 2 * i, 2 + 2 * i))
                      for i, spec in enumerate(description.loops)]
        self._fast = False
        self._cache: FrameStates | None = None  # the configurations evaluated last
        self._maps: tuple | None = None  # velocity maps at the states evaluated last
        self.joint_names = list(self.model.names)[1:]
        self._resolve_joints(description)
        self._resolve_task(description)
        self._frames = [self.task_frame_id] + [f for loop in self.loops for f in (loop.child_frame, loop.parent_frame)]
        self._slots = {frame: slot for slot, frame in reversed(list(enumerate(self._frames)))}  # frame id -> slot
        self._tracked: set[int] = set()  # slots whose positions' Jacobians frame_positions reads
        self._tracked_slots: dict[tuple[str, ...], np.ndarray] = {}  # frame_positions' slots per frame list
        self._build_tree(select=False)
        self.q_home = self._assemble_home(description)
        samples = self._sample_configurations()
        self._select_rows(samples)
        self._check_mobility(samples)
        self._find_mode_blocks(samples)
        self.home_mode = self.working_mode(self.q_home)

    # ----------------------------------------------------------------- loading

    def _joint(self, name: str, element: str, actuated: bool = True) -> int:
        """The id of joint ``name``: a 1-DOF revolute or prismatic joint if ``actuated``, else any
        joint of one velocity (a 'continuous' one too)."""
        if not self.model.existJointName(name):
            raise JointNotFound(
                f"joint {name!r} does not exist; joints are: {', '.join(self.joint_names)}",
                file=self._source, element=element)
        joint_id = self.model.getJointId(name)
        joint = self.model.joints[joint_id]
        if not actuated:
            if joint.nv != 1:
                raise DescriptionError(f"joint {name!r} has {joint.nv} velocities; a home value is given for a "
                                       "joint of one (revolute, prismatic or continuous)", file=self._source,
                                       element=element)
            return joint_id
        if joint.nq != 1 or joint.nv != 1:
            raise DescriptionError(
                f"joint {name!r} has nq={joint.nq}, nv={joint.nv}; actuated and redundant joints must be "
                "1-DOF revolute or prismatic with limits (not 'continuous')", file=self._source, element=element)
        return joint_id

    def _resolve_joints(self, description: RobotDescription) -> None:
        if not description.actuators:
            raise DescriptionError("no actuators declared: add <transmission> elements (or name_mot)",
                                   file=self._source)
        ids = [self._joint(a.joint, f"<transmission> of joint {a.joint!r}") for a in description.actuators]
        self.actuated_names = [a.joint for a in description.actuators]
        if len(set(self.actuated_names)) != len(self.actuated_names):
            raise DescriptionError(f"a joint is actuated twice in {self.actuated_names}", file=self._source)
        self.actuated_v = np.array([self.model.joints[i].idx_v for i in ids])
        self.actuated_q = np.array([self.model.joints[i].idx_q for i in ids])
        self.reductions = np.array([a.reduction for a in description.actuators])
        redundant = description.redundant or []
        for name in redundant:
            if name not in self.actuated_names:
                raise JointNotFound(f"redundant joint {name!r} is not an actuated joint "
                                    f"({', '.join(self.actuated_names)})", file=self._source,
                                    element="<redres><redundant>")
        self.redundant_names = list(redundant)
        self.redundant_v = np.array([self.actuated_v[self.actuated_names.index(n)] for n in redundant], dtype=int)
        self.redundant_q = np.array([self.actuated_q[self.actuated_names.index(n)] for n in redundant], dtype=int)
        self.locked_names = list(description.locked)
        self.passive_names = [n for n in self.joint_names if n not in self.actuated_names]
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        self.velocity_limit = self.model.velocityLimit.copy()

    def _resolve_task(self, description: RobotDescription) -> None:
        self.task_frame = description.task_frame
        self.task_coordinates = list(description.task_coordinates)
        if self.task_frame is None:
            raise DescriptionError("no end-effector task declared: add <redres><task frame=... "
                                   "coordinates='x y rz'/></redres> (or task_frame in robot.yaml)",
                                   file=self._source)
        if not self.model.existFrame(self.task_frame):
            raise DescriptionError(f"task frame {self.task_frame!r} does not exist", file=self._source,
                                   element="<redres><task>")
        unknown = [c for c in self.task_coordinates if c not in TASK_COORDINATES]
        if unknown or not self.task_coordinates or len(set(self.task_coordinates)) != len(self.task_coordinates):
            raise DescriptionError(
                f"task coordinates {self.task_coordinates} must be distinct names among "
                f"{', '.join(TASK_COORDINATES)}", file=self._source, element="<redres><task>")
        self.task_frame_id = self.model.getFrameId(self.task_frame)
        self._task_rows = np.array([TASK_COORDINATES[c] for c in self.task_coordinates])
        self._angular = np.array([c == "rz" for c in self.task_coordinates])

    def _assemble_home(self, description: RobotDescription) -> np.ndarray:
        displacement = np.zeros(self.model.nv)  # from the neutral configuration, along each joint's velocity
        for name, value in description.home.items():
            displacement[self.model.joints[self._joint(name, "<redres><home>", actuated=False)].idx_v] = value
        q = pin.integrate(self.model, pin.neutral(self.model), displacement)
        try:
            return self._close(q, np.setdiff1d(np.arange(self.model.nv), self.actuated_v))[0]
        except ClosureNotSatisfied as error:
            raise DescriptionError(
                f"the loops cannot be closed near the home configuration (residual {error.residual:.3g} "
                f"after Newton with the actuators at their home values; worst loop {self._worst_loop(q)}): "
                "check the <constraint> origins and the <redres><home> values", file=self._source) from None

    def _worst_loop(self, q: np.ndarray) -> str:
        states = self._states(q[None])
        norms = [np.linalg.norm(loop.residual(states.positions, states.rotations, full=True)) for loop in self.loops]
        worst = int(np.argmax(norms))
        return f"{self.loops[worst].name!r} open by {norms[worst]:.4g}"

    def _sample_configurations(self) -> list[np.ndarray]:
        generator = np.random.default_rng(0)
        samples = [self.q_home]
        for _ in range(50):
            if len(samples) == _RANK_SAMPLES:
                break
            q = pin.integrate(self.model, self.q_home, 0.05 * generator.standard_normal(self.model.nv))
            try:
                samples.append(self._close(q, np.arange(self.model.nv))[0])
            except ClosureNotSatisfied:
                continue
        return samples

    def _select_rows(self, samples: list[np.ndarray]) -> None:
        full = list(self._loop_terms(self._states(np.array(samples)), full=True)[1])
        ranks = [self._rank(k) for k in full]
        self.structural_rank = max(ranks)
        if self.structural_rank == 0:
            self.rows = np.zeros(0, dtype=int)
        else:
            pivots = scipy.linalg.qr(full[int(np.argmax(ranks))].T, pivoting=True, mode="r")[1]
            self.rows = np.sort(pivots[: self.structural_rank])
        for k in full:
            if self._rank(k[self.rows]) < self.structural_rank:
                raise DescriptionError("could not find loop rows independent at every sampled configuration",
                                       file=self._source)
        start = 0
        child, parent, component = [], [], []
        for index, loop in enumerate(self.loops):
            local = self.rows[(self.rows >= start) & (self.rows < start + loop.size)] - start
            loop.keep(local)
            start += loop.size
            child += [1 + 2 * index] * len(local)
            parent += [2 + 2 * index] * len(local)
            component += list(local)
        # Fast path: when every kept row is a translation row, the loop rows are differences of
        # rows of two cut frames' positions and Jacobians (built by closure_kernels.systems).
        self._fast = bool(np.all(np.asarray(component, dtype=int) < 3))
        self._gather = (np.array(child, dtype=int), np.array(parent, dtype=int), np.array(component, dtype=int))
        self._variation_rows = (np.array(child + parent + [0] * len(self._task_rows), dtype=int),
                                np.concatenate([self._gather[2], self._gather[2], self._task_rows]).astype(int))
        """(frame slots, components) of the Jacobian rows whose variations the fast path needs:
        the kept loop rows at the child, then at the parent frames, then the task rows."""
        self._build_tree(select=True)

    def _build_tree(self, select: bool) -> None:
        """The batched kinematics of the task, cut and tracked frames; with ``select``, only the
        Jacobian rows that the kept loop rows, the task rows and the tracked frames need."""
        wanted = None
        if select:
            wanted = np.zeros((len(self._frames), 6), dtype=bool)
            wanted[0, self._task_rows] = True
            cut_frames = 1 + 2 * len(self.loops)
            if self._fast:
                child, parent, component = self._gather
                wanted[child, component] = wanted[parent, component] = True
            else:
                wanted[1:cut_frames] = True
            wanted[sorted(self._tracked), :3] = True
        self._tree = TreeKinematics(self.model, self._frames, wanted)
        self._rows_selected = select
        self._cache = self._maps = None

    @staticmethod
    def _rank(matrix: np.ndarray) -> int:
        if matrix.size == 0:
            return 0
        singular = np.linalg.svd(matrix, compute_uv=False)
        return int(np.sum(singular > 1e-9 * max(1.0, singular[0])))

    def _check_mobility(self, samples: list[np.ndarray]) -> None:
        nv, na, m = self.model.nv, len(self.actuated_names), len(self.task_coordinates)
        dof = nv - self.structural_rank
        if dof != na:
            raise MobilityMismatch(
                f"the closed chain has {dof} DOF (nv={nv}, loop rank={self.structural_rank}) but {na} "
                f"actuators ({', '.join(self.actuated_names)}): actuate exactly {dof} joints", file=self._source)
        q = samples[0]
        states = self._states(q[None])
        loops = self._loop_terms(states)[1][0]
        actuated = np.eye(nv)[self.actuated_v]
        if self._rank(np.vstack([loops, actuated])) < nv:
            raise MobilityMismatch(
                f"the actuators {', '.join(self.actuated_names)} do not determine the configuration "
                "(some passive motion is free when they are locked)", file=self._source)
        null = scipy.linalg.null_space(loops)
        end_effector = self._rank(self._task_terms(states)[1][0] @ null)
        if end_effector != m:
            raise MobilityMismatch(
                f"the task {' '.join(self.task_coordinates)} of frame {self.task_frame!r} has {m} "
                f"coordinates but the closed chain moves that frame in {end_effector} directions",
                file=self._source, element="<redres><task>")
        redundancy = na - m
        if len(self.redundant_names) != redundancy:
            raise MobilityMismatch(
                f"the degree of redundancy is {redundancy} ({na} actuators, {m} task coordinates) but "
                f"{len(self.redundant_names)} redundant joints are declared: list {redundancy} actuated "
                "joints in <redres><redundant joints=...>", file=self._source)
        self.mobility = Mobility(mechanism=dof, end_effector=end_effector, actuators=na, redundancy=redundancy)
        self._unknown_v = np.setdiff1d(np.arange(nv), self.redundant_v)
        self._passive_v = np.setdiff1d(np.arange(nv), self.actuated_v)
        self._resolve_task_joints()
        for q in samples:
            system = self._system(self._states(q[None]))[1][0][:, self._unknown_v]
            if self._rank(system) < len(self._unknown_v):
                raise MobilityMismatch(
                    f"the redundant joints {', '.join(self.redundant_names)} with the task do not determine "
                    "the configuration: choose other redundant joints", file=self._source)

    def _resolve_task_joints(self) -> None:
        """Detect task coordinates that are tree joints (a planar platform on x, y, alpha joints)."""
        task = self._task_terms(self._states(self.q_home[None]))[1][0]
        columns = np.abs(task).argmax(axis=1)
        selector = np.zeros_like(task)
        selector[np.arange(len(columns)), columns] = np.sign(task[np.arange(len(columns)), columns])
        direct = (np.allclose(task, selector, atol=1e-12) and len(set(columns)) == len(columns)
                  and not np.isin(columns, self.actuated_v).any())
        self._task_columns = columns if direct else None
        self._task_signs = selector[np.arange(len(columns)), columns] if direct else None
        self.task_joint_names = [self.joint_names[c] for c in columns] if direct else []
        self._elimination_v = np.setdiff1d(self._passive_v, columns) if direct else self._passive_v

    def _find_mode_blocks(self, samples: list[np.ndarray]) -> None:
        pattern = np.zeros((len(self.rows) + len(self.task_coordinates), len(self._unknown_v)), dtype=bool)
        for q in samples:
            pattern |= np.abs(self._system(self._states(q[None]))[1][0][:, self._unknown_v]) > 1e-9
        matching = maximum_bipartite_matching(scipy.sparse.csr_matrix(pattern), perm_type="column")
        # matching[row] = column; edges column -> columns that the row matched to it touches
        row_of = np.empty(len(matching), dtype=int)
        row_of[matching] = np.arange(len(matching))
        graph = pattern[row_of].astype(int)
        count, labels = connected_components(scipy.sparse.csr_matrix(graph), directed=True, connection="strong")
        blocks = []
        for label in range(count):
            columns = np.flatnonzero(labels == label)
            rows = row_of[columns]
            if self._task_columns is not None and np.isin(self._unknown_v[columns], self._task_columns).all():
                continue  # task coordinates that are tree joints: a constant block, never singular
            names = tuple(self.joint_names[self._unknown_v[c]] for c in columns)
            blocks.append(ModeBlock(rows=rows, columns=columns, joints=names))
        self.mode_blocks = blocks

    # ----------------------------------------------------------- kinematics core

    def _states(self, q: np.ndarray) -> FrameStates:
        """Frame placements and Jacobians at configurations (N, nq); the last call's answer is reused."""
        if self._cache is not None and self._cache.q.shape == q.shape and np.array_equal(self._cache.q, q):
            return self._cache
        self._cache = self._tree.evaluate(q)  # its q is a copy of ours
        return self._cache

    def _loop_terms(self, states: FrameStates, full: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Kept (or all) loop rows and their Jacobian, shapes (N, rows) and (N, rows, nv)."""
        count = len(states.positions)
        if not self.loops:
            return np.zeros((count, 0)), np.zeros((count, 0, self.model.nv))
        if self._fast and not full:
            residual, matrix = self._system(states)
            return residual, matrix[:, :residual.shape[1]]
        return (self._loop_residual(states, full),
                np.concatenate([loop.jacobian(states.rotations, states.jacobians, full) for loop in self.loops], 1))

    def _loop_residual(self, states: FrameStates, full: bool) -> np.ndarray:
        """Kept (or all) loop rows, shape (N, rows) [m, rad]."""
        if not self.loops:
            return np.zeros((len(states.positions), 0))
        return np.concatenate([loop.residual(states.positions, states.rotations, full) for loop in self.loops], 1)

    def _task_terms(self, states: FrameStates) -> tuple[np.ndarray, np.ndarray]:
        """Task coordinates (N, m) and their Jacobian (N, m, nv)."""
        values = states.positions[:, 0, np.minimum(self._task_rows, 2)]
        rotation = states.rotations[:, 0]
        values[:, self._angular] = np.arctan2(rotation[:, 1, 0], rotation[:, 0, 0])[:, None]
        return values, states.jacobians[:, 0, self._task_rows]

    def _system(self, states: FrameStates, poses: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Residual (N, rows + m) and Jacobian (N, rows + m, nv) of (kept loop rows; task rows).

        Without ``poses`` the task part of the residual is left out.
        """
        if self._fast:
            return closure_kernels.systems(states.positions, states.rotations, states.jacobians,
                                           np.zeros((len(states.positions), 0)) if poses is None
                                           else np.ascontiguousarray(poses, float),
                                           *self._gather, self._task_rows, self._angular)
        residual, loops = self._loop_terms(states)
        values, task = self._task_terms(states)
        matrix = np.concatenate([loops, task], axis=1)
        if poses is None:
            return residual, matrix
        error = values - poses
        error[:, self._angular] = _wrap(error[:, self._angular])
        return np.concatenate([residual, error], axis=1), matrix

    def integrate(self, q: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """q (+) velocity for configurations (N, nq) and tangents (N, nv)."""
        if self.model.nq == self.model.nv:  # all joints 1-DOF: the configuration space is a vector space
            return q + velocity
        if self._tree.vectorized:  # 1-DOF and unbounded revolute joints: (cos, sin) turned by the angle
            entry, unbounded = self._tree.configuration_layout
            moved = np.array(q, dtype=float)
            moved[:, entry[~unbounded]] += velocity[:, ~unbounded]
            first, angle = entry[unbounded], velocity[:, unbounded]
            cosine, sine, c, s = np.cos(angle), np.sin(angle), q[:, first], q[:, first + 1]
            moved[:, first], moved[:, first + 1] = c * cosine - s * sine, s * cosine + c * sine
            return moved
        return np.array([pin.integrate(self.model, a, b) for a, b in zip(q, velocity)]).reshape(np.shape(q))

    def difference(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        """The tangents (N, nv) that :meth:`integrate` takes configurations ``q`` to ``target`` (N, nq) with."""
        if self.model.nq == self.model.nv:
            return target - q
        if self._tree.vectorized:  # unbounded revolute joints: the angle from (c, s) to (c', s')
            entry, unbounded = self._tree.configuration_layout
            tangent = np.empty((len(q), self.model.nv))
            tangent[:, ~unbounded] = target[:, entry[~unbounded]] - q[:, entry[~unbounded]]
            first = entry[unbounded]
            c, s, c_to, s_to = q[:, first], q[:, first + 1], target[:, first], target[:, first + 1]
            tangent[:, unbounded] = np.arctan2(c * s_to - s * c_to, c * c_to + s * s_to)
            return tangent
        return np.array([pin.difference(self.model, a, b) for a, b in zip(q, target)]).reshape(len(q), self.model.nv)

    def _newton(self, q: np.ndarray, free: np.ndarray, poses: np.ndarray | None,
                tolerance: float = _NEWTON_TOLERANCE) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Solve the kept loop rows (and the task rows, if ``poses``) for the ``free`` velocities.

        All N configurations are iterated together; each stops on its own. Square
        systems use an LU solve, others the least-norm least-squares step. Newton
        converges quadratically, so a step smaller than ``_ACCEPT_STEP`` leaves a residual
        of order its square (below 1e-12 m here) and is taken without evaluating again.

        The common case (native joints, translation loop rows, a square system) runs in one
        compiled pass (:func:`~redres.model.closure_kernels.newton`) by the same rules.

        Returns:
            Configurations (N, nq), whether each converged (N,), the system's Jacobian
            (free columns) at each one's last evaluation (N, rows, free) and the final
            residual max-norms (N,).
        """
        q = np.array(q, dtype=float)
        task_rows = 0 if poses is None else len(self.task_coordinates)
        if self._fast and self._tree.vectorized and len(self._gather[0]) + task_rows == len(free):
            targets = np.zeros((len(q), 0)) if poses is None else np.ascontiguousarray(poses, float)
            return closure_kernels.newton(
                np.ascontiguousarray(q), targets, free, *self._tree.configuration_layout, self._tree.state_arguments,
                len(self._tree.frames) * 6 * self.model.nv, *self._gather, self._task_rows, self._angular, tolerance,
                _ACCEPT_STEP, _LARGEST_STEP, _NEWTON_ITERATIONS)
        count = len(q)
        active = np.ones(count, dtype=bool)
        converged = np.zeros(count, dtype=bool)
        norms = np.full(count, np.inf)
        matrices = None
        for _ in range(_NEWTON_ITERATIONS):
            index = np.flatnonzero(active)
            if not len(index):
                break
            residual, matrix = self._system(self._states(q[index]), None if poses is None else poses[index])
            matrix = matrix[:, : residual.shape[1], free]  # without poses: the loop rows alone
            if matrices is None:
                matrices = np.zeros((count,) + matrix.shape[1:])
            matrices[index] = matrix
            norms[index] = np.abs(residual).max(axis=1, initial=0.0)
            done = norms[index] < tolerance
            converged[index[done]] = True
            index, residual, matrix = index[~done], residual[~done], matrix[~done]
            if matrix.shape[1] == matrix.shape[2]:  # singular ones get inf steps: they fail, the others go on
                delta = map_kernels.newton_steps(np.ascontiguousarray(matrix), np.ascontiguousarray(residual))
            else:
                delta = -np.einsum("nij,nj->ni", np.linalg.pinv(matrix), residual)
            size = np.abs(delta).max(axis=1, initial=0.0)
            failed = ~np.isfinite(size) | (size > _LARGEST_STEP)
            step = np.zeros((len(index), self.model.nv))
            step[:, free] = np.where(failed[:, None], 0.0, delta)
            q[index] = self.integrate(q[index], step)
            accepted = (size < _ACCEPT_STEP) & (matrix.shape[1] == matrix.shape[2]) & ~failed
            converged[index[accepted]] = True
            active[:] = False
            active[index[~accepted & ~failed]] = True
        return q, converged, matrices, norms

    def _close(self, q: np.ndarray, free: np.ndarray, pose: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_newton` for one configuration (nq,); returns q and the free Jacobian.

        Raises:
            ClosureNotSatisfied: No convergence (residual attribute: final max-norm).
        """
        solved, converged, matrices, norms = self._newton(q[None], free, None if pose is None else pose[None])
        if not converged[0]:
            raise ClosureNotSatisfied(f"Newton did not close the loops (residual {norms[0]:.3g})", norms[0])
        return solved[0], matrices[0]

    # ------------------------------------------------------------ public API

    def loop_residual(self, q: np.ndarray) -> np.ndarray:
        """All loop-closure rows at ``q`` (translation [m], rotation [rad]), shape (..., sum of sizes)."""
        batch, single = _batch(q)
        residual = self._loop_residual(self._states(batch), full=True)
        return residual[0] if single else residual

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Independent loop-constraint rows' Jacobian at ``q``, shape (..., structural rank, nv)."""
        batch, single = _batch(q)
        jacobian = self._loop_terms(self._states(batch))[1]
        return jacobian[0] if single else jacobian

    def pose(self, q: np.ndarray) -> np.ndarray:
        """Task coordinates of the end-effector at ``q`` (SI: m, rad), shape (..., m)."""
        batch, single = _batch(q)
        values = self._task_terms(self._states(batch))[0]
        return values[0] if single else values

    def actuated(self, q: np.ndarray) -> np.ndarray:
        """Actuated joint values at ``q`` in ``actuated_names`` order [m or rad], shape (..., actuators)."""
        return np.asarray(q, dtype=float)[..., self.actuated_q]

    def redundant(self, q: np.ndarray) -> np.ndarray:
        """Redundant joint values at ``q`` in ``redundant_names`` order [m or rad], shape (..., redundancy)."""
        return np.asarray(q, dtype=float)[..., self.redundant_q]

    def working_mode(self, q: np.ndarray) -> tuple[int, ...]:
        """Sign of each mode block's determinant at one configuration ``q`` (see :class:`ModeBlock`)."""
        matrix = self._system(self._states(np.asarray(q, dtype=float)[None]))[1][:, :, self._unknown_v]
        return tuple(int(s) for s in self._modes(matrix)[0])

    def _modes(self, matrix: np.ndarray) -> np.ndarray:
        """Signs of the mode blocks' determinants of inverse-kinematics Jacobians (N, rows, unknown), (N, blocks)."""
        signs = np.zeros((len(matrix), len(self.mode_blocks)), dtype=int)
        for members, rows, columns in self._mode_groups:
            blocks = matrix[:, rows[:, :, None], columns[:, None, :]]
            signs[:, members] = np.sign(np.linalg.det(blocks))
        return signs

    @cached_property
    def _mode_groups(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Mode blocks grouped by size, as index arrays for one batched determinant per group."""
        groups = []
        for size in sorted({len(b.rows) for b in self.mode_blocks}):
            members = np.array([i for i, b in enumerate(self.mode_blocks) if len(b.rows) == size])
            groups.append((members, np.array([self.mode_blocks[i].rows for i in members]),
                           np.array([self.mode_blocks[i].columns for i in members])))
        return groups

    def _check_inputs(self, poses: np.ndarray, redundant: np.ndarray) -> None:
        m, nr = len(self.task_coordinates), len(self.redundant_names)
        if poses.shape[-1:] != (m,) or not np.all(np.isfinite(poses)):
            raise ValueError(f"pose must hold {m} finite values ({' '.join(self.task_coordinates)}), got {poses}")
        if redundant.shape[-1:] != (nr,) or redundant.shape[:-1] != poses.shape[:-1] or \
                not np.all(np.isfinite(redundant)):
            raise ValueError(f"redundant must hold {nr} finite values ({' '.join(self.redundant_names)}) per "
                             f"pose, got {redundant}")

    def solve_inverse_kinematics(self, poses: np.ndarray, redundant: np.ndarray, q_guess: np.ndarray,
                                 mode: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Inverse kinematics of N poses at once, without raising: (q (N, nq), reached (N,)).

        ``reached[k]`` is False where Newton from ``q_guess[k]`` did not close the loops or
        ended in another working mode than ``mode``.
        """
        q = np.array(q_guess, dtype=float)
        q[:, self.redundant_q] = redundant
        q, converged, matrices, _ = self._newton(q, self._unknown_v, poses)
        reached = converged & np.all(self._modes(matrices) == np.asarray(mode), axis=1)
        return q, reached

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
            The configuration q, shape (nq,), loops closed to 1e-12.

        Raises:
            ValueError: Wrong shapes.
            PoseUnreachable: No closed configuration; names the loop that stays open and by how much.
            WorkingModeChanged: Newton converged in another working mode.
        """
        pose = np.asarray(pose, dtype=float).reshape(-1)
        redundant = np.asarray(redundant, dtype=float).reshape(-1)
        self._check_inputs(pose, redundant)
        q = (self.q_home if q_guess is None else np.asarray(q_guess, dtype=float)).copy()
        if mode is None:
            mode = self.home_mode if q_guess is None else self.working_mode(q)
        q[self.redundant_q] = redundant
        solved, converged, matrices, _ = self._newton(q[None], self._unknown_v, pose[None])
        if not converged[0]:
            raise PoseUnreachable(f"pose {np.array2string(pose, precision=5)} is out of reach: "
                                  f"{self._open_loop(solved[0], pose)}", pose=pose)
        reached = tuple(int(s) for s in self._modes(matrices)[0])
        if reached != tuple(mode):
            changed = [", ".join(b.joints) for b, s, t in zip(self.mode_blocks, reached, mode) if s != t]
            raise WorkingModeChanged(
                f"pose {np.array2string(pose, precision=5)}: the inverse kinematics left the working mode "
                f"in the chain of joints ({'; '.join(changed)}); start nearer (q_guess) or pass mode=")
        return solved[0]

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
            PoseUnreachable, WorkingModeChanged: naming the time (or step) where it happens.
        """
        poses = np.asarray(poses, dtype=float)
        redundant = np.asarray(redundant, dtype=float).reshape(len(poses), -1)
        self._check_inputs(poses, redundant)
        mode = self.home_mode if mode is None else tuple(mode)
        start = self.q_home if q_start is None else np.asarray(q_start, dtype=float)
        guess = np.broadcast_to(start, (len(poses), len(start))) if q_guess is None else q_guess
        path, reached = self.solve_inverse_kinematics(poses, redundant, guess, mode)
        for k in np.flatnonzero(~reached):
            path[k] = self._path_step(poses, redundant, path[k - 1] if k else start, mode, times, k)
        return path

    def _path_step(self, poses: np.ndarray, redundant: np.ndarray, guess: np.ndarray, mode: tuple[int, ...],
                   times: np.ndarray | None, k: int) -> np.ndarray:
        try:
            return self.inverse_kinematics(poses[k], redundant[k], q_guess=guess, mode=mode)
        except (PoseUnreachable, WorkingModeChanged) as error:
            where = f"t = {times[k]:.4f} s" if times is not None else f"step {k}"
            raise type(error)(f"{where}: {error}") from None

    def _open_loop(self, q: np.ndarray, pose: np.ndarray) -> str:
        """Minimise the closure error by damped least squares; say which loop stays open."""
        weights = np.ones(len(self.rows) + len(self.task_coordinates))
        weights[len(self.rows):] = 1e4  # hold the pose: the gap shows in the loops
        damping, step = 1e-3, np.zeros(self.model.nv)

        def system(at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            residual, matrix = self._system(self._states(at[None]), pose[None])
            return weights * residual[0], weights[:, None] * matrix[0][:, self._unknown_v]

        residual, matrix = system(q)
        for _ in range(300):  # Levenberg-Marquardt
            step[self._unknown_v] = np.linalg.solve(matrix.T @ matrix + damping * np.eye(matrix.shape[1]),
                                                    -matrix.T @ residual)
            trial = self.integrate(q[None], step[None])[0]
            trial_residual, trial_matrix = system(trial)
            if trial_residual @ trial_residual < residual @ residual:
                q, residual, matrix = trial, trial_residual, trial_matrix
                damping = max(damping / 3.0, 1e-12)
            else:
                damping *= 5.0
            if np.abs(step).max() < 1e-12:
                break
        return f"loop {self._worst_loop(q).replace('open by', 'stays open by at least')} m"

    def forward_kinematics(self, actuated, q_guess: np.ndarray | None = None) -> np.ndarray:
        """Closed configuration with the actuated joints at ``actuated``.

        Args:
            actuated: Actuated joint values in ``actuated_names`` order [m or rad].
            q_guess: Warm start (default: home), shape (nq,).

        Raises:
            ValueError: Wrong shape. ClosureNotSatisfied: Newton did not converge.
        """
        actuated = np.asarray(actuated, dtype=float).reshape(-1)
        if actuated.shape != (len(self.actuated_names),) or not np.all(np.isfinite(actuated)):
            raise ValueError(f"actuated must hold {len(self.actuated_names)} finite values, got {actuated}")
        q = (self.q_home if q_guess is None else np.asarray(q_guess, dtype=float)).copy()
        q[self.actuated_q] = actuated
        return self._close(q, self._passive_v)[0]

    def velocity_maps(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""Tangent maps of the inverse kinematics at closed configurations ``q``.

        Returns:
            ``(dq_dpose, dq_dredundant)``: velocities :math:`\dot q` per unit task
            velocity, shape (..., nv, m), and per unit redundant velocity, (..., nv, redundancy).

        Raises:
            numpy.linalg.LinAlgError: At a type-I singularity.
        """
        batch, single = _batch(q)
        maps = self._tangent_maps(self._states(batch))[1]
        m = len(self.task_coordinates)
        return (maps[0, :, :m], maps[0, :, m:]) if single else (maps[:, :, :m], maps[:, :, m:])

    def _tangent_maps(self, states: FrameStates) -> tuple[np.ndarray, np.ndarray]:
        r"""The inverse of the inverse kinematics' Jacobian S (unknown columns) and :math:`\Phi = dq/d(X, \zeta)`.

        With C = [K; T] (loop and task rows), :math:`C \Phi = [0, 0; I, 0]` and the
        redundant rows of :math:`\Phi` are :math:`[0, I]`. Cached for the last ``states``.

        Returns:
            S^-1, shape (N, unknown, unknown), and Phi, shape (N, nv, m + redundancy).
        """
        if self._maps is None or self._maps[0] is not states:
            inverse, maps, regular = map_kernels.tangent_maps(
                np.ascontiguousarray(self._system(states)[1]), self._unknown_v, self.redundant_v,
                len(self.task_coordinates))
            if not regular:
                raise np.linalg.LinAlgError("singular inverse-kinematics Jacobian (type-I singularity)")
            self._maps = (states, inverse, maps)
        return self._maps[1], self._maps[2]

    def _split_columns(self, loops: np.ndarray, task: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """End-effector, actuated and passive blocks (K_x, K_a, K_p) of the constraint systems (N, ...)."""
        if self._task_columns is not None:
            return (loops[:, :, self._task_columns] * self._task_signs, loops[:, :, self.actuated_v],
                    loops[:, :, self._elimination_v])
        m = len(self.task_coordinates)
        stacked = np.concatenate([loops, task], axis=1)
        end_effector = np.zeros((len(loops), stacked.shape[1], m))
        end_effector[:, loops.shape[1]:] = -np.eye(m)
        return end_effector, stacked[:, :, self.actuated_v], stacked[:, :, self._passive_v]

    def singularity_matrices(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The matrices A (..., m, m) and B (..., m, actuators) with A dX/dt = B dTheta/dt at ``q``.

        Type-II (parallel) singularity: A loses rank; type-I (serial): B loses rank.
        """
        batch, single = _batch(q)
        states = self._states(batch)
        end_effector, actuated, passive = self._split_columns(self._loop_terms(states)[1], self._task_terms(states)[1])
        null = np.swapaxes(_oriented_left_null_space(passive), 1, 2)
        a_matrix, b_matrix = null @ end_effector, -(null @ actuated)
        return (a_matrix[0], b_matrix[0]) if single else (a_matrix, b_matrix)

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
        batch, single = _batch(q)
        a_matrix, b_matrix = self.singularity_matrices(batch)
        sa = np.linalg.svd(a_matrix, compute_uv=False)
        sb = np.linalg.svd(b_matrix, compute_uv=False)
        regular = sa[:, -1] > 0
        sigma_j = np.zeros(len(batch))
        if regular.any():
            sigma_j[regular] = np.linalg.svd(np.linalg.solve(a_matrix[regular], b_matrix[regular]),
                                             compute_uv=False)[:, -1]
        values = {"type2": sa[:, -1] / sa[:, 0], "type1": sb[:, -1] / sb[:, 0],
                  "det_a": np.linalg.det(a_matrix), "sigma_j": sigma_j}
        return {key: float(value[0]) for key, value in values.items()} if single else values

    def redundancy_derivatives(self, q: np.ndarray, with_curvatures: bool | int = False) -> tuple[np.ndarray, ...]:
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
            with_curvatures: Also return W: True for every configuration, an int k for the
                first k of the batch (W then has k rows).

        Returns:
            ``(J, dJ, V)`` or ``(J, dJ, V, W)``: J (..., m, actuators); dJ (..., redundancy, m,
            actuators) with ``dJ[..., j, :, :] = dJ/dzeta_j``; V = dq/dzeta (..., nv,
            redundancy); W = d^2 q / dzeta_i dzeta_j at fixed pose (..., nv, redundancy,
            redundancy) [1/m or 1/rad per unit], symmetric in its last two axes.

        Raises:
            numpy.linalg.LinAlgError: At a singularity (the forward or inverse kinematics
                is singular there).
        """
        batch, single = _batch(q)
        states = self._states(batch)
        inverse, maps = self._tangent_maps(states)
        m = len(self.task_coordinates)
        others, redundant = self._actuator_columns
        tangents = maps[:, :, m:]
        d_loops, d_task = self._jacobian_variation(states, np.swapaxes(tangents, 1, 2))
        count = 0 if not with_curvatures else len(batch) if with_curvatures is True else int(with_curvatures)
        jacobian, derivatives, curvatures, regular = map_kernels.redundancy_derivatives(
            inverse, maps, np.concatenate([d_loops, d_task], axis=2), self._unknown_v, self._other_rows,
            self.actuated_v[others], others, redundant, count)
        if not regular:
            raise np.linalg.LinAlgError("singular forward-kinematics Jacobian (type-II singularity)")
        results = (jacobian, derivatives, tangents) + ((curvatures,) if with_curvatures else ())
        return tuple(r[0] for r in results) if single else results

    @cached_property
    def _actuator_columns(self) -> tuple[np.ndarray, np.ndarray]:
        """Indices, in actuator order, of the non-redundant and of the redundant actuators."""
        redundant = [self.actuated_names.index(n) for n in self.redundant_names]
        return np.setdiff1d(np.arange(len(self.actuated_names)), redundant), np.array(redundant, dtype=int)

    @cached_property
    def _other_rows(self) -> np.ndarray:
        """Positions of the non-redundant actuators' velocities among the unknown velocities."""
        return np.searchsorted(self._unknown_v, self.actuated_v[self._actuator_columns[0]])

    def _jacobian_variation(self, states: FrameStates, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Derivatives of the kept loop rows' and task rows' Jacobians along velocities (N, D, nv).

        Returns:
            Shapes (N, D, rows, nv) and (N, D, m, nv).
        """
        if self._fast:  # only the kept loop rows and the task rows
            variations = self._tree.jacobian_variation(states, velocity, self._variation_rows)
            count = len(self._gather[0])
            return variations[:, :, :count] - variations[:, :, count:2 * count], variations[:, :, 2 * count:]
        frames = 1 + 2 * len(self.loops)
        variations = self._tree.jacobian_variation(states, velocity, (np.repeat(np.arange(frames), 6),
                                                                      np.tile(np.arange(6), frames)))
        variations = variations.reshape(variations.shape[:2] + (frames, 6, self.model.nv))
        task = variations[:, :, 0, self._task_rows]
        if not self.loops:
            return np.zeros(task.shape[:2] + (0, self.model.nv)), task
        return (np.concatenate([loop.jacobian_variation(states.rotations, states.jacobians, variations, velocity)
                                for loop in self.loops], axis=2), task)

    def _frame_ids(self, frames: list[str]) -> list[int]:
        ids = []
        for frame in frames:
            if not self.model.existFrame(frame):
                raise FrameNotFound(f"frame {frame!r} does not exist", file=self._source)
            ids.append(self.model.getFrameId(frame))
        return ids

    def track_frames(self, frames: list[str]) -> None:
        """Evaluate ``frames`` with the kinematics from now on (for :meth:`frame_positions`).

        Raises:
            FrameNotFound: If a frame does not exist.
        """
        new = []
        for frame in self._frame_ids(frames):
            if frame not in self._slots:
                # a frame placed like one already evaluated (a cut frame at a link's point) shares its slot
                same = [s for s, f in enumerate(self._frames) if self._same_place(f, frame)]
                if same:
                    self._slots[frame] = same[0]
                else:
                    self._slots[frame] = len(self._frames) + len(new)
                    new.append(frame)
        tracked = self._tracked | {self._slots[frame] for frame in self._frame_ids(frames)}
        if new or tracked != self._tracked:
            self._frames, self._tracked = self._frames + new, tracked
            self._build_tree(self._rows_selected)

    def _same_place(self, first: int, second: int) -> bool:
        """Whether two frames are on the same joint at the same placement."""
        a, b = self.model.frames[first], self.model.frames[second]
        return a.parentJoint == b.parentJoint and a.placement.isApprox(b.placement, 1e-12)

    def frame_positions(self, q: np.ndarray, frames: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """World positions [m] of ``frames`` at ``q`` and their Jacobians.

        Returns:
            Positions (..., F, 3) and Jacobians (..., F, 3, nv).

        Raises:
            FrameNotFound: If a frame does not exist.
        """
        key = tuple(frames)
        if key not in self._tracked_slots:  # the slots of a frame list, once tracked, never change
            self.track_frames(frames)
            self._tracked_slots[key] = np.array([self._slots[f] for f in self._frame_ids(frames)], dtype=int)
        slots = self._tracked_slots[key]
        batch, single = _batch(q)
        states = self._states(batch)
        positions, jacobians = states.positions[:, slots], states.jacobians[:, slots, :3]
        return (positions[0], jacobians[0]) if single else (positions, jacobians)

    def __repr__(self) -> str:
        variant = f" variant={self.variant}" if self.variant else ""
        return (f"RobotModel({self.name}{variant}: nv={self.model.nv}, loops={len(self.loops)}, "
                f"actuated={self.actuated_names}, redundant={self.redundant_names})")
