"""Compiled closure equations (kept loop rows and task rows) and the inverse kinematics' Newton on them.

For loop rows that are all translation rows, each kept row is the difference of one row of two
cut frames' positions (residual) and LWA Jacobians; the task rows are frame 0's (the angle about
z as atan2(R[1, 0], R[0, 0]), its error wrapped to [-pi, pi)). :func:`systems` builds them from
frame states at many configurations; :func:`newton` iterates the inverse kinematics of a tree of
natively supported joints without returning to Python between iterations, by the rules of
:meth:`~redres.model.robot_model.RobotModel._newton` (whose constants it is passed), which runs
every other case in numpy.
"""

from __future__ import annotations

import numpy as np

from redres._compiled import compiled
from redres.model.map_kernels import solve_in_place
from redres.model.tree_kernels import frame_states


@compiled
def _fill_system(positions: np.ndarray, rotations: np.ndarray, jacobian: np.ndarray, pose: np.ndarray,
                 child: np.ndarray, parent: np.ndarray, component: np.ndarray, task_rows: np.ndarray,
                 angular: np.ndarray, columns: np.ndarray, residual: np.ndarray, matrix: np.ndarray) -> None:
    """One configuration's residual (loop rows, then task errors: ``pose.shape[0]`` of them) and
    Jacobian columns ``columns`` (loop rows, then all task rows) from its frame states (F, 3),
    (F, 3, 3) and (F, 6, nv)."""
    loops = child.shape[0]
    for r in range(loops):
        i, j, k = child[r], parent[r], component[r]
        residual[r] = positions[i, k] - positions[j, k]
        for c in range(columns.shape[0]):
            matrix[r, c] = jacobian[i, k, columns[c]] - jacobian[j, k, columns[c]]
    for t in range(task_rows.shape[0]):
        k = task_rows[t]
        for c in range(columns.shape[0]):
            matrix[loops + t, c] = jacobian[0, k, columns[c]]
        if t < pose.shape[0]:
            if angular[t]:
                error = np.arctan2(rotations[0, 1, 0], rotations[0, 0, 0]) - pose[t]
                residual[loops + t] = (error + np.pi) % (2.0 * np.pi) - np.pi
            else:
                residual[loops + t] = positions[0, min(k, 2)] - pose[t]


@compiled
def systems(positions: np.ndarray, rotations: np.ndarray, jacobians: np.ndarray, poses: np.ndarray,
            child: np.ndarray, parent: np.ndarray, component: np.ndarray, task_rows: np.ndarray,
            angular: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Residuals and Jacobians of the closure equations at N configurations.

    Args:
        positions, rotations, jacobians: Frame states (N, F, 3), (N, F, 3, 3), (N, F, 6, nv).
        poses: Task poses (N, m), or (N, 0) for the loop rows' residual alone.
        child, parent, component: The kept loop rows: row ``component`` (0-2) of frame ``child``
            minus that of frame ``parent``.
        task_rows, angular: The task rows of frame 0 (0-5) and which is the angle about z.

    Returns:
        Residuals (N, rows + poses.shape[1]) [m, rad] and Jacobians (N, rows + m, nv), loop rows first.
    """
    count, nv = jacobians.shape[0], jacobians.shape[3]
    loops, tasks = child.shape[0], task_rows.shape[0]
    residuals = np.empty((count, loops + poses.shape[1]))
    matrices = np.empty((count, loops + tasks, nv))
    columns = np.arange(nv)
    for n in range(count):
        _fill_system(positions[n], rotations[n], jacobians[n], poses[n], child, parent, component, task_rows,
                     angular, columns, residuals[n], matrices[n])
    return residuals, matrices


@compiled
def _largest(values: np.ndarray) -> float:
    """max |values| (0 for none); NaN if one is NaN."""
    largest = 0.0
    for r in range(values.shape[0]):
        size = abs(values[r])
        if size != size:
            return size
        largest = max(largest, size)
    return largest


@compiled
def newton(q: np.ndarray, poses: np.ndarray, free: np.ndarray, entry: np.ndarray, unbounded: np.ndarray,
           tree: tuple, jacobian_size: int,
           child: np.ndarray, parent: np.ndarray, component: np.ndarray, task_rows: np.ndarray,
           angular: np.ndarray, tolerance: float, accept_step: float, largest_step: float,
           iterations: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Newton on the loop rows (and the task rows, if ``poses`` has columns) for the ``free`` entries of q.

    Args:
        q: Starting configurations (N, nq).
        poses: Task poses (N, m), or (N, 0) to close the loops alone.
        free: The velocity columns solved for; as many as the equations.
        entry, unbounded: Per velocity column, its configuration entry and whether its joint is
            an unbounded revolute one (q = (cos, sin), turned by the step).
        tree: The arguments of :func:`~redres.model.tree_kernels.frame_states` after q, without
            ``jacobian_size``; jacobian_size: F * 6 * nv.
        child, parent, component, task_rows, angular: As for :func:`systems`.
        tolerance: Residual max-norm at which a configuration has converged [m, rad].
        accept_step: A step smaller than this (max-norm) converges without a new evaluation.
        largest_step: A step larger than this (or not finite, from a singular system) fails.
        iterations: Evaluations per configuration at most.

    Returns:
        Configurations (N, nq), whether each converged (N,), its system's Jacobian (free
        columns) at its last evaluation (N, equations, free) and its final residual max-norm (N,).
    """
    count, nv = q.shape[0], entry.shape[0]
    size = free.shape[0]
    q = q.copy()
    converged = np.zeros(count, dtype=np.bool_)
    active = np.ones(count, dtype=np.bool_)
    norms = np.full(count, np.inf)
    matrices = np.zeros((count, child.shape[0] + task_rows.shape[0], size))
    residual = np.empty(child.shape[0] + poses.shape[1])
    work = np.empty((size, size))
    step = np.empty((size, 1))
    for _ in range(iterations):
        index = np.flatnonzero(active)
        if index.shape[0] == 0:
            break
        positions, rotations, jacobians, _, _ = frame_states(q[index], *tree, jacobian_size)
        for a in range(index.shape[0]):
            n = index[a]
            _fill_system(positions[a], rotations[a], jacobians[a].reshape((-1, 6, nv)), poses[n], child, parent,
                         component, task_rows, angular, free, residual, matrices[n])
            norms[n] = _largest(residual)
            active[n] = False
            if norms[n] < tolerance:
                converged[n] = True
                continue
            for r in range(size):
                step[r, 0] = -residual[r]
                for c in range(size):
                    work[r, c] = matrices[n, r, c]
            if not solve_in_place(work, step):
                continue  # singular: failed
            largest = _largest(step[:, 0])
            if not largest <= largest_step:  # also NaN
                continue
            for c in range(size):
                i = entry[free[c]]
                if unbounded[free[c]]:
                    cosine, sine = np.cos(step[c, 0]), np.sin(step[c, 0])
                    q[n, i], q[n, i + 1] = cosine * q[n, i] - sine * q[n, i + 1], sine * q[n, i] + cosine * q[n, i + 1]
                else:
                    q[n, i] += step[c, 0]
            if largest < accept_step:
                converged[n] = True
            else:
                active[n] = True
    return q, converged, matrices[:, :residual.shape[0]], norms
