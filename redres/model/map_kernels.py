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
def _invert(matrix: np.ndarray, out: np.ndarray) -> bool:
    """``out`` = the inverse of a square ``matrix`` (Gauss-Jordan, partial pivoting); False if singular."""
    n = matrix.shape[0]
    work = matrix.copy()
    out[:] = 0.0
    for i in range(n):
        out[i, i] = 1.0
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
                out[j, c], out[pivot, c] = out[pivot, c], out[j, c]
        scale = 1.0 / work[j, j]
        for c in range(n):
            work[j, c] *= scale
            out[j, c] *= scale
        for i in range(n):
            factor = work[i, j]
            if i != j and factor != 0.0:
                for c in range(n):
                    work[i, c] -= factor * work[j, c]
                    out[i, c] -= factor * out[j, c]
    return True


@compiled
def newton_steps(matrices: np.ndarray, residuals: np.ndarray) -> np.ndarray:
    """Steps -A^-1 r for square systems A (N, n, n) and residuals r (N, n) (LU, partial pivoting),
    shape (N, n); all inf where A is singular."""
    count, n = residuals.shape
    steps = np.empty((count, n))
    work = np.empty((n, n))
    for k in range(count):
        work[:] = matrices[k]
        x = steps[k]
        for r in range(n):
            x[r] = -residuals[k, r]
        regular = True
        for j in range(n):
            pivot = j
            for i in range(j + 1, n):
                if abs(work[i, j]) > abs(work[pivot, j]):
                    pivot = i
            if work[pivot, j] == 0.0:
                regular = False
                break
            if pivot != j:
                for c in range(n):
                    work[j, c], work[pivot, c] = work[pivot, c], work[j, c]
                x[j], x[pivot] = x[pivot], x[j]
            for i in range(j + 1, n):
                factor = work[i, j] / work[j, j]
                if factor != 0.0:
                    for c in range(j + 1, n):
                        work[i, c] -= factor * work[j, c]
                    x[i] -= factor * x[j]
        if not regular:
            x[:] = np.inf
            continue
        for j in range(n - 1, -1, -1):
            value = x[j]
            for c in range(j + 1, n):
                value -= work[j, c] * x[c]
            x[j] = value / work[j, j]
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
        for r in range(rows):
            for c in range(m + nr):
                value = 0.0
                for s in range(rows):
                    value += inverses[k, r, s] * right[s, c]
                maps[k, unknown_v[r], c] = value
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
    p_matrix = np.empty((m, m))
    j_theta = np.empty((m, m))
    moved = np.empty((rows, columns))
    d_phi = np.empty((rows, columns))
    d_theta = np.empty((m, m))
    half = np.empty((m, m))
    for k in range(count):
        phi, inverse = maps[k], inverses[k]
        for a in range(m):
            for b in range(m):
                p_matrix[a, b] = phi[other_v[a], b]
        if not _invert(p_matrix, j_theta):
            return jacobians, derivatives, curvatures, False
        for a in range(m):
            for b in range(m):
                jacobians[k, a, others[b]] = j_theta[a, b]
            for j in range(nr):  # J_zeta = -J_theta Q
                value = 0.0
                for b in range(m):
                    value -= j_theta[a, b] * phi[other_v[b], m + j]
                jacobians[k, a, redundant[j]] = value
        for j in range(nr):
            d_c = variations[k, j]
            for r in range(rows):  # d Phi (unknown rows) = -S^-1 dC_j Phi
                for c in range(columns):
                    value = 0.0
                    for v in range(nv):
                        value += d_c[r, v] * phi[v, c]
                    moved[r, c] = value
            for r in range(rows):
                for c in range(columns):
                    value = 0.0
                    for s in range(rows):
                        value -= inverse[r, s] * moved[s, c]
                    d_phi[r, c] = value
            for a in range(m):  # dJ_theta = -J_theta dP J_theta
                for b in range(m):
                    value = 0.0
                    for c in range(m):
                        value += d_phi[other_rows[a], c] * j_theta[c, b]
                    half[a, b] = value
            for a in range(m):
                for b in range(m):
                    value = 0.0
                    for c in range(m):
                        value -= j_theta[a, c] * half[c, b]
                    d_theta[a, b] = value
                    derivatives[k, j, a, others[b]] = value
            for a in range(m):  # dJ_zeta = -(dJ_theta Q + J_theta dQ)
                for i in range(nr):
                    value = 0.0
                    for b in range(m):
                        value -= d_theta[a, b] * phi[other_v[b], m + i] + j_theta[a, b] * d_phi[other_rows[b], m + i]
                    derivatives[k, j, a, redundant[i]] = value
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
