"""Costs H(zeta) for redundancy resolution: the registry, the paper's H1-H3, weighted sums."""

from . import (  # noqa: F401
    clearance,
    jacobian_isotropy,
    joint_limit_margin,
    link_distance,
    manipulability,
    self_clearance,
    stroke_barrier,
)
from .cost import COSTS, Cost, WeightedSum, build_cost
from .point import KinematicPoints

PAPER_WEIGHTS = {"jacobian_isotropy": 0.75, "link_distance": 75.0, "stroke_barrier": 0.025}
"""Table 2's c1, c2, c3 as printed, keyed by cost name (see the README on their units)."""

__all__ = ["COSTS", "PAPER_WEIGHTS", "Cost", "KinematicPoints", "WeightedSum", "build_cost"]
