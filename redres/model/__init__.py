"""Closed-chain robot models from URDF/xacro descriptions."""

from .description import RobotDescription, read_description
from .loading import bundled_robots, load
from .analysis import Mobility, ModeBlock
from .robot_model import RobotModel

__all__ = ["Mobility", "ModeBlock", "RobotDescription", "RobotModel", "bundled_robots", "load",
           "read_description"]
