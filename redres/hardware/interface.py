"""The adapter interface every drive backend implements, and the registry of backends.

A backend drives one axis per actuator. It knows nothing of planning: it takes limits
(:class:`~redres.hardware.preflight.AxisLimits`) and joint-space trajectories
(:class:`~redres.hardware.trajectory.JointTrajectory`), all SI. Used as a context manager
it connects on entry and halts every axis on exit (normal, on an exception, on Ctrl-C).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np

from ..exceptions import BackendNotFound
from ..registry import Registry

SampleCallback = Callable[[float, np.ndarray], None]
"""Called while a trajectory runs with the time into it [s] and the measured joint
positions [rad or m], shape (actuators,)."""


class DriveBackend(ABC):
    """Drives, one per actuator.

    Args:
        names: Actuator names, in the order of every array the backend takes and gives.
    """

    def __init__(self, names: list[str]):
        self.names = list(names)

    @abstractmethod
    def connect(self) -> None:
        """Open the connection to the drives.

        Raises:
            HardwareError: The bus cannot be opened or a drive does not answer.
        """

    @abstractmethod
    def configure(self, limits) -> None:
        """Write the limits (position, velocity, acceleration, SI) into the drives."""

    @abstractmethod
    def enable(self) -> None:
        """Bring every drive to operation enabled (a fault is an error, not reset)."""

    @abstractmethod
    def home(self) -> None:
        """Home every axis (the backend's homing method)."""

    @abstractmethod
    def move_to(self, position: np.ndarray) -> None:
        """Move every axis to ``position`` [rad or m] and wait until all are there."""

    @abstractmethod
    def execute(self, trajectory, on_sample: SampleCallback | None = None) -> None:
        """Run ``trajectory`` on all axes at once (from its first point: :meth:`move_to` it
        first) and return when every axis has ended it.

        Raises:
            DriveFault: A drive faulted; every axis has been halted.
        """

    @abstractmethod
    def positions(self) -> np.ndarray:
        """Measured joint positions [rad or m], shape (actuators,)."""

    @abstractmethod
    def halt(self) -> None:
        """Stop every axis (decelerate to rest and hold)."""

    @abstractmethod
    def quick_stop(self) -> None:
        """Stop every axis at the quick-stop deceleration and disable."""

    @abstractmethod
    def fault_reset(self) -> None:
        """Clear the drives' faults (then :meth:`enable` again)."""

    @abstractmethod
    def close(self) -> None:
        """Release the drives and the bus (idempotent)."""

    def __enter__(self) -> DriveBackend:  # noqa: PYI034 (3.10 has no typing.Self)
        self.connect()
        return self

    def __exit__(self, kind, error, traceback) -> None:
        try:
            self.halt()
        finally:
            self.close()


BACKENDS: Registry[Callable[..., DriveBackend]] = Registry("drive backend", BackendNotFound)
"""Backend factories by name, each called as ``factory(names, hardware=None, **options)``."""


def open_backend(name: str, names: list[str], hardware=None, **options) -> DriveBackend:
    """A new, not yet connected backend ``name`` for actuators ``names``.

    Raises:
        BackendNotFound: No backend of that name, or its optional dependency is missing
            (says which extra to install).
    """
    return BACKENDS.get(name)(names, hardware=hardware, **options)
