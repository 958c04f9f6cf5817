"""Joint substitutions of Gepetto's ``robot.yaml`` (``joint_name`` / ``joint_type``), applied to
the Pinocchio tree built from the URDF, which cannot spell these joints.

- ``SPHERICAL``: the joint becomes a spherical joint at the same placement (same name).
- ``UJOINT_AB`` (A, B among X, Y, Z): the joint becomes a revolute joint about its local axis
  A, named ``<name>_A``, followed by one about B, named ``<name>_B``, at the same place; the
  child body and its frames ride on the second.
- ``FIXED`` is applied to the URDF text already (the joint is frozen at 0, as Gepetto's
  loader does through ``buildReducedModel`` at the neutral configuration).

Also :func:`open_missing_limits`: a ``<limit>`` without ``lower`` or ``upper`` leaves that side
unbounded, where URDF (and so Pinocchio) reads 0.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..exceptions import DescriptionError

if TYPE_CHECKING:
    from .description import JointSpec

_REVOLUTE = {"X": pin.JointModelRX, "Y": pin.JointModelRY, "Z": pin.JointModelRZ}


def _limits(model: pin.Model, joint_id: int) -> tuple[np.ndarray, ...]:
    joint = model.joints[joint_id]
    q, v = slice(joint.idx_q, joint.idx_q + joint.nq), slice(joint.idx_v, joint.idx_v + joint.nv)
    return (model.effortLimit[v].copy(), model.velocityLimit[v].copy(), model.lowerPositionLimit[q].copy(),
            model.upperPositionLimit[q].copy())


def substitute_joints(model: pin.Model, substitutions: dict[str, str], source: str = "<string>") -> pin.Model:
    """A copy of ``model`` with the joints of ``substitutions`` (name -> SPHERICAL or UJOINT_AB) replaced.

    Returns ``model`` itself if there is nothing to substitute.

    Raises:
        DescriptionError: A substitution names no joint of the tree, or an unknown type.
    """
    if not substitutions:
        return model
    for name, kind in substitutions.items():
        if not model.existJointName(name):
            raise DescriptionError(f"joint {name!r} of joint_name is not a joint of the tree", file=source)
        if kind != "SPHERICAL" and not (kind.startswith("UJOINT_") and len(kind) == 9
                                        and kind[-2] in _REVOLUTE and kind[-1] in _REVOLUTE and kind[-2] != kind[-1]):
            raise DescriptionError(f"joint_type {kind!r} of joint {name!r} is not SPHERICAL nor UJOINT_AB",
                                   file=source)
    result = pin.Model()
    result.name = model.name
    carrier = {0: 0}  # joint id in model -> id in result of the joint that carries its body
    joint_frames: dict[str, list[str]] = {}  # a joint's frame in model -> the joint frames replacing it
    for joint_id in range(1, model.njoints):
        name = model.names[joint_id]
        parent, placement = carrier[model.parents[joint_id]], model.jointPlacements[joint_id]
        kind = substitutions.get(name, "")
        if not kind:
            added = [result.addJoint(parent, model.joints[joint_id], placement, name, *_limits(model, joint_id))]
        elif kind == "SPHERICAL":
            added = [result.addJoint(parent, pin.JointModelSpherical(), placement, name)]
        else:
            first = result.addJoint(parent, _REVOLUTE[kind[-2]](), placement, f"{name}_{kind[-2]}")
            added = [first, result.addJoint(first, _REVOLUTE[kind[-1]](), pin.SE3.Identity(), f"{name}_{kind[-1]}")]
        for new_id in added:
            parent_frame = result.getFrameId(result.names[result.parents[new_id]]) if result.parents[new_id] else 0
            result.addJointFrame(new_id, parent_frame)
        joint_frames[name] = [result.names[i] for i in added]
        result.appendBodyToJoint(added[-1], model.inertias[joint_id], pin.SE3.Identity())
        carrier[joint_id] = added[-1]
    for frame in list(model.frames)[1:]:
        if frame.type == pin.FrameType.JOINT:
            continue  # added with its joint above
        parent_name = model.frames[frame.parentFrame].name
        if parent_name in joint_frames and model.frames[frame.parentFrame].type == pin.FrameType.JOINT:
            parent_name = joint_frames[parent_name][-1]
        result.addFrame(pin.Frame(frame.name, carrier[frame.parentJoint], result.getFrameId(parent_name),
                                  frame.placement, frame.type, frame.inertia), False)
    return result


def open_missing_limits(model: pin.Model, joints: dict[str, JointSpec]) -> pin.Model:
    """``model`` with -inf / +inf for the position limits its URDF joints do not give (in place).

    Gepetto's robots give their joints ``<limit effort velocity>`` only, which URDF reads as
    [0, 0]; the joints that need a stroke are checked to have one when the description is read.
    """
    for name, spec in joints.items():
        if spec.type not in ("revolute", "prismatic") or not model.existJointName(name):
            continue
        joint = model.joints[model.getJointId(name)]
        if joint.nq != 1:
            continue  # substituted (spherical)
        if spec.lower is None:
            model.lowerPositionLimit[joint.idx_q] = -np.inf
        if spec.upper is None:
            model.upperPositionLimit[joint.idx_q] = np.inf
    return model
