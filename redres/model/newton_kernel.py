"""The inverse kinematics' Newton iterations in one compiled pass, for the common case.

The case: a tree of natively supported 1-DOF joints (so q and v have the same entries),
loop rows that are all translation rows (so each is the difference of one row of two cut
frames' positions and Jacobians), and a square system. The iteration and its rules are
those of :meth:`~redres.model.robot_model.RobotModel._newton`, which runs every other case
in numpy and whose constants are passed in; each Newton iteration evaluates the frames of
all configurations still iterating with :func:`~redres.model.tree_kernels.frame_states`,
then builds and solves each one's system, without returning to Python in between.
"""

from __future__ import annotations

import numpy as np

from redres._compiled import compiled
from redres.model.map_kernels import _solve_in_place
from redres.model.tree_kernels import frame_states


@compiled
def _largest(column: np.ndarray) -> float:
    """max |column[:, 0]| (0 for none); NaN if one is NaN."""
    largest = 0.0
    for r in range(column.shape[0]):
        size = abs(column[r, 0])
        if size != size:
            return size
        largest = max(largest, size)
    return largest


@compiled
def newton(q: np.ndarray, poses: np.ndarray, free: np.ndarray, tree: tuple, jacobian_size: int,
           child: np.ndarray, parent: np.ndarray, component: np.ndarray, task_rows: np.ndarray,
           angular: np.ndarray, tolerance: float, accept_step: float, largest_step: float,
           iterations: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Newton on the loop rows (and the task rows, if ``poses`` has columns) for the ``free`` entries of q.

    Args:
        q: Starting configurations (N, nq), nq = nv.
        poses: Task poses (N, m), or (N, 0) to close the loops alone.
        free: The entries of q solved for; as many as the system's rows.
        tree: The arguments of :func:`~redres.model.tree_kernels.frame_states` after q, without
            ``jacobian_size``; jacobian_size: F * 6 * nv.
        child, parent, component: The kept loop rows: row ``component`` (0-2) of the positions of
            frame ``child`` minus that of frame ``parent``.
        task_rows, angular: The task rows of frame 0 (0-5) and which of them is the angle about z,
            taken as atan2(R[1, 0], R[0, 0]), its error wrapped to [-pi, pi).
        tolerance: Residual max-norm at which a configuration has converged [m, rad].
        accept_step: A step smaller than this (max-norm) converges without a new evaluation.
        largest_step: A step larger than this (or not finite, from a singular system) fails.
        iterations: Evaluations per configuration at most.

    Returns:
        Configurations (N, nq), whether each converged (N,), its system's Jacobian (free
        columns) at its last evaluation (N, rows, free) and its final residual max-norm (N,).
    """
    count, nv = q.shape
    loops, tasks = child.shape[0], poses.shape[1]
    rows, size = loops + tasks, free.shape[0]
    q = q.copy()
    converged = np.zeros(count, dtype=np.bool_)
    active = np.ones(count, dtype=np.bool_)
    norms = np.full(count, np.inf)
    matrices = np.zeros((count, rows, size))
    work = np.empty((rows, rows))
    step = np.empty((rows, 1))
    for _ in range(iterations):
        index = np.flatnonzero(active)
        if index.shape[0] == 0:
            break
        positions, rotations, jacobians, _, _ = frame_states(q[index], *tree, jacobian_size)
        for a in range(index.shape[0]):
            n = index[a]
            jacobian = jacobians[a].reshape((-1, 6, nv))
            for r in range(loops):
                i, j, k = child[r], parent[r], component[r]
                step[r, 0] = -(positions[a, i, k] - positions[a, j, k])
                for c in range(size):
                    matrices[n, r, c] = jacobian[i, k, free[c]] - jacobian[j, k, free[c]]
            for t in range(tasks):
                k = task_rows[t]
                if angular[t]:
                    error = np.arctan2(rotations[a, 0, 1, 0], rotations[a, 0, 0, 0]) - poses[n, t]
                    error = (error + np.pi) % (2.0 * np.pi) - np.pi
                else:
                    error = positions[a, 0, min(k, 2)] - poses[n, t]
                step[loops + t, 0] = -error
                for c in range(size):
                    matrices[n, loops + t, c] = jacobian[0, k, free[c]]
            norms[n] = _largest(step)
            active[n] = False
            if norms[n] < tolerance:
                converged[n] = True
                continue
            work[:] = matrices[n]
            if not _solve_in_place(work, step):
                continue  # singular: failed
            largest = _largest(step)
            if not largest <= largest_step:  # also NaN
                continue
            for c in range(size):
                q[n, free[c]] += step[c, 0]
            if largest < accept_step:
                converged[n] = True
            else:
                active[n] = True
    return q, converged, matrices, norms
