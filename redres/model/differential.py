r"""Differential maps of a closed chain: singularity matrices, the Jacobian J, tangent maps and
their derivatives along the redundant joints.

The singularity matrices (docs/methods.md): with the constraint Jacobian split into end-effector,
actuated and passive columns and :math:`N` an orthonormal basis of the left null space of the
passive block, :math:`A = N^T K_x`, :math:`B = -N^T K_a` and :math:`J = A^{-1} B` (so that
:math:`A \dot X = B \dot\Theta`). The inverse kinematics' tangent maps
:math:`\Phi = dq/d(X, \zeta)` and J's derivatives in :math:`\zeta` come from the stacked system
C = [K; T] and the variations of its Jacobians (:mod:`~redres.model.map_kernels`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import map_kernels
from .tree_kinematics import FrameStates

if TYPE_CHECKING:
    from .robot_model import RobotModel


@dataclass(frozen=True)
class RedundancyDerivatives:
    r"""J and its derivatives with respect to the redundant joints at fixed pose.

    Attributes:
        jacobian: J, shape (..., m, actuators).
        derivatives: dJ/dzeta, shape (..., redundancy, m, actuators), ``derivatives[..., j, :, :]``
            along zeta_j.
        tangents: V = dq/dzeta at fixed pose, shape (..., nv, redundancy).
        curvatures: W = d^2 q / dzeta_i dzeta_j at fixed pose, shape (..., nv, redundancy,
            redundancy), symmetric in its last two axes [1/m or 1/rad per unit]; None unless asked
            for (then only for the configurations asked for).
    """

    jacobian: np.ndarray
    derivatives: np.ndarray
    tangents: np.ndarray
    curvatures: np.ndarray | None = None


def batch(q) -> tuple[np.ndarray, bool]:
    """Configurations as an (N, nq) array, and whether one configuration (nq,) was given."""
    q = np.asarray(q, dtype=float)
    return (q[None], True) if q.ndim == 1 else (q, False)


def oriented_left_null_space(matrix: np.ndarray) -> np.ndarray:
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


def tangent_maps(robot: RobotModel, states: FrameStates) -> tuple[np.ndarray, np.ndarray]:
    r"""The inverse of the inverse kinematics' Jacobian S (unknown columns) and :math:`\Phi = dq/d(X, \zeta)`.

    With C = [K; T] (loop and task rows), :math:`C \Phi = [0, 0; I, 0]` and the redundant rows
    of :math:`\Phi` are :math:`[0, I]`. Cached in the model's data for the last ``states``.

    Returns:
        S^-1, shape (N, unknown, unknown), and Phi, shape (N, nv, m + redundancy).

    Raises:
        numpy.linalg.LinAlgError: At a type-I singularity.
    """
    data = robot.data
    if data.maps is None or data.maps[0] is not states:
        inverse, maps, regular = map_kernels.tangent_maps(
            np.ascontiguousarray(data.equations.system(states)[1]), robot.layout.unknown_v, robot.redundant_v,
            len(robot.task_coordinates))
        if not regular:
            raise np.linalg.LinAlgError("singular inverse-kinematics Jacobian (type-I singularity)")
        data.maps = (states, inverse, maps)
    return data.maps[1], data.maps[2]


def velocity_maps(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """See :meth:`RobotModel.velocity_maps`."""
    configurations, single = batch(q)
    maps = tangent_maps(robot, robot.data.states(configurations))[1]
    m = len(robot.task_coordinates)
    return (maps[0, :, :m], maps[0, :, m:]) if single else (maps[:, :, :m], maps[:, :, m:])


def split_columns(robot: RobotModel, loops: np.ndarray, task: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """End-effector, actuated and passive blocks (K_x, K_a, K_p) of the constraint systems (N, ...)."""
    layout = robot.layout
    if layout.task_columns is not None:
        return (loops[:, :, layout.task_columns] * layout.task_signs, loops[:, :, robot.actuated_v],
                loops[:, :, layout.elimination_v])
    m = len(robot.task_coordinates)
    stacked = np.concatenate([loops, task], axis=1)
    end_effector = np.zeros((len(loops), stacked.shape[1], m))
    end_effector[:, loops.shape[1]:] = -np.eye(m)
    return end_effector, stacked[:, :, robot.actuated_v], stacked[:, :, layout.passive_v]


def singularity_matrices(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """See :meth:`RobotModel.singularity_matrices`."""
    configurations, single = batch(q)
    data = robot.data
    states = data.states(configurations)
    end_effector, actuated, passive = split_columns(robot, data.equations.loop_terms(states)[1],
                                                    data.equations.task_terms(states)[1])
    null = np.swapaxes(oriented_left_null_space(passive), 1, 2)
    a_matrix, b_matrix = null @ end_effector, -(null @ actuated)
    return (a_matrix[0], b_matrix[0]) if single else (a_matrix, b_matrix)


def singularity_indicators(robot: RobotModel, q: np.ndarray) -> dict[str, np.ndarray | float]:
    """See :meth:`RobotModel.singularity_indicators`."""
    configurations, single = batch(q)
    a_matrix, b_matrix = singularity_matrices(robot, configurations)
    sa = np.linalg.svd(a_matrix, compute_uv=False)
    sb = np.linalg.svd(b_matrix, compute_uv=False)
    regular = sa[:, -1] > 0
    sigma_j = np.zeros(len(configurations))
    if regular.any():
        sigma_j[regular] = np.linalg.svd(np.linalg.solve(a_matrix[regular], b_matrix[regular]),
                                         compute_uv=False)[:, -1]
    values = {"type2": sa[:, -1] / sa[:, 0], "type1": sb[:, -1] / sb[:, 0],
              "det_a": np.linalg.det(a_matrix), "sigma_j": sigma_j}
    return {key: float(value[0]) for key, value in values.items()} if single else values


def redundancy_derivatives(robot: RobotModel, q: np.ndarray, curvatures: bool | int) -> RedundancyDerivatives:
    """See :meth:`RobotModel.redundancy_derivatives`."""
    configurations, single = batch(q)
    data, layout = robot.data, robot.layout
    states = data.states(configurations)
    inverse, maps = tangent_maps(robot, states)
    tangents = maps[:, :, len(robot.task_coordinates):]
    d_loops, d_task = data.equations.jacobian_variation(data.tree, states, np.swapaxes(tangents, 1, 2))
    count = 0 if not curvatures else len(configurations) if curvatures is True else int(curvatures)
    jacobian, derivatives, second, regular = map_kernels.redundancy_derivatives(
        inverse, maps, np.ascontiguousarray(d_loops), np.ascontiguousarray(d_task), layout.unknown_v, layout.other_rows,
        robot.actuated_v[layout.other_actuators], layout.other_actuators, layout.redundant_actuators, count)
    if not regular:
        raise np.linalg.LinAlgError("singular forward-kinematics Jacobian (type-II singularity)")
    if single:
        return RedundancyDerivatives(jacobian[0], derivatives[0], tangents[0], second[0] if curvatures else None)
    return RedundancyDerivatives(jacobian, derivatives, tangents, second if curvatures else None)
