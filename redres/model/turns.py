"""Whole turns of angle coordinates: a revolute angle turned by 2 pi is the same placement, so a
Newton from a guess can land whole turns away from it; these helpers bring it back."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

_ANGLES = {"JointModelRX": 1, "JointModelRY": 1, "JointModelRZ": 1, "JointModelRevoluteUnaligned": 1,
           "JointModelUniversal": 2, "JointModelSphericalZYX": 3}
"""Joints whose configuration coordinates are angles, and how many."""


def angle_coordinates(model: pin.Model) -> np.ndarray:
    """Configuration indices of ``model`` that are angles (:data:`_ANGLES`, a composite's parts too)."""
    indices: list[int] = []
    for joint in model.joints[1:]:
        parts = list(joint.extract().joints) if joint.shortname() == "JointModelComposite" else [joint]
        start = joint.idx_q
        for part in parts:
            count = _ANGLES.get(part.shortname(), 0)
            indices.extend(range(start, start + count))
            start += part.nq
    return np.array(indices, dtype=int)


def nearest_turns(q: np.ndarray, reference: np.ndarray, angles: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                  tolerance: float = 0.0) -> np.ndarray:
    """``q`` (..., nq) with each angle coordinate ``angles`` moved by whole turns to lie nearest
    ``reference``'s (same shape or (nq,)) among the turns within [lower, upper] (nq,) +- tolerance
    [rad]; an angle with no such turn is left as it is. The same placements."""
    turn = 2.0 * np.pi
    q = np.array(q, dtype=float)
    values, near = q[..., angles], np.asarray(reference, dtype=float)[..., angles]
    with np.errstate(invalid="ignore"):  # an unbounded side: inf turns
        fewest = np.ceil((lower[angles] - tolerance - values) / turn)  # the turns within the limits
        most = np.floor((upper[angles] + tolerance - values) / turn)
    chosen = np.clip(np.round((near - values) / turn), fewest, most)  # |distance| is convex in the turns
    q[..., angles] = np.where((fewest <= most) & np.isfinite(chosen), values + turn * chosen, values)
    return q
