"""Robot-agnostic smoothing of a redundancy reference (paper eqs. 3-9).

:func:`smooth` turns a reference zeta_r of any number of actuators into a jerk-limited
motion: the DDP of :mod:`~redres.smoothing.ddp` warm-started by the exact banded
whole-horizon solve of :mod:`~redres.smoothing.banded_qp` (default), the banded solve
alone, or proxsuite's whole-horizon QP of :mod:`~redres.smoothing.horizon_qp`.
"""

from redres.smoothing.banded_qp import BandedQPSolution, solve_banded_qp
from redres.smoothing.ddp import DDPSolution, solve_ddp
from redres.smoothing.horizon_qp import HorizonQPSolution, solve_horizon_qp
from redres.smoothing.problem import HARD_TERMINAL_WEIGHT, Limits, SmoothingProblem, Trajectory, Weights
from redres.smoothing.smooth import SmoothingResult, smooth

__all__ = ["HARD_TERMINAL_WEIGHT", "BandedQPSolution", "DDPSolution", "HorizonQPSolution", "Limits",
           "SmoothingProblem", "SmoothingResult", "Trajectory", "Weights", "smooth", "solve_banded_qp",
           "solve_ddp", "solve_horizon_qp"]
