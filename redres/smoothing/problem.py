"""The smoothing problem of the paper's eqs. 3-9: weights, limits, dynamics, cost.

State per redundant actuator ``x_k = [zeta, v, a]``, input ``u_k`` = jerk, explicit
Euler ``zeta+ = zeta + dt v``, ``v+ = v + dt a``, ``a+ = a + dt u`` from
``x_0 = (zeta_r(0), 0, 0)``. Cost

.. math::
    J = \\sum_{k<n} [c_r \\|\\zeta_r(k)-\\zeta(k)\\|^2 + c_a \\|a(k)\\|^2]
        + c_r \\|\\zeta_r(n)-\\zeta(n)\\|^2 + c_{fv}\\|v(n)\\|^2 + c_{fa}\\|a(n)\\|^2.

Weights are diagonal (a scalar or one value per actuator), so cost, dynamics and
limits separate per actuator. A terminal acceleration weight above
:data:`HARD_TERMINAL_WEIGHT` stands for the hard condition ``a(n) = 0`` and is treated
as that equality (the paper's ``c_fa = 1e16`` breaks double-precision Riccati
recursions: ``0.2 + 2e16`` rounds to ``2e16``).
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import TypeVar

import numpy as np

from redres._typing import Matrix, Vector
from redres.exceptions import ConfigError, InputError, NotWithinLimits, RedresError

HARD_TERMINAL_WEIGHT = 1e8
"""Terminal acceleration weights ``c_fa`` above this [cost]/[m/s^2]^2 mean ``a(n) = 0``
exactly. Terminal velocity weights ``c_fv`` above it are refused (no hard ``v(n) = 0``)."""

LIMIT_TOLERANCE = 1e-9
"""Absolute tolerance [SI] within which a plan is taken to hold a limit."""


@dataclass(frozen=True)
class Weights:
    """Weights of the smoothing cost (paper eqs. 3-4).

    Each field is a scalar or one value per redundant actuator, shape (Nr,).

    Attributes:
        cr: Tracking weight c_r [cost]/[m^2] (or [cost]/[rad^2]); must be > 0.
        ca: Acceleration weight c_a [cost]/[m/s^2]^2.
        cfv: Terminal velocity weight c_fv [cost]/[m/s]^2, at most 1e8.
        cfa: Terminal acceleration weight c_fa [cost]/[m/s^2]^2; above
            :data:`HARD_TERMINAL_WEIGHT` it is the hard condition a(n) = 0.
    """

    cr: float | Vector = 2000.0
    ca: float | Vector = 0.1
    cfv: float | Vector = 300.0
    cfa: float | Vector = 1e16

    @classmethod
    def paper(cls) -> Weights:
        """Return the weights of the paper's Table 2 (c_r 2000, c_a 0.1, c_fv 300, c_fa 1e16)."""
        return cls()


@dataclass(frozen=True)
class Limits:
    """Limits of the redundant actuators; ``None`` means unlimited.

    Attributes:
        jerk: Symmetric jerk bound [m/s^3], scalar or shape (Nr,), > 0 (inf: none).
        acceleration: Symmetric acceleration bound [m/s^2], scalar or (Nr,), > 0.
        velocity: Symmetric velocity bound [m/s], scalar or (Nr,), > 0.
        position: ``(lower, upper)`` [m], each scalar or (Nr,), lower < upper.
    """

    jerk: float | Vector | None = None
    acceleration: float | Vector | None = None
    velocity: float | Vector | None = None
    position: tuple[float | Vector, float | Vector] | None = None


_Settings = TypeVar("_Settings", "Weights", "Limits")


def _settings(value: object, kind: type[_Settings], name: str) -> _Settings:
    """A :class:`Weights` or :class:`Limits` from one, from a mapping of its fields (the others
    at their defaults), or from None (all defaults).

    Raises:
        ConfigError: An unknown field, or another type.
    """
    if value is None:
        return kind()
    if isinstance(value, kind):
        return value
    if isinstance(value, Mapping):
        known = [f.name for f in fields(kind)]
        unknown = sorted(str(key) for key in value if key not in known)
        if unknown:
            raise ConfigError(f"{name}: unknown fields {unknown}; known: {known}")
        return kind(**value)
    raise ConfigError(f"{name}: expected {kind.__name__}, a dict of its fields or None, got {type(value).__name__}")


def _is_number(value: object) -> bool:
    """A real number that is not a boolean."""
    return isinstance(value, (numbers.Real, np.number)) and not isinstance(value, (bool, np.bool_))


def _numbers(value: object, name: str, error: type[RedresError]) -> np.ndarray:
    """``value`` as a float array, if it holds real numbers only (no strings, booleans, None).

    Raises:
        error: Naming ``name``, what was expected and what was found.
    """
    arr = np.asarray(value, dtype=object) if not isinstance(value, np.ndarray) else value
    kinds = {type(v) for v in np.ravel(arr)} if arr.dtype == object else {arr.dtype.type}
    bad = [k for k in kinds if issubclass(k, (bool, np.bool_)) or not issubclass(k, (numbers.Real, np.number))
           or issubclass(k, (complex, np.complexfloating))]
    if bad or arr.dtype.kind in "USV":
        found = bad[0].__name__ if bad else arr.dtype.name
        raise error(f"{name}: expected real numbers, found {found} ({_shown(value)})")
    return np.asarray(arr, dtype=float)


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _per_actuator(value: object, nr: int, name: str, default: float) -> Vector:
    """Broadcast a scalar or (Nr,) field to shape (Nr,) as floats (NaN kept for checks).

    Raises:
        ConfigError: Not real numbers, or the wrong shape.
    """
    if value is None:
        return np.full(nr, default)
    arr = _numbers(value, name, ConfigError)
    if arr.ndim == 0:
        return np.full(nr, float(arr))
    if arr.shape != (nr,):
        raise ConfigError(f"{name}: expected a number or one per actuator, shape ({nr},), got shape {arr.shape}")
    return arr.copy()


def _check_weight(arr: Vector, name: str) -> None:
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ConfigError(f"weights.{name}: weight {name} must be finite and >= 0, got {arr.tolist()}")


def _check_bound(arr: Vector, name: str) -> None:
    if np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise ConfigError(f"limits.{name}: limit {name} must be > 0 (inf or None for none; a limit 0 "
                          f"would forbid all motion), got {arr.tolist()}")


@dataclass(frozen=True)
class Trajectory:
    """A smoothed trajectory, all arrays per actuator in the last axis.

    Attributes:
        position: zeta [m], shape (n+1, Nr).
        velocity: v [m/s], shape (n+1, Nr).
        acceleration: a [m/s^2], shape (n+1, Nr).
        jerk: u [m/s^3], shape (n, Nr).
    """

    position: Matrix
    velocity: Matrix
    acceleration: Matrix
    jerk: Matrix


@dataclass(frozen=True)
class SmoothingProblem:
    """A validated smoothing problem, every per-actuator field of shape (Nr,).

    Build it with :meth:`build`. Unlimited bounds are ``inf``.

    Attributes:
        reference: zeta_r [m], shape (n+1, Nr).
        dt: Time step [s].
        cr, ca, cfv, cfa: The weights (see :class:`Weights`).
        jerk, acceleration, velocity: Symmetric bounds [SI].
        position_lower, position_upper: Position bounds [m].
        names: One name per actuator (for error messages).
    """

    reference: Matrix
    dt: float
    cr: Vector
    ca: Vector
    cfv: Vector
    cfa: Vector
    jerk: Vector
    acceleration: Vector
    velocity: Vector
    position_lower: Vector
    position_upper: Vector
    names: tuple[str, ...]
    _tube: Matrix = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = self.n
        steps_left = (n - np.arange(n + 1))[:, None] * self.dt
        with np.errstate(invalid="ignore"):  # 0 * inf where the jerk is unlimited
            reach = np.where(steps_left == 0, 0.0, steps_left * self.jerk[None, :])
        tube = np.where(self.hard_terminal[None, :], np.minimum(self.acceleration, reach),
                        self.acceleration[None, :])
        object.__setattr__(self, "_tube", tube)

    @classmethod
    def build(cls, reference: object, dt: float, weights: Weights | Mapping[str, object] | None = None,
              limits: Limits | Mapping[str, object] | None = None, names: list[str] | tuple[str, ...] | None = None,
              ) -> SmoothingProblem:
        """Validate the inputs and build the problem.

        Args:
            reference: zeta_r [m], shape (n+1, Nr) with n >= 1 (a 1-D array is one actuator).
            dt: Time step [s], > 0.
            weights: Cost weights, or a dict of some of their fields (the others from the
                paper); ``None`` gives :meth:`Weights.paper`.
            limits: Actuator limits, or a dict of some of their fields; ``None`` gives no limits.
            names: One name per actuator; default ``actuator 0`` ...

        Returns:
            The problem.

        Raises:
            InputError: The reference is not real numbers of that shape, or not finite; bad
                names.
            ConfigError: dt not a finite number > 0; an unknown weight or limit field; a
                weight or limit that is not real numbers (strings, booleans) or of the wrong
                shape; a negative or non-finite weight, c_r not > 0, c_fv above
                :data:`HARD_TERMINAL_WEIGHT`; a jerk, acceleration or velocity limit not > 0,
                position limits with lower >= upper.
            NotWithinLimits: The reference starts outside the position limits.
        """
        ref = _numbers(reference, "reference", InputError)
        if ref.ndim == 1:
            ref = ref[:, None]
        if ref.ndim != 2 or ref.shape[0] < 2 or ref.shape[1] < 1:
            raise InputError(f"reference: expected zeta_r of shape (n+1, Nr), at least 2 samples and 1 "
                             f"actuator, got shape {np.shape(ref)}")
        if not np.all(np.isfinite(ref)):
            k, i = (int(v) for v in np.argwhere(~np.isfinite(ref))[0])
            raise InputError(f"reference: expected finite values, found {ref[k, i]} at sample {k} "
                             f"(t = {k * dt:g} s), actuator {i}" if _is_number(dt) else
                             f"reference: expected finite values, found {ref[k, i]} at sample {k}, actuator {i}")
        if not _is_number(dt) or not np.isfinite(dt) or dt <= 0:
            raise ConfigError(f"dt: expected a finite time step > 0 [s], got {_shown(dt)}")
        nr = ref.shape[1]
        if names is None:
            names = tuple(f"actuator {i}" for i in range(nr))
        if isinstance(names, str) or not all(isinstance(name, str) for name in names):
            raise InputError(f"names: expected a list of {nr} strings, got {_shown(names)}")
        names = tuple(names)
        if len(names) != nr:
            raise InputError(f"names: expected {nr} names (one per actuator), got {len(names)}")
        w = _settings(weights, Weights, "weights")
        lim = _settings(limits, Limits, "limits")
        ws = {f: _per_actuator(getattr(w, f), nr, f"weights.{f}", 0.0)
              for f in ("cr", "ca", "cfv", "cfa")}
        for f, arr in ws.items():
            _check_weight(arr, f)
        if np.any(ws["cr"] <= 0):
            raise ConfigError("weight cr must be > 0 (the tracking term defines the problem)")
        if np.any(ws["cfv"] > HARD_TERMINAL_WEIGHT):
            raise ConfigError(f"weight cfv above {HARD_TERMINAL_WEIGHT:g} is not supported "
                              "(no hard v(n) = 0); use a value <= 1e8")
        bounds = {f: _per_actuator(getattr(lim, f), nr, f"limits.{f}", np.inf)
                  for f in ("jerk", "acceleration", "velocity")}
        for f, arr in bounds.items():
            _check_bound(arr, f)
        if lim.position is None:
            lower, upper = np.full(nr, -np.inf), np.full(nr, np.inf)
        else:
            if not isinstance(lim.position, (tuple, list, np.ndarray)) or len(lim.position) != 2:
                raise ConfigError(f"limits.position: expected (lower, upper), got {_shown(lim.position)}")
            lower = _per_actuator(lim.position[0], nr, "limits.position lower", -np.inf)
            upper = _per_actuator(lim.position[1], nr, "limits.position upper", np.inf)
            if np.any(np.isnan(lower)) or np.any(np.isnan(upper)) or np.any(lower >= upper):
                raise ConfigError(f"limits.position: need lower < upper, got "
                                  f"{lower.tolist()}, {upper.tolist()}")
        for i in range(nr):
            z0 = ref[0, i]
            if not lower[i] <= z0 <= upper[i]:
                raise NotWithinLimits(
                    f"{names[i]}: the reference starts at {z0:g} at t = 0 s, outside its "
                    f"position limits [{lower[i]:g}, {upper[i]:g}]; the smoothed motion starts "
                    "at the reference, so move the start or widen the limits",
                    joint=names[i], value=float(z0), lower=float(lower[i]),
                    upper=float(upper[i]), time=0.0)
        return cls(ref, float(dt), ws["cr"], ws["ca"], ws["cfv"], ws["cfa"], bounds["jerk"],
                   bounds["acceleration"], bounds["velocity"], lower, upper, names)

    @property
    def n(self) -> int:
        """Number of stages (jerk samples)."""
        return self.reference.shape[0] - 1

    @property
    def nr(self) -> int:
        """Number of redundant actuators."""
        return self.reference.shape[1]

    @property
    def hard_terminal(self) -> np.ndarray:
        """Per actuator: is a(n) = 0 a hard condition (c_fa > 1e8)? Shape (Nr,), bool."""
        return self.cfa > HARD_TERMINAL_WEIGHT

    @property
    def acceleration_tube(self) -> Matrix:
        """Bound on |a(j)| [m/s^2], shape (n+1, Nr).

        The acceleration limit, tightened for actuators with a hard a(n) = 0 to the set from
        which a(n) = 0 is still reachable under the jerk limit, ``(n - j) dt j_max``; it is 0
        at j = n. Holding it at every stage keeps the terminal condition feasible.
        """
        return self._tube

    @property
    def has_state_limits(self) -> bool:
        """True if a velocity or position limit is finite (the DDP does not hold them)."""
        return bool(np.any(np.isfinite(self.velocity)) or np.any(np.isfinite(self.position_lower))
                    or np.any(np.isfinite(self.position_upper)))

    def jerk_bounds(self, acceleration: Matrix) -> tuple[Matrix, Matrix, np.ndarray, np.ndarray]:
        """The box on the jerk at each stage given the accelerations.

        ``a(k+1) = a(k) + dt u(k)`` turns the acceleration tube into a state-dependent box.

        Args:
            acceleration: a(k) [m/s^2] for k = 0..n-1, shape (n, Nr).

        Returns:
            ``(lower, upper, lower_is_acc, upper_is_acc)``, shape (n, Nr) each: the jerk box
            [m/s^3] and whether its side comes from the acceleration tube (else the jerk limit).
        """
        tube = self._tube[1:]
        with np.errstate(invalid="ignore"):  # inf - inf never occurs: tube is finite or inf
            up_acc = (tube - acceleration) / self.dt
            lo_acc = (-tube - acceleration) / self.dt
        upper_is_acc = up_acc < self.jerk
        lower_is_acc = lo_acc > -self.jerk
        return (np.where(lower_is_acc, lo_acc, -self.jerk), np.where(upper_is_acc, up_acc, self.jerk),
                lower_is_acc, upper_is_acc)

    def integrate(self, jerk: Matrix) -> Trajectory:
        """Integrate the Euler dynamics from x_0 = (zeta_r(0), 0, 0).

        Args:
            jerk: u [m/s^3], shape (n, Nr).

        Returns:
            The trajectory; sequential sums, so bit-identical to the step-by-step recursion.
        """
        h, nr = self.dt, self.nr
        zero = np.zeros((1, nr))
        acc = np.concatenate([zero, np.cumsum(h * jerk, axis=0)])
        vel = np.concatenate([zero, np.cumsum(h * acc[:-1], axis=0)])
        pos = np.concatenate([self.reference[:1], self.reference[:1] + np.cumsum(h * vel[:-1], axis=0)])
        return Trajectory(pos, vel, acc, np.array(jerk, dtype=float))

    def cost(self, traj: Trajectory) -> float:
        """Evaluate J (eqs. 3, 4, 6), the c_fa term included as it is.

        Args:
            traj: A trajectory of this problem.

        Returns:
            The cost [cost].
        """
        err = self.reference - traj.position
        running = (self.cr * err[:-1] ** 2 + self.ca * traj.acceleration[:-1] ** 2).sum()
        terminal = (self.cr * err[-1] ** 2 + self.cfv * traj.velocity[-1] ** 2
                    + self.cfa * traj.acceleration[-1] ** 2).sum()
        return float(running + terminal)

    def check_limits(self, traj: Trajectory, tolerance: float = LIMIT_TOLERANCE) -> None:
        """Raise if the trajectory breaks a limit by more than ``tolerance``.

        Args:
            traj: A trajectory of this problem.
            tolerance: Allowed excess [SI].

        Raises:
            NotWithinLimits: Naming the actuator, the quantity, the value and the time [s].
        """
        h = self.dt
        checks = [("jerk", traj.jerk, -self.jerk, self.jerk),
                  ("acceleration", traj.acceleration, -self._tube, self._tube),
                  ("velocity", traj.velocity, -self.velocity, self.velocity),
                  ("position", traj.position, self.position_lower, self.position_upper)]
        for quantity, values, lower, upper in checks:
            excess = np.maximum(values - upper, lower - values)
            k, i = np.unravel_index(np.argmax(excess), excess.shape)
            if excess[k, i] > tolerance:
                lo = float(np.broadcast_to(lower, values.shape)[k, i])
                up = float(np.broadcast_to(upper, values.shape)[k, i])
                what = "acceleration (with a(n) = 0 reachable)" if quantity == "acceleration" else quantity
                raise NotWithinLimits(
                    f"{self.names[i]}: {what} {values[k, i]:g} at t = {k * h:g} s (step {k}) is "
                    f"outside [{lo:g}, {up:g}]; relax the limit or the weights",
                    joint=self.names[i], value=float(values[k, i]), lower=lo, upper=up,
                    time=float(k * h))
