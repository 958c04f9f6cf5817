"""The ``sim`` backend: ideal in-process drives with velocity and acceleration limits.

Each axis follows the trajectory's interpolated reference with a one-step-ahead
velocity command, clipped to the axis's speed and acceleration limits, every
millisecond. No bus, no dependency: for dry runs and tutorials.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..exceptions import HardwareError
from .interface import DriveBackend, SampleCallback
from .motion_profile import step_towards
from .preflight import INTERPOLATION_ALLOWANCE

STEP = 1e-3
"""The simulated drives' control period [s]."""


class SimBackend(DriveBackend):
    """Ideal drives.

    Args:
        names: Actuator names.
        hardware: Unused (the limits come from :meth:`configure`).
        realtime: Run trajectories at wall-clock speed (default: as fast as possible).
        start: Initial joint positions (default: zeros).
        on_step: Called with the joint positions [rad or m] after every control period of a move
            or a trajectory (a hook to watch the motion, e.g. in tests).
    """

    def __init__(self, names: list[str], hardware=None, realtime: bool = False, start=None,
                 on_step: Callable[[np.ndarray], None] | None = None):
        super().__init__(names)
        self.realtime = realtime
        self.on_step = on_step
        self._position = np.zeros(len(names)) if start is None else np.array(start, dtype=float)
        self._velocity = np.zeros(len(names))
        self._speed = np.full(len(names), np.inf)
        self._acceleration = np.full(len(names), np.inf)
        self._connected = self._enabled = False

    def connect(self) -> None:
        self._connected = True

    def configure(self, limits) -> None:
        self._speed = np.minimum(limits.velocity * (1 + INTERPOLATION_ALLOWANCE), limits.drive_velocity)
        self._acceleration = np.array(limits.acceleration)

    def enable(self) -> None:
        self._require(connected=True)
        self._enabled = True

    def home(self) -> None:
        self._require(enabled=True)

    def move_to(self, position: np.ndarray) -> None:
        self._require(enabled=True)
        target = np.asarray(position, dtype=float)
        for _ in range(10**7):
            if np.all(np.abs(target - self._position) < 1e-12) and not np.any(self._velocity):
                return
            self._step(target, brake=True)
        raise HardwareError("sim: the move to the first point did not end")

    def execute(self, trajectory, on_sample: SampleCallback | None = None) -> None:
        self._require(enabled=True)
        steps = int(np.ceil(trajectory.duration / STEP - 1e-9))
        begin = time.monotonic()
        for k in range(1, steps + 1):
            t = min(k * STEP, trajectory.duration)
            self._step(trajectory.sample([t])[0][0], brake=False)
            if on_sample is not None:
                on_sample(t, self._position.copy())
            if self.realtime:
                time.sleep(max(0.0, begin + t - time.monotonic()))
        self._velocity[:] = 0.0

    def _step(self, target: np.ndarray, brake: bool) -> None:
        """One control period towards ``target`` (``brake``: a move to rest there)."""
        self._position, self._velocity = step_towards(self._position, self._velocity, target, self._speed,
                                                      self._acceleration, STEP, brake)
        if self.on_step is not None:
            self.on_step(self._position.copy())

    def positions(self) -> np.ndarray:
        return self._position.copy()

    def halt(self) -> None:
        self._velocity[:] = 0.0

    def quick_stop(self) -> None:
        self._velocity[:] = 0.0
        self._enabled = False

    def fault_reset(self) -> None:
        self._require(connected=True)

    def close(self) -> None:
        self._connected = self._enabled = False

    def _require(self, connected: bool = False, enabled: bool = False) -> None:
        if (connected or enabled) and not self._connected:
            raise HardwareError("sim: not connected (use the backend as a context manager, or connect())")
        if enabled and not self._enabled:
            raise HardwareError("sim: the drives are not enabled (enable() first)")
