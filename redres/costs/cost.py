r"""Costs H(zeta) of the redundancy resolution and their registry.

A cost measures, at a fixed end-effector pose, how good the redundant joints' values
are; the gradient projection climbs its gradient (eq. 10). Extend redres with a cost by
subclassing :class:`Cost` and registering it::

    @COSTS.register("my_cost")
    class MyCost(Cost):
        def evaluate(self, points):
            return values, gradients  # shapes (N,) and (N, redundancy)

Costs are evaluated at N configurations at once (a whole trajectory): write them with
numpy operations over the leading axis.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..exceptions import ConfigError, CostNotFound
from ..model.robot_model import RobotModel
from ..registry import Registry
from .point import KinematicPoints

COSTS: Registry[type[Cost]] = Registry("cost", CostNotFound, name_attribute="name")
"""Registered cost classes by name; registering a class sets its ``name``."""


class Cost(ABC):
    """A function H(zeta) at fixed pose, to be maximised, differentiable but on its kinks (:meth:`kink`).

    Args:
        robot: The robot the cost is bound to (costs read metadata from it).
        **options: Cost-specific options (from the TOML config).

    Raises:
        ConfigError: For an unknown option.
    """

    name = "cost"
    """The cost's name: set by ``@COSTS.register(name)``."""

    def __init__(self, robot: RobotModel, **options):
        if options:
            raise ConfigError(f"cost {self.name!r} takes no options {sorted(options)}")
        self.robot = robot

    @abstractmethod
    def evaluate(self, points: KinematicPoints) -> tuple[np.ndarray, np.ndarray]:
        """Values (N,) and gradients with respect to the redundant joints (N, redundancy).

        A value of -inf (with any gradient) marks an inadmissible point.
        """

    def kink(self, points: KinematicPoints) -> str:
        """Why the cost is not differentiable at (or within round-off of) the first point, or "".

        Costs that are a maximum over smooth branches override it (see
        :class:`~redres.costs.jacobian_isotropy.JacobianIsotropy`); the default is
        differentiable everywhere.
        """
        return ""


class WeightedSum(Cost):
    """H = sum_k c_k H_k (eq. 23).

    Args:
        terms: (weight, cost) pairs; weights must be finite and >= 0.

    Raises:
        ConfigError: For a negative or non-finite weight.
    """

    name = "weighted_sum"

    def __init__(self, terms: list[tuple[float, Cost]]):
        for weight, cost in terms:
            if not np.isfinite(weight) or weight < 0:
                raise ConfigError(f"weight of cost {cost.name!r} must be finite and >= 0, got {weight}")
        self.terms = terms

    def evaluate(self, points: KinematicPoints) -> tuple[np.ndarray, np.ndarray]:
        total, gradient = np.zeros(len(points)), np.zeros(points.redundant.shape)
        for weight, cost in self.terms:
            if weight == 0.0:
                continue
            value, term_gradient = cost.evaluate(points)
            total += weight * value
            gradient += weight * term_gradient
        return total, gradient

    def kink(self, points: KinematicPoints) -> str:
        """The kinks of the weighted terms at the first point, each named by its cost."""
        kinks = ((cost.name, cost.kink(points)) for weight, cost in self.terms if weight != 0.0)
        return "; ".join(f"{name}: {kink}" for name, kink in kinks if kink)

    def values(self, points: KinematicPoints) -> dict[str, np.ndarray]:
        """Each term's unweighted values (N,), by cost name."""
        return {cost.name: cost.evaluate(points)[0] for _, cost in self.terms}


def build_cost(robot: RobotModel, weights: dict[str, float], options: dict[str, dict] | None = None) -> WeightedSum:
    """The weighted sum of registered costs ``{name: weight}`` bound to ``robot``.

    Raises:
        CostNotFound: An unknown cost name (the message lists the known ones).
        ConfigError: A bad weight or option.
    """
    options = options or {}
    terms = []
    for name, weight in weights.items():
        try:
            weight = float(weight)
        except (TypeError, ValueError):
            raise ConfigError(f"weight of cost {name!r} is not a number: {weight!r}") from None
        terms.append((weight, COSTS.get(name)(robot, **options.get(name, {}))))
    return WeightedSum(terms)
