"""Running plans on drives: the adapter interface, its backends, and what they share.

Backends (:data:`BACKENDS`): ``sim`` (ideal in-process drives, no dependency) and
``epos2`` (maxon EPOS2 over CANopen; ``pip install 'redres[epos2]'``).
"""

from __future__ import annotations

from .extras import import_epos2_module
from .hardware_file import AxisConfig, HardwareConfig, bundled_hardware, load_hardware
from .interface import BACKENDS, DriveBackend, open_backend
from .preflight import AxisLimits, axis_limits, check_trajectory
from .run_log import RunLog, load_log
from .sim_backend import SimBackend
from .trajectory import JointTrajectory, trajectory_from_plan
from .units import AxisUnits

BACKENDS.register("sim")(SimBackend)

@BACKENDS.register("epos2")
def _epos2_backend(names, hardware=None, **options) -> DriveBackend:
    """The EPOS2 backend, imported when asked for (its dependencies are an extra)."""
    return import_epos2_module("epos2_backend").Epos2Backend(names, hardware=hardware, **options)


__all__ = ["BACKENDS", "AxisConfig", "AxisLimits", "AxisUnits", "DriveBackend", "HardwareConfig", "JointTrajectory",
           "RunLog", "SimBackend", "axis_limits", "bundled_hardware", "check_trajectory", "load_hardware", "load_log",
           "open_backend", "trajectory_from_plan"]
