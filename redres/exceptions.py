"""The exception hierarchy of redres: every error a user can cause derives from
:class:`RedresError` and says what went wrong, where, and what to do."""

from __future__ import annotations


class RedresError(Exception):
    """Root of all redres errors."""


class DescriptionError(RedresError):
    """A robot description (URDF, xacro, sidecar YAML) is invalid.

    Args:
        message: What is wrong and how to fix it.
        file: The file that holds the fault, if known.
        element: The element (tag and name) that holds the fault, if known.
    """

    def __init__(self, message: str, file: str | None = None, element: str | None = None):
        self.file = file
        self.element = element
        where = ", ".join(p for p in (file, element) if p)
        super().__init__(f"{where}: {message}" if where else message)


class FrameNotFound(DescriptionError):
    """A frame or link named in the description does not exist."""


class JointNotFound(DescriptionError):
    """A joint named in the description or by the user does not exist."""


class MobilityMismatch(DescriptionError):
    """The mechanism's mobility does not match its actuators or its task."""


class ClosureNotSatisfied(RedresError):
    """The loop constraints could not be closed (Newton did not converge)."""

    def __init__(self, message: str, residual: float):
        self.residual = residual
        super().__init__(message)


class PoseUnreachable(RedresError):
    """A task pose is out of reach of the robot.

    Attributes:
        time: Time of the pose in the task [s], if known.
        pose: The pose that cannot be reached.
    """

    def __init__(self, message: str, pose=None, time: float | None = None):
        self.pose = pose
        self.time = time
        super().__init__(message)


class WorkingModeChanged(RedresError):
    """The inverse kinematics would leave the working mode it started in."""


class NotWithinLimits(RedresError):
    """A value is outside the limits of a joint (or a limit cannot hold).

    Attributes:
        joint: The joint's name.
        value: The offending value (SI units).
        lower: Lower limit.
        upper: Upper limit.
        time: Time [s] at which it happens, if it belongs to a trajectory.
    """

    def __init__(self, message: str, joint: str | None = None, value: float | None = None,
                 lower: float | None = None, upper: float | None = None,
                 time: float | None = None):
        self.joint, self.value, self.lower, self.upper, self.time = joint, value, lower, upper, time
        super().__init__(message)


class ArgumentError(RedresError):
    """A command-line argument names a file or folder that cannot serve (checked before any work)."""


class ConfigError(RedresError):
    """A configuration or task file (TOML, CSV) is invalid."""


class CostNotFound(RedresError):
    """A cost name is not registered."""


class QPSubproblemFailed(RedresError):
    """A QP (a DDP stage or the whole-horizon problem) could not be solved."""

    def __init__(self, message: str, stage: int | None = None):
        self.stage = stage
        super().__init__(message)


class PlanFileError(RedresError):
    """A plan file is missing, truncated or not a redres plan."""


class HardwareError(RedresError):
    """Drives, their bus or their configuration (the hardware file) cannot do what was asked."""


class BackendNotFound(HardwareError):
    """A drive backend is not registered, or its optional dependency is not installed."""


class DriveFault(HardwareError):
    """A drive faulted (or was lost) during a run; every axis has been halted.

    Attributes:
        axis: The actuator whose drive faulted, if one did.
        time: Time into the run [s], if the run had started.
    """

    def __init__(self, message: str, axis: str | None = None, time: float | None = None):
        self.axis, self.time = axis, time
        super().__init__(message)


class ViewerError(RedresError):
    """The viewer could not start its meshcat server, or write its page."""


class InputError(RedresError, ValueError):
    """An argument of a library function is malformed: wrong type or shape, NaN or inf.

    Also a :class:`ValueError`, which such arguments raised before.
    """
