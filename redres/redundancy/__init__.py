"""Redundancy resolution by gradient projection (the reference motion of the redundant joints)."""

from .ascent import maximize_at_pose
from .gradient_projection import ReferenceMotion, gradient_projection

__all__ = ["ReferenceMotion", "gradient_projection", "maximize_at_pose"]
