r"""H1 (eq. 19): reward a well-conditioned closed-chain Jacobian.

.. math:: H_1 = -\frac{\sigma_1(J)}{\sigma_2(J) \cdots \sigma_m(J)} = -\frac{\lambda_1(G)}{\sqrt{\det G}},
   \qquad G = J J^T,

which is the paper's :math:`-\sigma_1/(\sigma_2\sigma_3)` for a 3-DOF task (the
:math:`\lambda_k = \sigma_k^2` are the eigenvalues of G). It tends to :math:`-\infty` at a
singularity of J and is largest when the singular values are close. With :math:`u_1`
the top eigenvector of G and :math:`dG = dJ\,J^T + J\,dJ^T`,
:math:`d\lambda_1 = 2 u_1^T dJ\, J^T u_1` and :math:`d \log\det G = 2\,\mathrm{tr}(G^{-1} dJ\, J^T)`,
with the exact dJ/dzeta of :meth:`redres.model.RobotModel.redundancy_derivatives`.
The eigenvalues of G carry the square of J's condition number: H1 keeps about
16 - 2 log10(cond J) significant digits (14 on the 3PRRR's pick-and-place).
"""

from __future__ import annotations

import numpy as np

from .cost import COSTS, Cost
from .point import KinematicPoints

KINK_GAP = 1e-3
"""Relative gap (lambda_1 - lambda_2) / lambda_1 of the top eigenvalues of J J^T below which
H1 counts as at its kink: where they meet, lambda_1 switches eigenvector and H1 is not
differentiable (a ridge, which maximising H1, the isotropy of J, tends to seek)."""


@COSTS.register("jacobian_isotropy")
class JacobianIsotropy(Cost):
    """H1: minus the largest singular value of J over the product of the others."""

    name = "jacobian_isotropy"

    def evaluate(self, points: KinematicPoints) -> tuple[np.ndarray, np.ndarray]:
        jacobian = points.jacobian
        eigenvalues, vectors = np.linalg.eigh(jacobian @ np.swapaxes(jacobian, 1, 2))
        admissible = eigenvalues[:, 0] > 0.0
        eigenvalues = np.where(admissible[:, None], eigenvalues, 1.0)
        value = -eigenvalues[:, -1] / np.sqrt(np.prod(eigenvalues, axis=1))
        top = vectors[:, :, -1]  # u_1, (N, m)
        inverse = (vectors / eigenvalues[:, None, :]) @ np.swapaxes(vectors, 1, 2)  # G^-1
        # dH1/dzeta_j = 2 H1 sum_ab dJ_j[a, b] W[a, b], W = u1 (J^T u1)^T / lambda_1 - G^-1 J / 2
        top_row = (top[:, None, :] @ jacobian)[:, 0]  # (J^T u1)^T, (N, actuators)
        weights = top[:, :, None] * top_row[:, None, :] / eigenvalues[:, -1, None, None] - 0.5 * inverse @ jacobian
        gradient = 2.0 * value[:, None] * np.sum(points.jacobian_derivatives * weights[:, None], axis=(2, 3))
        return np.where(admissible, value, -np.inf), np.where(admissible[:, None], gradient, 0.0)

    def kink(self, points: KinematicPoints) -> str:
        """Non-empty where the two largest singular values of J meet (within :data:`KINK_GAP`)."""
        singular = np.linalg.svd(points.jacobian[0], compute_uv=False)
        if len(singular) < 2 or singular[0] == 0.0 or (singular[0]**2 - singular[1]**2) / singular[0]**2 >= KINK_GAP:
            return ""
        return f"the two largest singular values of J meet ({singular[0]:.6g} and {singular[1]:.6g})"
