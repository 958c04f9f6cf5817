r"""The closure equations of a closed chain: its kept loop rows and its task rows.

Stacked as C = [K; T]: the kept rows K of the loop cuts (:mod:`~redres.model.closure`) and the
task rows T of the task frame (its coordinates, :mod:`~redres.model.task_coordinates`). Evaluated
on :class:`~redres.model.tree_kinematics.FrameStates` for N configurations at once, whose frame 0
is the task frame and frames 1 + 2 i, 2 + 2 i the child and parent frames of loop i. Once the
independent rows are selected, the kept loop rows (translation rows, and the rotation rows of
revolute and fixed cuts) are built by the compiled :func:`~redres.model.closure_kernels.systems`
(the fast path), the task rows with them: rows of the task frame's world Jacobian where they are
(world positions and a planar angle about world z,
:attr:`~redres.model.task_coordinates.TaskCoordinates.world_rows`), else positions in the
reference frame, a planar angle in it or a rotation vector (:attr:`ClosureEquations.task_kinds`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from . import closure_kernels
from .closure import LoopConstraint
from .task_coordinates import COORDINATES, POSITION_COORDINATES, TaskCoordinates
from .tree_kinematics import FrameStates, TreeKinematics

_NO_ROWS = np.zeros(0, dtype=np.int64)


@dataclass(frozen=True)
class ClosureEquations:
    """The kept loop rows and the task rows of a closed chain.

    Attributes:
        nv: Velocity dimension of the tree.
        loops: The loop cuts, each with its kept rows.
        task: The task coordinates.
        selected: Whether the independent loop rows have been selected (at load time, not yet:
            every row of every cut is kept).
    """

    nv: int
    loops: tuple[LoopConstraint, ...]
    task: TaskCoordinates
    selected: bool = False
    gather: tuple[np.ndarray, np.ndarray, np.ndarray] = field(init=False, repr=False)
    """Kept loop rows as (child frame slot, parent frame slot, component 0-5) triples."""
    row_kinds: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)
    """How the kernels build each kept loop row: its kind and vectors
    (:meth:`~redres.model.closure.LoopConstraint.kept_row_kinds`)."""
    fast: bool = field(init=False)
    """The kept loop rows are selected: the compiled path builds them."""
    task_rows: np.ndarray = field(init=False, repr=False)
    """The task frame's LWA Jacobian rows (0-5) that the task rows read: the coordinates' own rows
    (:attr:`compiled_task`), else all six."""
    compiled_task: bool = field(init=False)
    """The task rows are rows of the task frame's LWA Jacobian (their variations too)."""
    task_kinds: tuple[np.ndarray, np.ndarray, np.ndarray] = field(init=False, repr=False)
    """How the compiled kernels build each task row: its kind (3 a row of the LWA Jacobian, 0 a
    position in the reference frame, 1 a planar angle in it, 2 a rotation vector's component), its
    component, and the reference frame (its rotation's rows, then its origin [m]; (4, 3))."""
    variation_rows: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)
    """(frame slots, components) of the Jacobian rows whose variations the fast path needs: the kept
    loop rows at the child, then at the parent frames, then the task rows."""

    def __post_init__(self) -> None:
        child: list[int] = []
        parent: list[int] = []
        component: list[int] = []
        for index, loop in enumerate(self.loops):
            child += [1 + 2 * index] * len(loop.kept)
            parent += [2 + 2 * index] * len(loop.kept)
            component += [int(k) for k in loop.kept]
        components = np.array(component, dtype=int)
        object.__setattr__(self, "gather", (np.array(child, dtype=int), np.array(parent, dtype=int), components))
        kinds = [loop.kept_row_kinds() for loop in self.loops]
        object.__setattr__(self, "row_kinds", (np.concatenate([k for k, _ in kinds] + [_NO_ROWS]),
                                               np.concatenate([v for _, v in kinds] + [np.zeros((0, 3, 3))])))
        object.__setattr__(self, "fast", self.selected)
        rows = self.task.world_rows
        object.__setattr__(self, "compiled_task", rows is not None)
        object.__setattr__(self, "task_rows", np.arange(6) if rows is None else rows)
        object.__setattr__(self, "task_kinds", self._task_kinds(rows))
        # the kept rows at the child, then at the parent frames, the task rows, then the three angular
        # rows of the child and of the parent frame of each revolute cut's rotation row
        projected = np.flatnonzero(self.row_kinds[0] == 1)
        angular = np.tile(np.arange(3, 6), 2 * len(projected))
        frames = np.concatenate([[child[r]] * 3 + [parent[r]] * 3 for r in projected] + [_NO_ROWS])
        object.__setattr__(self, "variation_rows", (
            np.concatenate([child, parent, [0] * len(self.task_rows), frames]).astype(int),
            np.concatenate([components, components, self.task_rows, angular]).astype(int)))

    def _task_kinds(self, rows: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        names, task = self.task.names, self.task
        if rows is not None:
            kinds, components = np.full(len(names), 3), rows
        else:
            kinds = np.array([0 if n in POSITION_COORDINATES else 1 if task.planar else 2 for n in names])
            components = np.array([COORDINATES.index(n) % 3 for n in names])
        reference = np.vstack([task.axes, task.origin]) if len(names) else np.zeros((4, 3))
        return kinds.astype(np.int64), np.asarray(components, dtype=np.int64), np.ascontiguousarray(reference, float)

    def keeping(self, rows: np.ndarray, task: TaskCoordinates | None = None) -> ClosureEquations:
        """The equations with only the loop rows ``rows`` (indices into all rows of all cuts, in order),
        and the task coordinates ``task`` if given (else the same)."""
        loops, start = [], 0
        for loop in self.loops:
            loops.append(loop.keeping(rows[(rows >= start) & (rows < start + loop.size)] - start))
            start += loop.size
        return ClosureEquations(self.nv, tuple(loops), self.task if task is None else task, selected=True)

    def kernel_targets(self, poses: np.ndarray) -> np.ndarray:
        """Poses (N, m) as the compiled kernels compare them with the task frame's coordinates (those
        of :attr:`compiled_task` are world ones: the reference frame's origin added to the positions)."""
        if not self.compiled_task:
            return np.ascontiguousarray(poses, float)
        return np.ascontiguousarray(poses + np.where(self.task.angular, 0.0, self.task.origin_components), float)

    @property
    def loop_count(self) -> int:
        """Number of kept loop rows."""
        return len(self.gather[0])

    def wanted_rows(self, frames: int, tracked: Iterable[int]) -> np.ndarray | None:
        """The Jacobian rows (frames, 6) that these equations and the ``tracked`` frame slots (positions
        only) read; None (all) before the loop rows are selected."""
        if not self.selected:
            return None
        wanted = np.zeros((frames, 6), dtype=bool)
        wanted[0, self.task_rows] = True
        if self.fast:
            child, parent, component = self.gather
            wanted[child, component] = wanted[parent, component] = True
            projected = self.row_kinds[0] == 1  # a revolute cut's rotation row reads all angular rows
            wanted[child[projected], 3:] = wanted[parent[projected], 3:] = True
        else:
            wanted[1:1 + 2 * len(self.loops)] = True
        wanted[sorted(tracked), :3] = True
        return wanted

    def loop_residual(self, states: FrameStates, full: bool = False) -> np.ndarray:
        """Kept (or all) loop rows, shape (N, rows) [m, rad]."""
        if not self.loops:
            return np.zeros((len(states.positions), 0))
        return np.concatenate([loop.residual(states.positions, states.rotations, full) for loop in self.loops], 1)

    def loop_terms(self, states: FrameStates, full: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Kept (or all) loop rows and their Jacobian, shapes (N, rows) and (N, rows, nv)."""
        if not self.loops:
            count = len(states.positions)
            return np.zeros((count, 0)), np.zeros((count, 0, self.nv))
        if self.fast and not full:
            residual, matrix = self.system(states)
            return residual, matrix[:, :residual.shape[1]]
        return (self.loop_residual(states, full),
                np.concatenate([loop.jacobian(states.rotations, states.jacobians, full) for loop in self.loops], 1))

    def task_terms(self, states: FrameStates) -> tuple[np.ndarray, np.ndarray]:
        """Task coordinates (N, m) [m, rad] and their Jacobian (N, m, nv)."""
        return self.task.terms(states.positions[:, 0], states.rotations[:, 0], states.jacobians[:, 0])

    def system(self, states: FrameStates, poses: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Residual (N, rows + m) and Jacobian (N, rows + m, nv) of (kept loop rows; task rows).

        The task residual is the task coordinates' error from ``poses`` (N, m), a planar angle's
        wrapped to [-pi, pi); without ``poses`` it is left out.
        """
        if self.fast:
            return closure_kernels.systems(states.positions, states.rotations, states.jacobians,
                                           np.zeros((len(states.positions), 0)) if poses is None
                                           else self.kernel_targets(poses), *self.gather, *self.row_kinds,
                                           *self.task_kinds)
        residual, loops = self.loop_terms(states)
        values, task = self.task_terms(states)
        matrix = np.concatenate([loops, task], axis=1)
        if poses is None:
            return residual, matrix
        return np.concatenate([residual, self.task.error(values, poses)], axis=1), matrix

    def _projected_variation(self, states: FrameStates, velocity: np.ndarray, rows: np.ndarray,
                             angular: np.ndarray) -> np.ndarray:
        """Derivatives of revolute cuts' rotation rows (R_p d)^T (J_c - J_p)[3:] along velocities (N, D, nv),
        given the angular rows' variations at their child and parent frames (N, D, rows * 6, nv);
        shape (N, D, rows, nv)."""
        child, parent = self.gather[0][rows], self.gather[1][rows]
        angular = angular.reshape(angular.shape[:2] + (len(rows), 2, 3, self.nv))
        direction = np.einsum("nrij,rj->nri", states.rotations[:, parent], self.row_kinds[1][rows, 0])
        difference = states.jacobians[:, child, 3:] - states.jacobians[:, parent, 3:]
        omega = np.einsum("nrij,ndj->ndri", states.jacobians[:, parent, 3:], velocity)  # the parent frame turns
        turned = np.cross(omega, direction[:, None])
        return (np.einsum("nri,ndrij->ndrj", direction, angular[:, :, :, 0] - angular[:, :, :, 1])
                + np.einsum("ndri,nrij->ndrj", turned, difference))

    def jacobian_variation(self, tree: TreeKinematics, states: FrameStates,
                           velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Derivatives of the kept loop rows' and the task rows' Jacobians along velocities (N, D, nv).

        Returns:
            Shapes (N, D, rows, nv) and (N, D, m, nv).
        """
        if self.fast:  # only the kept loop rows and the task rows
            variations = tree.jacobian_variation(states, velocity, self.variation_rows)
            count, tasks = self.loop_count, len(self.task_rows)
            task = variations[:, :, 2 * count:2 * count + tasks]
            if not self.compiled_task:
                task = closure_kernels.task_variation(states.rotations[:, 0], states.jacobians[:, 0], task,
                                                      np.ascontiguousarray(velocity), *self.task_kinds)
            loops = variations[:, :, :count] - variations[:, :, count:2 * count]
            projected = np.flatnonzero(self.row_kinds[0] == 1)
            if len(projected):
                loops[:, :, projected] = self._projected_variation(
                    states, velocity, projected, variations[:, :, 2 * count + tasks:])
            return loops, task
        frames = 1 + 2 * len(self.loops)
        variations = tree.jacobian_variation(states, velocity, (np.repeat(np.arange(frames), 6),
                                                                np.tile(np.arange(6), frames)))
        variations = variations.reshape(variations.shape[:2] + (frames, 6, self.nv))
        task = (variations[:, :, 0, self.task_rows] if self.compiled_task else
                self.task.jacobian_variation(states.rotations[:, 0], states.jacobians[:, 0], variations[:, :, 0],
                                             velocity))
        if not self.loops:
            return np.zeros(task.shape[:2] + (0, self.nv)), task
        return (np.concatenate([loop.jacobian_variation(states.rotations, states.jacobians, variations, velocity)
                                for loop in self.loops], axis=2), task)
