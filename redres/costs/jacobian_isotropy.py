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
Each configuration is one compiled loop (:func:`~redres.costs.cost_kernels.isotropy`), G's
eigen-decomposition by Jacobi rotations.
"""

from __future__ import annotations

import numpy as np

from .cost import COSTS, Cost
from .cost_kernels import isotropy
from .point import KinematicPoints

KINK_GAP = 1e-3
"""Relative gap (lambda_1 - lambda_2) / lambda_1 of the top eigenvalues of J J^T below which
H1 counts as at its kink: where they meet, lambda_1 switches eigenvector and H1 is not
differentiable (a ridge, which maximising H1, the isotropy of J, tends to seek)."""


@COSTS.register("jacobian_isotropy")
class JacobianIsotropy(Cost):
    """H1: minus the largest singular value of J over the product of the others."""

    def evaluate(self, points: KinematicPoints) -> tuple[np.ndarray, np.ndarray]:
        weights = points.robot.equations.task.weights[:, None]  # angles' rows times the characteristic length
        return isotropy(weights * points.jacobian, weights * points.jacobian_derivatives)

    def kink(self, points: KinematicPoints) -> str:
        """Non-empty where the two largest singular values of J meet (within :data:`KINK_GAP`)."""
        singular = np.linalg.svd(points.jacobian[0], compute_uv=False)
        if len(singular) < 2 or singular[0] == 0.0 or (singular[0]**2 - singular[1]**2) / singular[0]**2 >= KINK_GAP:
            return ""
        return f"the two largest singular values of J meet ({singular[0]:.6g} and {singular[1]:.6g})"
