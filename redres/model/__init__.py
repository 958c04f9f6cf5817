"""Closed-chain robot models from URDF/xacro descriptions."""

from .analysis import IdleFreedom, Mobility
from .description import RobotDescription, read_description
from .loading import bundled_robots, load
from .mode_blocks import ModeBlock
from .robot_model import RobotModel

__all__ = ["IdleFreedom", "Mobility", "ModeBlock", "RobotDescription", "RobotModel", "bundled_robots", "load",
           "read_description"]
