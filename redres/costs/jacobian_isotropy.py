r"""H1 (eq. 19): reward a well-conditioned closed-chain Jacobian.

.. math:: H_1 = -\frac{\sigma_1(J)}{\sigma_2(J) \cdots \sigma_m(J)} = -\frac{\lambda_1(G)}{\sqrt{\det G}},
   \qquad G = J J^T,

which is the paper's :math:`-\sigma_1/(\sigma_2\sigma_3)` for a 3-DOF task (the
:math:`\lambda_k = \sigma_k^2` are the eigenvalues of G). It tends to :math:`-\infty` at a
singularity of J and is largest when the singular values are close. With :math:`u_1`
the top eigenvector of G and :math:`dG = dJ\,J^T + J\,dJ^T`,
:math:`d\lambda_1 = 2 u_1^T dJ\, J^T u_1` and :math:`d \log\det G = 2\,\mathrm{tr}(G^{-1} dJ\, J^T)`,
with the exact dJ/dzeta of :meth:`redres.model.RobotModel.redundancy_derivatives`.
Mixed units: J's rows of angular task coordinates are multiplied by the task's characteristic
length L [m] (``<task characteristic_length=...>``, 1 m by default), so that H1 weighs a
rotation rate of 1 rad/s like a speed of L m/s (docs/spatial.md).
The eigenvalues of G carry the square of J's condition number: H1 keeps about
16 - 2 log10(cond J) significant digits (14 on the 3PRRR's pick-and-place).
Each configuration is one compiled loop, G's eigen-decomposition by Jacobi rotations (numpy's
batched ``eigh`` costs ~1 us per small matrix, and calling LAPACK from numba per matrix more).
"""

from __future__ import annotations

import numpy as np

from .._compiled import compiled
from ..model.map_kernels import multiply
from .cost import COSTS, Cost
from .point import KinematicPoints

_EPSILON = float(np.finfo(float).eps)

KINK_GAP = 1e-3
"""Relative gap (lambda_1 - lambda_2) / lambda_1 of the top eigenvalues of J J^T below which
H1 counts as at its kink: where they meet, lambda_1 switches eigenvector and H1 is not
differentiable (a ridge, which maximising H1, the isotropy of J, tends to seek)."""


@COSTS.register("jacobian_isotropy")
class JacobianIsotropy(Cost):
    """H1: minus the largest singular value of J over the product of the others."""

    def evaluate(self, points: KinematicPoints) -> tuple[np.ndarray, np.ndarray]:
        weights = points.robot.equations.task.weights[:, None]  # angles' rows times the characteristic length
        return _isotropy(np.ascontiguousarray(weights * points.jacobian),
                         np.ascontiguousarray(weights * points.jacobian_derivatives))

    def kink(self, points: KinematicPoints) -> str:
        """Non-empty where the two largest singular values of J meet (within :data:`KINK_GAP`)."""
        singular = np.linalg.svd(points.jacobian[0], compute_uv=False)
        if len(singular) < 2 or singular[0] == 0.0 or (singular[0]**2 - singular[1]**2) / singular[0]**2 >= KINK_GAP:
            return ""
        return f"the two largest singular values of J meet ({singular[0]:.6g} and {singular[1]:.6g})"


@compiled
def _isotropy(jacobians: np.ndarray, derivatives: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """H1 (N,) and its gradient (N, Nr) from J (N, m, actuators) and dJ/dzeta (N, Nr, m, actuators);
    -inf (gradient 0) where J J^T is singular. With W = u1 (J^T u1)^T / lambda_1 - G^-1 J / 2,
    dH1/dzeta_j = 2 H1 sum_ab dJ_j[a, b] W[a, b]."""
    count, nr, m, actuators = derivatives.shape
    values = np.empty(count)
    gradients = np.zeros((count, nr))
    weights, projected = np.empty((m, actuators)), np.empty((m, actuators))  # W and U^T J
    gram, vectors, eigenvalues = np.empty((m, m)), np.empty((m, m)), np.empty(m)
    for k in range(count):
        jacobian = jacobians[k]
        multiply(jacobian, jacobian.T, 1.0, gram)
        symmetric_eigen(gram, eigenvalues, vectors)
        if not eigenvalues[0] > 0.0:
            values[k] = -np.inf
            continue
        value = -eigenvalues[m - 1] / np.sqrt(np.prod(eigenvalues))
        values[k] = value
        multiply(vectors.T, jacobian, 1.0, projected)
        for a in range(m):
            for b in range(actuators):
                inverse = 0.0  # (G^-1 J)[a, b] = sum_e U[a, e] (U^T J)[e, b] / lambda_e
                for e in range(m):
                    inverse += vectors[a, e] * projected[e, b] / eigenvalues[e]
                # u1 (J^T u1)^T, with (J^T u1)[b] = (U^T J)[m - 1, b]
                weights[a, b] = vectors[a, m - 1] * projected[m - 1, b] / eigenvalues[m - 1] - 0.5 * inverse
        for j in range(nr):
            total = 0.0
            for a in range(m):
                for b in range(actuators):
                    total += derivatives[k, j, a, b] * weights[a, b]
            gradients[k, j] = 2.0 * value * total
    return values, gradients


@compiled
def symmetric_eigen(matrix: np.ndarray, eigenvalues: np.ndarray, vectors: np.ndarray) -> None:
    """Eigenvalues (ascending) and orthonormal eigenvectors (columns) of a small symmetric matrix,
    by cyclic Jacobi rotations (``matrix`` is overwritten). Jacobi is accurate to rounding relative
    to each eigenvalue's size; a 3 x 3 takes 3-5 sweeps (the 3PRRR's: 3-4, counting the last,
    which finds nothing left to rotate)."""
    m = matrix.shape[0]
    vectors[:] = 0.0
    for i in range(m):
        vectors[i, i] = 1.0
    for _ in range(60):
        rotated = False
        for p in range(m - 1):
            for q in range(p + 1, m):
                off = matrix[p, q]
                # negligible against both diagonal entries (Demmel and Veselic's test, which keeps each
                # eigenvalue to rounding relative to its own size); a smaller bound would chase rounding
                if abs(off) <= _EPSILON * np.sqrt(abs(matrix[p, p] * matrix[q, q])) or off == 0.0:
                    matrix[p, q] = matrix[q, p] = 0.0
                    continue
                rotated = True
                theta = (matrix[q, q] - matrix[p, p]) / (2.0 * off)
                tangent = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + np.sqrt(theta * theta + 1.0))
                cosine = 1.0 / np.sqrt(tangent * tangent + 1.0)
                sine = tangent * cosine
                matrix[p, p] -= tangent * off  # the rotation that zeroes (p, q), kept symmetric
                matrix[q, q] += tangent * off
                matrix[p, q] = matrix[q, p] = 0.0
                for k in range(m):
                    if k != p and k != q:
                        kp, kq = matrix[k, p], matrix[k, q]
                        matrix[k, p] = matrix[p, k] = cosine * kp - sine * kq
                        matrix[k, q] = matrix[q, k] = sine * kp + cosine * kq
                for k in range(m):
                    kp, kq = vectors[k, p], vectors[k, q]
                    vectors[k, p], vectors[k, q] = cosine * kp - sine * kq, sine * kp + cosine * kq
        if not rotated:
            break
    for i in range(m):
        eigenvalues[i] = matrix[i, i]
    for i in range(m):  # sort ascending, the vectors along
        smallest = i
        for j in range(i + 1, m):
            if eigenvalues[j] < eigenvalues[smallest]:
                smallest = j
        if smallest != i:
            eigenvalues[i], eigenvalues[smallest] = eigenvalues[smallest], eigenvalues[i]
            for k in range(m):
                vectors[k, i], vectors[k, smallest] = vectors[k, smallest], vectors[k, i]
