"""Gepetto's example-parallel-robots sidecar ``robot.yaml``: loops, actuators and joint substitutions
added to a :class:`~redres.model.description.RobotDescription` read from the URDF beside it."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from lxml import etree

from ..exceptions import DescriptionError
from ..formats import (
    GEPETTO_JOINT_TYPES,
    GEPETTO_LOOP_TYPES,
    ROBOT_YAML_KEYS,
    first_unknown,
    nearest,
    unknown_key_message,
)
from ..validate import number
from .description import ActuatorSpec, CutSide, LoopClosureSpec, RobotDescription, check_actuated_limits

GEPETTO_TYPES = {"3d": "spherical", "6d": "fixed"}
"""Gepetto's loop types: points that coincide (a spherical cut) or frames that coincide (a fixed cut)."""


def _names_list(data: dict, key: str, source: str) -> list[str]:
    value = data.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise DescriptionError(f"expected a list of names, found {value!r:.60}", file=source, element=key)
    return value


def freeze_joints(description: RobotDescription, joints: list[str], source: str, element: str = "joint_name") -> None:
    """Turn ``joints`` of the URDF into fixed joints (Gepetto's FIXED: frozen at 0): no longer
    actuated, no home value.

    Raises:
        DescriptionError: A joint is not in the URDF (naming ``element``, where it was asked for).
    """
    root = etree.fromstring(description.urdf.encode())
    for name in joints:
        found = next((e for e in root.findall("joint") if e.get("name") == name), None)
        if found is None:
            raise DescriptionError(f"joint {name!r} does not exist in the URDF", file=source, element=element)
        found.set("type", "fixed")
    description.urdf = etree.tostring(root, encoding="unicode")
    description.actuators = [a for a in description.actuators if a.joint not in joints]
    for name in joints:
        description.home.pop(name, None)


def read_gepetto_sidecar(path: Path, description: RobotDescription) -> None:
    """Add the loops, actuators and joint substitutions of a Gepetto example-parallel-robots ``robot.yaml``.

    Reads ``closed_loop`` (frame-name pairs), ``type`` ('3d' or '6d', any case; default '6d'),
    ``name_mot`` (the actuators, in place of any URDF ``<transmission>``), and ``joint_name`` /
    ``joint_type`` (SPHERICAL, FIXED, UJOINT_AB); also
    redres's optional keys ``task_frame``, ``task_coordinates``, ``redundant`` and ``home``
    (joint name -> value). Keys are those of :data:`redres.formats.ROBOT_YAML_KEYS`.

    Raises:
        DescriptionError: If the YAML is malformed or inconsistent (naming the key).
    """
    import yaml

    source = str(path)
    try:
        data = yaml.safe_load(path.read_bytes().decode("utf-8")) or {}
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise DescriptionError(f"not valid YAML: {error}", file=source) from None
    if not isinstance(data, dict):
        raise DescriptionError("expected a mapping at the top level", file=source)
    unknown = first_unknown((str(k) for k in data), ROBOT_YAML_KEYS)
    if unknown is not None:
        raise DescriptionError(unknown_key_message(unknown, ROBOT_YAML_KEYS), file=source)
    pairs = data.get("closed_loop", [])
    if not isinstance(pairs, list):
        raise DescriptionError(f"expected a list of frame-name pairs, found {pairs!r:.60}", file=source,
                               element="closed_loop")
    types = data.get("type", ["6d"] * len(pairs))
    if not isinstance(types, list) or len(types) != len(pairs):
        raise DescriptionError(f"expected a list of {len(pairs)} entries ('3d' or '6d'), one per closed_loop "
                               f"pair, found {types!r:.60}", file=source, element="type")
    identity = np.eye(3)
    for index, (pair, kind) in enumerate(zip(pairs, types)):
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(p, str) for p in pair)):
            raise DescriptionError(f"entry {index} must be a pair of frame names, found {pair!r:.60}", file=source,
                                   element="closed_loop")
        if not isinstance(kind, str) or kind.lower() not in GEPETTO_LOOP_TYPES:
            raise DescriptionError(f"entry {index} is {kind!r}, expected '3d' or '6d' (any case)", file=source,
                                   element="type")
        sides = [CutSide(link=name, translation=np.zeros(3), rotation=identity, axis=np.array([0.0, 0.0, 1.0]))
                 for name in pair]
        description.loops.append(LoopClosureSpec(
            name=f"{pair[0]}-{pair[1]}", type=GEPETTO_TYPES[kind.lower()], parent=sides[0], child=sides[1],
            where=f"{source}: closed_loop[{index}]"))
    joints, joint_types = _names_list(data, "joint_name", source), _names_list(data, "joint_type", source)
    if len(joints) != len(joint_types):
        raise DescriptionError(f"'joint_type' has {len(joint_types)} entries but 'joint_name' has {len(joints)}",
                               file=source, element="joint_type")
    for joint, kind in zip(joints, joint_types):
        if kind not in GEPETTO_JOINT_TYPES:
            raise DescriptionError(f"{kind!r} for joint {joint!r}: expected one of {', '.join(GEPETTO_JOINT_TYPES)}",
                                   file=source, element="joint_type")
    present = [(j, k) for j, k in zip(joints, joint_types) if j in description.joints]
    if len(present) < len(joints):  # Gepetto's loader passes over them: said, not silent
        missing = [j for j in joints if j not in description.joints]
        guesses = {j: nearest(j, description.joints) for j in missing}
        hints = "".join(f"; {j!r}: did you mean {g!r}?" for j, g in guesses.items() if g)
        warnings.warn(f"{source}: joint_name {missing} name no joint of the URDF: not substituted{hints}", stacklevel=2)
    if "name_mot" in data:  # the actuators, as Gepetto's loader reads them: the URDF's <transmission>s are not
        description.actuators = [ActuatorSpec(joint=joint, name=f"{joint}_actuator")
                                 for joint in _names_list(data, "name_mot", source)]
    freeze_joints(description, [j for j, k in present if k == "FIXED"], source)
    description.substitutions.update({j: k for j, k in present if k != "FIXED"})
    if "task_frame" in data:
        if not isinstance(data["task_frame"], str):
            raise DescriptionError(f"expected a frame name, found {data['task_frame']!r:.60}", file=source,
                                   element="task_frame")
        description.task_frame = data["task_frame"]
        description.task_coordinates = _names_list(data, "task_coordinates", source)
    if "redundant" in data:
        description.redundant = _names_list(data, "redundant", source)
    home = data.get("home") or {}
    if not isinstance(home, dict):
        raise DescriptionError(f"expected a mapping joint: value, found {home!r:.60}", file=source, element="home")
    for joint, value in home.items():
        description.home[str(joint)] = number(value, f"{source}: home: {joint}", DescriptionError)
    check_actuated_limits(description)
