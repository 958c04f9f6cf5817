"""The stage box-QP of the DDP backward pass: ``min 1/2 u^T H u + g^T u, lower <= u <= upper``.

With diagonal weights the Hessian of every stage is diagonal (one entry per actuator), so the
QP separates into Nr one-dimensional QPs whose exact solution is a clamp:
:class:`ClampBoxQP`, the default. :class:`ProxsuiteBoxQP` solves the same stage as one
Nr-dimensional box QP with proxsuite's dense solver; it gives the same answer (the tests
check this) at ~50x the cost, and is what a non-diagonal Hessian would need.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from redres._typing import Vector
from redres.exceptions import QPSubproblemFailed

_PROXSUITE_INF = 1e20


class StageBoxQP(Protocol):
    """A solver of the stage box QP with diagonal Hessian ``diag(h)``."""

    def solve(self, h: Vector, g: Vector, lower: Vector, upper: Vector,
              stage: int) -> tuple[np.ndarray, np.ndarray]:
        """Solve one stage and return its active set (the DDP needs no more).

        Args:
            h: Hessian diagonal, shape (Nr,), > 0.
            g: Gradient, shape (Nr,).
            lower: Lower bounds, shape (Nr,) (``-inf`` allowed).
            upper: Upper bounds, shape (Nr,), >= lower.
            stage: Stage index, for error messages.

        Returns:
            ``(on_upper, on_lower)``: bool masks, shape (Nr,), of the components that rest on
            their upper / lower bound at the minimiser.
        """


class ClampBoxQP:
    """Exact solution of the separable stage QP: the minimiser is the unconstrained one,
    ``-g/h``, clamped to the box, so a component is active iff ``-g/h`` lies outside."""

    def solve(self, h: Vector, g: Vector, lower: Vector, upper: Vector,
              stage: int) -> tuple[np.ndarray, np.ndarray]:
        """See :meth:`StageBoxQP.solve`."""
        free = -g / h
        return free > upper, free < lower


class ProxsuiteBoxQP:
    """The stage QP as one Nr-dimensional box QP solved by ``proxsuite.proxqp.dense``.

    Args:
        dim: Number of inputs (actuators).
        eps_abs: Absolute accuracy of proxsuite.
    """

    def __init__(self, dim: int, eps_abs: float = 1e-12):
        import proxsuite  # here: a plan that never falls back to proxsuite does not import it

        self._qp = proxsuite.proxqp.dense.QP(dim, 0, 0, box_constraints=True)
        self._solved = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        self._qp.settings.eps_abs = eps_abs
        self._qp.settings.eps_rel = 0.0
        self._qp.settings.verbose = False
        self._initialised = False

    def solve(self, h: Vector, g: Vector, lower: Vector, upper: Vector,
              stage: int) -> tuple[np.ndarray, np.ndarray]:
        """See :meth:`StageBoxQP.solve`; a component is active where its multiplier is not 0.

        Raises:
            QPSubproblemFailed: proxsuite did not solve the stage.
        """
        lo = np.maximum(lower, -_PROXSUITE_INF)
        up = np.minimum(upper, _PROXSUITE_INF)
        args = (np.diag(h), g, None, None, None, None, None, lo, up)
        if self._initialised:
            self._qp.update(*args)
        else:
            self._qp.init(*args)
            self._initialised = True
        self._qp.solve()
        res = self._qp.results
        if res.info.status != self._solved:
            raise QPSubproblemFailed(f"proxsuite stage box QP at stage {stage}: "
                                     f"{res.info.status}", stage=stage)
        mult = res.z[-len(h):]
        return mult > 0, mult < 0
