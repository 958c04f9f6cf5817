r"""Yoshikawa's manipulability of the task Jacobian, as a logarithm.

.. math:: H = \log w, \qquad w = \sqrt{\det(J_L J_L^T)},

with :math:`J_L` the Jacobian J = A^-1 B (task velocities from actuator velocities) whose rows of
angular task coordinates are multiplied by the task's characteristic length L (as H1 does,
docs/spatial.md), so that w is in units of L's metres. The logarithm keeps the scale of w out of
the weights, and tends to :math:`-\infty` at a singularity. With :math:`G = J_L J_L^T`,
:math:`\partial H/\partial \zeta_k = \mathrm{tr}(G^{-1}\, \partial J_L/\partial\zeta_k\, J_L^T)`,
from the exact dJ/dzeta of :meth:`redres.model.RobotModel.redundancy_derivatives`.
"""

from __future__ import annotations

import numpy as np

from .cost import COSTS, Cost
from .point import KinematicPoints


@COSTS.register("manipulability")
class Manipulability(Cost):
    """log of sqrt(det(J J^T)), angles' rows of J weighed by the characteristic length."""

    def evaluate(self, points: KinematicPoints) -> tuple[np.ndarray, np.ndarray]:
        weights = points.robot.equations.task.weights[:, None]
        jacobian = weights * points.jacobian                                   # (N, m, a)
        derivatives = weights * points.jacobian_derivatives                    # (N, r, m, a)
        gram = jacobian @ np.swapaxes(jacobian, 1, 2)                          # (N, m, m)
        sign, log_det = np.linalg.slogdet(gram)
        regular = sign > 0
        safe = np.where(regular[:, None, None], gram, np.eye(gram.shape[1]))
        # tr(G^-1 dJ_k J^T) = sum over (i, j) of (G^-1 J)_{ij} dJ_k{ij}
        projected = np.linalg.solve(safe, jacobian)                            # G^-1 J, (N, m, a)
        gradient = np.einsum("nij,nkij->nk", projected, derivatives)
        return (np.where(regular, 0.5 * log_det, -np.inf),
                np.where(regular[:, None], gradient, 0.0))
