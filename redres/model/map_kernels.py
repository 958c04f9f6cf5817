"""Compiled loops of the inverse kinematics' linear algebra: Newton steps, tangent maps and
their derivatives in zeta.

The formulas are those of :meth:`~redres.model.robot_model.RobotModel.redundancy_derivatives`;
each configuration's small dense systems (9 x 9 for the 3PRRR) are solved in one loop
instead of one LAPACK call each. A matrix that is exactly singular (a zero pivot, as
LAPACK's ``getrf`` reports it) is reported, not raised: :func:`newton_steps` gives it an
infinite step, the others return ``False`` and their callers raise :class:`numpy.linalg.LinAlgError`, as
numpy's ``inv`` would.
"""

from __future__ import annotations

import numpy as np

from redres._compiled import compiled


@compiled
def solve_in_place(work: np.ndarray, right: np.ndarray) -> bool:
    """Gauss-Jordan elimination with partial pivoting: ``work`` (n, n) becomes I and ``right``
    (n, r) becomes work^-1 right; False (both then partly reduced) if work is singular."""
    n = work.shape[0]
    for j in range(n):
        pivot = j
        for i in range(j + 1, n):
            if abs(work[i, j]) > abs(work[pivot, j]):
                pivot = i
        if work[pivot, j] == 0.0:
            return False
        if pivot != j:
            for c in range(n):
                work[j, c], work[pivot, c] = work[pivot, c], work[j, c]
            for c in range(right.shape[1]):
                right[j, c], right[pivot, c] = right[pivot, c], right[j, c]
        scale = 1.0 / work[j, j]
        for c in range(n):
            work[j, c] *= scale
        for c in range(right.shape[1]):
            right[j, c] *= scale
        for i in range(n):
            factor = work[i, j]
            if i != j and factor != 0.0:
                for c in range(n):
                    work[i, c] -= factor * work[j, c]
                for c in range(right.shape[1]):
                    right[i, c] -= factor * right[j, c]
    return True


@compiled
def _invert(matrix: np.ndarray, out: np.ndarray) -> bool:
    """``out`` = the inverse of a square ``matrix``; False if it is singular."""
    out[:] = 0.0
    for i in range(matrix.shape[0]):
        out[i, i] = 1.0
    return solve_in_place(matrix.copy(), out)


@compiled
def multiply(a: np.ndarray, b: np.ndarray, scale: float, out: np.ndarray) -> None:
    """out = scale a b for matrices a (r, s) and b (s, c)."""
    for i in range(a.shape[0]):
        for j in range(b.shape[1]):
            value = 0.0
            for k in range(a.shape[1]):
                value += a[i, k] * b[k, j]
            out[i, j] = scale * value


@compiled
def _gather_rows(matrix: np.ndarray, rows: np.ndarray, first: np.ndarray, rest: np.ndarray) -> None:
    """The ``rows`` of ``matrix``, split into its first ``first.shape[1]`` columns and the rest."""
    split = first.shape[1]
    for a in range(rows.shape[0]):
        for c in range(split):
            first[a, c] = matrix[rows[a], c]
        for c in range(rest.shape[1]):
            rest[a, c] = matrix[rows[a], split + c]


@compiled
def newton_steps(matrices: np.ndarray, residuals: np.ndarray) -> np.ndarray:
    """Steps -A^-1 r for square systems A (N, n, n) and residuals r (N, n), shape (N, n); all inf
    where A is singular."""
    count, n = residuals.shape
    steps = np.empty((count, n))
    work = np.empty((n, n))
    for k in range(count):
        work[:] = matrices[k]
        step = steps[k].reshape((n, 1))  # a view
        step[:, 0] = -residuals[k]
        if not solve_in_place(work, step):
            steps[k] = np.inf
    return steps


@compiled
def tangent_maps(systems: np.ndarray, unknown_v: np.ndarray, redundant_v: np.ndarray,
                 m: int) -> tuple[np.ndarray, np.ndarray, bool]:
    r"""S^-1 and :math:`\Phi = dq/d(X, \zeta)` of constraint systems C = [K; T] (N, R, nv), task rows last.

    S is C's unknown columns (R of them); :math:`C \Phi = [0, 0; I, 0]` with the redundant rows
    of :math:`\Phi` equal to [0, I].

    Returns:
        S^-1 (N, R, R), :math:`\Phi` (N, nv, m + Nr), and False if some S is singular.
    """
    count, rows, nv = systems.shape
    nr = redundant_v.shape[0]
    inverses = np.empty((count, rows, rows))
    maps = np.zeros((count, nv, m + nr))
    unknown = np.empty((rows, rows))
    right = np.zeros((rows, m + nr))
    product = np.empty((rows, m + nr))
    for k in range(count):
        system = systems[k]
        for r in range(rows):
            for c in range(rows):
                unknown[r, c] = system[r, unknown_v[c]]
            for c in range(m):
                right[r, c] = 1.0 if r == rows - m + c else 0.0
            for j in range(nr):
                right[r, m + j] = -system[r, redundant_v[j]]
        if not _invert(unknown, inverses[k]):
            return inverses, maps, False
        multiply(inverses[k], right, 1.0, product)
        for r in range(rows):
            for c in range(m + nr):
                maps[k, unknown_v[r], c] = product[r, c]
        for j in range(nr):
            maps[k, redundant_v[j], m + j] = 1.0
    return inverses, maps, True


@compiled
def redundancy_derivatives(inverses: np.ndarray, maps: np.ndarray, variations: np.ndarray,
                           unknown_v: np.ndarray, other_rows: np.ndarray, other_v: np.ndarray,
                           others: np.ndarray, redundant: np.ndarray, curved: int
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    r"""J, dJ/dzeta and the curvatures W from :func:`tangent_maps` and the variations of C.

    Args:
        inverses, maps: S^-1 (N, R, R) and :math:`\Phi` (N, nv, m + Nr).
        variations: dC along each tangent :math:`v_j` (N, Nr, R, nv).
        unknown_v: The unknown velocity columns (R,); other_rows: the non-redundant actuators'
            places among them (m,); other_v: those actuators' velocity columns (m,).
        others, redundant: Actuator-order columns of the non-redundant and redundant actuators.
        curved: W for the first ``curved`` configurations.

    Returns:
        J (N, m, actuators), dJ (N, Nr, m, actuators), W (curved, nv, Nr, Nr) and False if some
        :math:`P = \partial\theta/\partial X` is singular.
    """
    count, nv, columns = maps.shape
    rows = inverses.shape[1]
    m, nr = others.shape[0], redundant.shape[0]
    actuators = m + nr
    jacobians = np.zeros((count, m, actuators))
    derivatives = np.zeros((count, nr, m, actuators))
    curvatures = np.zeros((curved, nv, nr, nr))
    p_matrix, q_matrix = np.empty((m, m)), np.empty((m, nr))  # P and Q: Phi's rows of the other actuators
    j_theta, j_zeta = np.empty((m, m)), np.empty((m, nr))
    moved, d_phi = np.empty((rows, columns)), np.empty((rows, columns))
    d_p, d_q = np.empty((m, m)), np.empty((m, nr))  # their derivatives: d Phi's rows of the other actuators
    half, d_theta = np.empty((m, m)), np.empty((m, m))
    d_zeta, d_zeta_part = np.empty((m, nr)), np.empty((m, nr))
    for k in range(count):
        phi, inverse = maps[k], inverses[k]
        _gather_rows(phi, other_v, p_matrix, q_matrix)
        if not _invert(p_matrix, j_theta):
            return jacobians, derivatives, curvatures, False
        multiply(j_theta, q_matrix, -1.0, j_zeta)  # J_zeta = -J_theta Q
        for a in range(m):
            for b in range(m):
                jacobians[k, a, others[b]] = j_theta[a, b]
            for i in range(nr):
                jacobians[k, a, redundant[i]] = j_zeta[a, i]
        for j in range(nr):
            multiply(variations[k, j], phi, 1.0, moved)  # d Phi (unknown rows) = -S^-1 dC_j Phi
            multiply(inverse, moved, -1.0, d_phi)
            _gather_rows(d_phi, other_rows, d_p, d_q)
            multiply(d_p, j_theta, 1.0, half)  # dJ_theta = -J_theta dP J_theta
            multiply(j_theta, half, -1.0, d_theta)
            multiply(d_theta, q_matrix, -1.0, d_zeta)  # dJ_zeta = -(dJ_theta Q + J_theta dQ)
            multiply(j_theta, d_q, -1.0, d_zeta_part)
            for a in range(m):
                for b in range(m):
                    derivatives[k, j, a, others[b]] = d_theta[a, b]
                for i in range(nr):
                    derivatives[k, j, a, redundant[i]] = d_zeta[a, i] + d_zeta_part[a, i]
            if k < curved:  # d V[., i] / dzeta_j on the unknown rows
                for r in range(rows):
                    for i in range(nr):
                        curvatures[k, unknown_v[r], i, j] = d_phi[r, m + i]
    for k in range(curved):  # symmetric in (i, j) up to rounding: symmetrised
        for v in range(nv):
            for i in range(nr):
                for j in range(i + 1, nr):
                    value = 0.5 * (curvatures[k, v, i, j] + curvatures[k, v, j, i])
                    curvatures[k, v, i, j] = curvatures[k, v, j, i] = value
    return jacobians, derivatives, curvatures, True
