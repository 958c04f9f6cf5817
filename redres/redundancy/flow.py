"""The gradient flow's evaluations: inverse kinematics and H along task poses, all at once.

:class:`Flow` evaluates, at redundant values zeta of a set of task poses, the inverse kinematics,
H, its gradient and (by forward differences of the exact gradient) its Hessian in one batched call
each; :func:`moved` moves closed configurations along the self-motion to second order, the start of
the next evaluation's inverse kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..costs.cost import Cost
from ..costs.point import KinematicPoints
from ..exceptions import RedresError
from ..model.robot_model import RobotModel
from .interpolation import interpolate

HESSIAN_STEP = 1e-6  # [m or rad] finite-difference step of the Hessian


class StepFailed(RedresError):
    """No BDF solution was found on a grid (from the given start)."""


class Maps(NamedTuple):
    """The inverse kinematics' derivatives at K closed configurations."""

    pose: np.ndarray
    """dq/dX, shape (K, nv, m)."""
    redundant: np.ndarray
    """V = dq/dzeta at fixed pose, shape (K, nv, Nr)."""
    curvature: np.ndarray
    """W = d^2 q/dzeta_i dzeta_j at fixed pose, shape (K, nv, Nr, Nr)."""

    @staticmethod
    def at(robot: RobotModel, q: np.ndarray) -> Maps:
        """The maps at closed configurations ``q`` (K, nq)."""
        pose, redundant = robot.velocity_maps(q)
        return Maps(pose, redundant, KinematicPoints(robot, q, curved=len(q)).curvatures)

    @staticmethod
    def stacked(parts: list[Maps | None]) -> Maps | None:
        """The maps of consecutive sets of configurations, None if one is unknown."""
        if any(part is None for part in parts):
            return None
        return Maps(*(np.concatenate(columns) for columns in zip(*parts)))

    def interpolated(self, times: np.ndarray, known: np.ndarray) -> Maps:
        """The maps, known at ``known`` times, linearly interpolated at ``times``."""
        return Maps(*(interpolate(times, known, part) for part in self))


@dataclass
class Grid:
    """The BDF solution on the steps ``rows`` of a time grid (after its fixed history)."""

    rows: np.ndarray
    zeta: np.ndarray
    q: np.ndarray
    values: np.ndarray
    gradients: np.ndarray
    hessians: np.ndarray
    iterations: int
    residual: float
    errors: np.ndarray
    """Local error estimate of each step [m or rad], shape (K,)."""
    maps: Maps | None = None
    """The inverse kinematics' derivatives at the steps' configurations, if known."""


class Evaluation(NamedTuple):
    """Inverse kinematics and H at K redundant values (see :meth:`Flow.solve`)."""

    q: np.ndarray
    """Closed configurations (K, nq)."""
    reached: np.ndarray
    """Whether each pose was reached with H finite (K,)."""
    values: np.ndarray
    """H (K,); -inf where not reached."""
    gradients: np.ndarray
    """grad H (K, Nr)."""
    hessians: np.ndarray | None
    """Hessians of H (K, Nr, Nr) if asked for (None if not, or where a step is singular)."""
    maps: Maps | None
    """The inverse kinematics' derivatives at q, where all K were reached, else None."""


class Flow:
    """H and its gradient along a set of task poses, evaluated at all of them at once."""

    def __init__(self, robot: RobotModel, cost: Cost, poses: np.ndarray, times: np.ndarray,
                 mode: tuple[int, ...]):
        self.robot, self.cost, self.poses, self.times, self.mode = robot, cost, poses, times, mode
        self.rates = np.gradient(poses, times, axis=0) if len(times) > 1 else np.zeros_like(poses)
        """Task velocities [m/s, rad/s], shape like ``poses``."""

    def solve(self, zeta: np.ndarray, q_guess: np.ndarray, rows: np.ndarray | None = None,
              with_hessians: bool = False) -> Evaluation:
        """Inverse kinematics and H at redundant values ``zeta`` (K, Nr) of the poses ``rows``.

        Args:
            q_guess: Starts of the inverse kinematics (K, nq), e.g. from :func:`moved`.
            with_hessians: Also the Hessians, in the same batched cost evaluation.
        """
        rows = np.arange(len(self.poses)) if rows is None else rows
        q, reached = self.robot.solve_inverse_kinematics(self.poses[rows], zeta, q_guess, self.mode)
        values = np.full(len(rows), -np.inf)
        gradients = np.zeros_like(zeta)
        hessians = np.zeros(zeta.shape + zeta.shape[1:]) if with_hessians else None
        maps = None
        if reached.any():
            points = q[reached]
            count = len(points)
            try:
                stacked = np.vstack([points, self._shifted(points)]) if with_hessians else points
                at = KinematicPoints(self.robot, stacked, curved=count)
                all_values, all_gradients = self.cost.evaluate(at)
                values[reached], gradients[reached] = all_values[:count], all_gradients[:count]
                if hessians is not None:
                    hessians[reached] = self._differences(all_gradients[:count], all_gradients[count:])
                if reached.all():
                    pose_maps, redundant_maps = self.robot.velocity_maps(stacked)  # as the cost's: cached
                    maps = Maps(pose_maps[:count], redundant_maps[:count], at.curvatures)
            except np.linalg.LinAlgError:  # a step exactly at a singularity: find it, one step at a time
                hessians = None
                for k in np.flatnonzero(reached):
                    try:
                        value, gradient = self.cost.evaluate(KinematicPoints(self.robot, q[k]))
                        values[k], gradients[k] = value[0], gradient[0]
                    except np.linalg.LinAlgError:
                        continue
        return Evaluation(q, reached & np.isfinite(values), values, gradients, hessians, maps)

    def hessians(self, q: np.ndarray, gradients: np.ndarray) -> np.ndarray:
        """Hessians of H in zeta (K, Nr, Nr), by forward differences of the exact gradient."""
        _, shifted_gradients = self.cost.evaluate(KinematicPoints(self.robot, self._shifted(q)))
        return self._differences(gradients, shifted_gradients)

    def _shifted(self, q: np.ndarray) -> np.ndarray:
        """The configurations at zeta + eps e_j, q + eps dq/dzeta_j (closed to O(eps^2)), (K * Nr, nq)."""
        tangents = self.robot.velocity_maps(q)[1]  # (K, nv, Nr)
        count, nr = len(q), tangents.shape[2]
        return self.robot.integrate(np.repeat(q, nr, axis=0),
                                    HESSIAN_STEP * np.swapaxes(tangents, 1, 2).reshape(count * nr, -1))

    @staticmethod
    def _differences(gradients: np.ndarray, shifted_gradients: np.ndarray) -> np.ndarray:
        """Symmetrised forward-difference Hessians from the gradients at q and at :meth:`_shifted`."""
        count, nr = gradients.shape
        hessians = (shifted_gradients.reshape(count, nr, nr) - gradients[:, None, :]) / HESSIAN_STEP
        return 0.5 * (hessians + np.swapaxes(hessians, 1, 2))

    def fail(self, rows: np.ndarray, reached: np.ndarray, zeta: np.ndarray) -> StepFailed:
        """The error for the first step not reached (unreachable pose or H = -inf)."""
        first = int(np.flatnonzero(~reached)[0])
        time = float(self.times[rows[first]])
        return StepFailed(
            f"gradient projection left the admissible set of the cost or the reach at t = {time:.4f} s "
            f"(zeta = {np.array2string(zeta[first], precision=4)}); lower the weights")


def moved(robot: RobotModel, q: np.ndarray, delta: np.ndarray, maps: Maps | None = None) -> np.ndarray:
    """Closed configurations ``q`` (K, nq) moved by ``delta`` (K, Nr) along the self-motion at fixed pose:
    q + V delta + W[delta, delta] / 2 with the ``maps`` at q (off by O(|delta|^3)), else
    q + V delta (O(|delta|^2))."""
    if maps is None:
        step = np.einsum("kvj,kj->kv", robot.velocity_maps(q)[1], delta)
    else:
        step = np.einsum("kvj,kj->kv", maps.redundant + 0.5 * np.einsum("kvij,kj->kvi", maps.curvature, delta), delta)
    return robot.integrate(q, step)
