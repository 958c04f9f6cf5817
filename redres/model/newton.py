"""Newton on the closure equations: the inverse kinematics (loop and task rows) and the forward
kinematics (loop rows alone), for N configurations at once.

One set of rules (:data:`RULES`) for both code paths: the common case (natively supported joints,
selected loop rows of any cut type, any task coordinates, a square system) runs in one compiled
pass, :func:`~redres.model.closure_kernels.newton`, without returning to Python between
iterations; every other case (joints that Pinocchio evaluates, least-squares systems, the rows
not yet selected) runs the same iteration in numpy here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ClosureNotSatisfied
from . import closure_kernels, map_kernels
from .kinematics_data import KinematicsData


@dataclass(frozen=True)
class NewtonRules:
    """When Newton converges and when it fails.

    Newton converges quadratically, so a step smaller than ``accept_step`` leaves a residual of
    order its square (below 1e-12 m here) and is taken without evaluating again.

    Attributes:
        tolerance: Residual max-norm of a converged configuration [m, rad].
        accept_step: A (square system's) step this small (max-norm) converges [m, rad].
        largest_step: A step this large (or not finite, from a singular system) fails: Newton
            left its basin [m, rad].
        iterations: Evaluations per configuration at most.
    """

    tolerance: float = 1e-12
    accept_step: float = 1e-6
    largest_step: float = 10.0
    iterations: int = 30


RULES = NewtonRules()


def solve(data: KinematicsData, q: np.ndarray, free: np.ndarray, poses: np.ndarray | None,
          rules: NewtonRules = RULES) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Solve the kept loop rows (and the task rows, if ``poses``) for the ``free`` velocities.

    All N configurations are iterated together; each stops on its own. Square systems use an
    LU solve, others the least-norm least-squares step.

    Args:
        data: The model's kinematics (its equations and frame states).
        q: Starting configurations (N, nq).
        free: The velocity columns solved for.
        poses: Task poses (N, m), or None to close the loops alone.

    Returns:
        Configurations (N, nq), whether each converged (N,), the system's Jacobian (free
        columns) at each one's last evaluation (N, rows, free) and the final residual max-norms (N,).
    """
    q = np.array(q, dtype=float)
    equations, tree = data.equations, data.tree
    task_rows = 0 if poses is None else len(equations.task.names)
    if equations.fast and tree.vectorized and equations.loop_count + task_rows == len(free):
        targets = np.zeros((len(q), 0)) if poses is None else equations.kernel_targets(poses)
        return closure_kernels.newton(
            np.ascontiguousarray(q), targets, free, *tree.configuration_layout, tree.state_arguments,
            len(tree.frames) * 6 * equations.nv, *equations.gather, *equations.row_kinds, *equations.task_kinds,
            rules.tolerance, rules.accept_step, rules.largest_step, rules.iterations)
    count = len(q)
    active = np.ones(count, dtype=bool)
    converged = np.zeros(count, dtype=bool)
    norms = np.full(count, np.inf)
    matrices = np.zeros((count, 0, len(free)))
    for _ in range(rules.iterations):
        index = np.flatnonzero(active)
        if not len(index):
            break
        residual, matrix = equations.system(data.states(q[index]), None if poses is None else poses[index])
        matrix = matrix[:, : residual.shape[1], free]  # without poses: the loop rows alone
        if matrices.shape[1:] != matrix.shape[1:]:
            matrices = np.zeros((count,) + matrix.shape[1:])
        matrices[index] = matrix
        norms[index] = np.abs(residual).max(axis=1, initial=0.0)
        done = norms[index] < rules.tolerance
        converged[index[done]] = True
        index, residual, matrix = index[~done], residual[~done], matrix[~done]
        square = matrix.shape[1] == matrix.shape[2]
        if square:  # singular ones get inf steps: they fail, the others go on
            delta = map_kernels.newton_steps(np.ascontiguousarray(matrix), np.ascontiguousarray(residual))
        else:
            delta = -np.einsum("nij,nj->ni", np.linalg.pinv(matrix), residual)
        size = np.abs(delta).max(axis=1, initial=0.0)
        failed = ~np.isfinite(size) | (size > rules.largest_step)
        step = np.zeros((len(index), equations.nv))
        step[:, free] = np.where(failed[:, None], 0.0, delta)
        q[index] = tree.integrate(q[index], step)
        accepted = (size < rules.accept_step) & square & ~failed
        converged[index[accepted]] = True
        active[:] = False
        active[index[~accepted & ~failed]] = True
    return q, converged, matrices, norms


def close(data: KinematicsData, q: np.ndarray, free: np.ndarray,
          pose: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`solve` for one configuration (nq,); returns q and the free columns' Jacobian.

    Raises:
        ClosureNotSatisfied: No convergence (residual attribute: final max-norm).
    """
    solved, converged, matrices, norms = solve(data, q[None], free, None if pose is None else pose[None])
    if not converged[0]:
        raise ClosureNotSatisfied(f"Newton did not close the loops (residual {norms[0]:.3g})", norms[0])
    return solved[0], matrices[0]
