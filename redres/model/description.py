"""Robot descriptions: a URDF (or xacro) tree plus what a closed chain needs.

The tree goes to Pinocchio as it is. The loop closures come from ``<constraint>``
elements (the shape proposed for urdfdom, ros/urdfdom PR #264) or from the sidecar
YAML of Gepetto's example-parallel-robots; the actuators from ROS ``<transmission>``
elements (or the YAML's ``name_mot``); the task, the redundancy parameters, the home
configuration and cost metadata from a ``<redres>`` element. Pinocchio's and yourdfpy's
parsers ignore these elements, so the file stays a valid URDF.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from lxml import etree

from ..exceptions import DescriptionError
from ..formats import (
    REDRES_ELEMENTS,
    unknown_key_message,
)
from .xacro_cache import cached_expansion

CONSTRAINT_TYPES = ("revolute", "spherical", "fixed")
"""Loop-cut types: ``revolute`` (5 rows), ``spherical`` (3 rows), ``fixed`` (6 rows)."""



@dataclass(frozen=True)
class CutSide:
    """One side of a loop cut: a link and a placement on it.

    Attributes:
        link: Name of the link (or any Pinocchio frame) the side is attached to.
        translation: Origin of the cut frame in the link frame [m], shape (3,).
        rotation: Orientation of the cut frame in the link frame, shape (3, 3).
        axis: Joint axis of the cut in the cut frame (revolute cuts), shape (3,).
    """

    link: str
    translation: np.ndarray
    rotation: np.ndarray
    axis: np.ndarray


@dataclass(frozen=True)
class LoopClosureSpec:
    """A declared loop cut between two tree links."""

    name: str
    type: str
    parent: CutSide
    child: CutSide
    where: str = ""


@dataclass(frozen=True)
class ActuatorSpec:
    """An actuator driving one joint (ROS transmission convention).

    Attributes:
        joint: Driven joint.
        name: Actuator name.
        reduction: ``mechanicalReduction``: actuator position = reduction * joint
            position ([rad/rad] for revolute, [rad/m] for prismatic joints).
    """

    joint: str
    name: str
    reduction: float = 1.0


@dataclass(frozen=True)
class DistanceSpec:
    """A pair of frames whose distance a cost may use (e.g. H2, eq. 21)."""

    name: str
    frame_a: str
    frame_b: str
    reference: float


@dataclass(frozen=True)
class JointSpec:
    """A URDF joint as written (before Pinocchio), for the checks that need what was given.

    Attributes:
        name: Joint name. type: URDF type (revolute, prismatic, continuous, fixed...).
        lower, upper: Position limits [m or rad], None where ``<limit>`` does not give them.
        velocity: Velocity limit [m/s or rad/s], None without ``<limit>``.
        where: ``line N: <joint name=...>`` for messages.
    """

    name: str
    type: str
    lower: float | None
    upper: float | None
    velocity: float | None
    where: str


@dataclass
class RobotDescription:
    """Everything read from a robot's files, before any kinematics.

    Attributes:
        name: Robot name (URDF ``name``).
        urdf: The URDF text of the tree (xacro already expanded).
        source: The file it came from.
        args: Xacro arguments used to expand it.
        loops: Declared loop cuts.
        actuators: Actuators in declaration order.
        task_frame: Frame whose pose is the task, or None.
        task_coordinates: Task coordinate names (among x, y, z, rx, ry, rz; docs/spatial.md).
        task_reference: Frame fixed to the world that the coordinates are measured in, or None (the world).
        task_characteristic_length: Length [m] that weighs the task's angles against its lengths
            (H1), or None (1 m).
        redundant: Names of the actuated joints that parameterise the redundancy.
        locked: Fixed joints that stand for locked actuators.
        home: Guess of an assembled configuration, joint name -> value.
        distances: Frame pairs for distance costs.
        default_task: Path of the robot's default task file, or None.
        variants: Values of the xacro ``variant`` argument the description offers.
        joints: The URDF's joints as written, by name.
        substitutions: Joints a ``robot.yaml`` replaces (``joint_name`` -> ``joint_type``:
            SPHERICAL or UJOINT_AB; FIXED ones are made fixed in ``urdf`` already).
    """

    name: str
    urdf: str
    source: Path | None
    args: dict[str, str] = field(default_factory=dict)
    loops: list[LoopClosureSpec] = field(default_factory=list)
    actuators: list[ActuatorSpec] = field(default_factory=list)
    task_frame: str | None = None
    task_coordinates: list[str] = field(default_factory=list)
    task_reference: str | None = None
    task_characteristic_length: float | None = None
    redundant: list[str] | None = None
    locked: list[str] = field(default_factory=list)
    home: dict[str, float] = field(default_factory=dict)
    distances: list[DistanceSpec] = field(default_factory=list)
    default_task: Path | None = None
    variants: list[str] = field(default_factory=list)
    joints: dict[str, JointSpec] = field(default_factory=dict)
    substitutions: dict[str, str] = field(default_factory=dict)


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """Rotation matrix of URDF roll-pitch-yaw angles [rad] (R = Rz Ry Rx)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


class _Reader:
    """Reads elements of one file, with errors that name the file and line."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, message: str, element: etree._Element | None = None) -> DescriptionError:
        where = None
        if element is not None:
            name = element.get("name")
            where = f"line {element.sourceline}: <{element.tag}" + (f" name={name!r}>" if name else ">")
        return DescriptionError(message, file=self.source, element=where)

    def vector(self, element: etree._Element | None, attribute: str, default: str) -> np.ndarray:
        text = default if element is None else element.get(attribute, default)
        try:
            values = np.array([float(v) for v in text.split()])
        except ValueError:
            raise self.fail(f"attribute {attribute}={text!r} is not a list of numbers", element) from None
        if values.shape != (3,) or not np.all(np.isfinite(values)):
            raise self.fail(f"attribute {attribute}={text!r} must hold 3 finite numbers", element)
        return values

    def required(self, element: etree._Element, tag: str) -> etree._Element:
        child = element.find(tag)
        if child is None:
            raise self.fail(f"missing <{tag}> child", element)
        return child

    def attribute(self, element: etree._Element, name: str) -> str:
        value = element.get(name)
        if not value:
            raise self.fail(f"missing attribute {name!r}", element)
        return value


def _check_tree(root: etree._Element, reader: _Reader) -> None:
    """Fail clearly on a URDF that is not a tree (a cycle or a link with two parents)."""
    links = {link.get("name") for link in root.findall("link")}
    parent_of: dict[str, str] = {}
    for joint in root.findall("joint"):
        parent = reader.attribute(reader.required(joint, "parent"), "link")
        child = reader.attribute(reader.required(joint, "child"), "link")
        for link in (parent, child):
            if link not in links:
                raise reader.fail(f"joint names link {link!r}, which is not defined", joint)
        if child in parent_of:
            raise reader.fail(
                f"link {child!r} is the child of joints {parent_of[child]!r} and "
                f"{joint.get('name')!r}: a URDF must be a tree; cut the loop at one joint and "
                "declare the cut with a <constraint> element", joint)
        parent_of[child] = joint.get("name") or "?"
    roots = [link for link in links if link not in parent_of]
    if len(roots) != 1:
        raise reader.fail(
            "the links form a cycle (no root link): a URDF must be a tree; cut each loop and "
            "declare the cut with a <constraint> element" if not roots else
            f"the description has several root links {sorted(roots)}: connect them into one tree")


def _optional_number(element: etree._Element, attribute: str, reader: _Reader,
                     owner: etree._Element | None = None) -> float | None:
    """The number in ``attribute`` of ``element`` (None if absent); errors name ``owner`` (default: it)."""
    text = element.get(attribute)
    if text is None:
        return None
    where, owner = ("", element) if owner is None else (f"<{element.tag}> ", owner)
    try:
        value = float(text)
    except ValueError:
        raise reader.fail(f"{where}attribute {attribute}={text!r} is not a number", owner) from None
    if not np.isfinite(value):
        raise reader.fail(f"{where}attribute {attribute}={text!r}: expected a finite number", owner)
    return value


def _read_joints(root: etree._Element, reader: _Reader) -> dict[str, JointSpec]:
    """The joints as written, after the checks that hold for every joint: a moving joint's axis
    is not zero; limits given are numbers with lower < upper and velocity >= 0."""
    joints = {}
    for element in root.findall("joint"):
        kind = element.get("type", "")
        limit = element.find("limit")
        lower = upper = velocity = None
        if limit is not None:
            lower, upper, velocity = (_optional_number(limit, key, reader, element)
                                      for key in ("lower", "upper", "velocity"))
            if lower is not None and upper is not None and not lower < upper:
                raise reader.fail(f"<limit> lower = {lower:g} is not below upper = {upper:g}"
                                  + ("; a joint that cannot move is type='fixed'" if lower == upper else ""),
                                  element)
            if velocity is not None and velocity < 0:
                raise reader.fail(f"<limit> velocity = {velocity:g}: expected >= 0", element)
        if kind in ("revolute", "continuous", "prismatic") and np.linalg.norm(
                reader.vector(element.find("axis"), "xyz", "1 0 0")) < 1e-12:
            raise reader.fail("<axis xyz='0 0 0'>: a moving joint needs a non-zero axis", element)
        name = element.get("name", "")
        joints[name] = JointSpec(name, kind, lower, upper, velocity,
                                 f"line {element.sourceline}: <joint name={name!r}>")
    return joints


def check_actuated_limits(description: RobotDescription) -> None:
    """Fail unless every actuated joint has a velocity limit > 0, and those whose stroke is used
    have position limits: the redundant joints (their stroke bounds the smoothing and H3).
    URDF reads a missing ``lower``/``upper`` as 0;
    elsewhere a missing one means unbounded (see :func:`~redres.model.joint_substitution.open_missing_limits`).

    Raises:
        DescriptionError: Naming the joint and what its ``<limit>`` lacks.
    """
    source = str(description.source) if description.source else "<string>"
    redundant = set(description.redundant or [])
    for actuator in description.actuators:
        joint, spec = actuator.joint, description.joints.get(actuator.joint)
        if spec is None or spec.type not in ("revolute", "prismatic"):
            continue  # not a joint of the URDF, or continuous: the model's own checks name it
        if joint in redundant and (spec.lower is None or spec.upper is None):
            missing = " and ".join(k for k, v in (("lower", spec.lower), ("upper", spec.upper)) if v is None)
            raise DescriptionError(f"redundant joint {joint!r} needs position limits: its <limit> has no {missing} "
                                   "(URDF would read 0)", file=source, element=spec.where)
        if not spec.velocity:
            raise DescriptionError(f"actuated joint {joint!r} needs a velocity limit > 0 in its <limit>, found "
                                   f"{spec.velocity or 0:g}", file=source, element=spec.where)


def _read_side(element: etree._Element, side: str, reader: _Reader) -> CutSide:
    link = reader.attribute(reader.required(element, side), "link")
    origin = element.find(f"{side}_origin")
    axis = reader.vector(element.find(f"{side}_axis"), "xyz", "0 0 1")
    norm = np.linalg.norm(axis)
    if norm < 1e-12:
        raise reader.fail(f"<{side}_axis> must not be zero", element)
    return CutSide(
        link=link,
        translation=reader.vector(origin, "xyz", "0 0 0"),
        rotation=_rpy_matrix(reader.vector(origin, "rpy", "0 0 0")),
        axis=axis / norm,
    )


def _read_constraints(root: etree._Element, reader: _Reader) -> list[LoopClosureSpec]:
    loops = []
    for element in root.findall("constraint"):
        name = reader.attribute(element, "name")
        kind = element.get("type", "revolute")
        if kind not in CONSTRAINT_TYPES:
            raise reader.fail(f"type {kind!r} is not one of {', '.join(CONSTRAINT_TYPES)}", element)
        loops.append(LoopClosureSpec(
            name=name, type=kind,
            parent=_read_side(element, "parent", reader),
            child=_read_side(element, "child", reader),
            where=f"line {element.sourceline}: <constraint name={name!r}>",
        ))
    return loops


def _read_transmissions(root: etree._Element, reader: _Reader) -> list[ActuatorSpec]:
    actuators = []
    for element in root.findall("transmission"):
        joint = reader.attribute(reader.required(element, "joint"), "name")
        actuator = element.find("actuator")
        reduction = 1.0
        name = f"{joint}_actuator"
        if actuator is not None:
            name = actuator.get("name", name)
            text = actuator.findtext("mechanicalReduction")
            if text is not None:
                try:
                    reduction = float(text)
                except ValueError:
                    raise reader.fail(f"mechanicalReduction {text!r} is not a number", element) from None
                if not np.isfinite(reduction) or reduction == 0.0:
                    raise reader.fail("mechanicalReduction must be finite and non-zero", element)
        actuators.append(ActuatorSpec(joint=joint, name=name, reduction=reduction))
    return actuators


def _names(element: etree._Element | None, attribute: str = "joints") -> list[str] | None:
    if element is None:
        return None
    return element.get(attribute, "").split()


def _read_metadata(root: etree._Element, reader: _Reader, description: RobotDescription) -> None:
    meta = root.find("redres")
    if meta is None:
        return
    for child in meta:
        if isinstance(child.tag, str) and child.tag not in REDRES_ELEMENTS:
            raise reader.fail(unknown_key_message(child.tag, REDRES_ELEMENTS, "element"), child)
    task = meta.find("task")
    if task is not None:
        description.task_frame = reader.attribute(task, "frame")
        description.task_coordinates = reader.attribute(task, "coordinates").split()
        description.task_reference = task.get("reference")
        length = task.get("characteristic_length")
        if length is not None:
            try:
                description.task_characteristic_length = float(length)
            except ValueError:
                raise reader.fail(f"characteristic_length {length!r} is not a number", task) from None
            if not np.isfinite(description.task_characteristic_length) or description.task_characteristic_length <= 0:
                raise reader.fail(f"characteristic_length must be a length > 0 [m], got {length}", task)
    description.redundant = _names(meta.find("redundant"))
    description.locked = _names(meta.find("locked")) or []
    home = meta.find("home")
    if home is not None:
        for joint in home.findall("joint"):
            value = _optional_number(joint, "value", reader)
            if value is None:
                raise reader.fail("missing attribute 'value'", joint)
            description.home[reader.attribute(joint, "name")] = value
    for distance in meta.findall("distance"):
        reference = _optional_number(distance, "reference", reader)
        if reference is None or reference <= 0:
            raise reader.fail(f"reference: expected a length > 0 [m], found {reference}", distance)
        description.distances.append(DistanceSpec(
            name=reader.attribute(distance, "name"),
            frame_a=reader.attribute(distance, "frame_a"),
            frame_b=reader.attribute(distance, "frame_b"),
            reference=reference,
        ))
    description.variants = _names(meta.find("variants"), "names") or []
    default_task = meta.find("default_task")
    if default_task is not None and description.source is not None:
        description.default_task = description.source.parent / reader.attribute(default_task, "file")


def parse_urdf(text: str, source: Path | None = None, args: dict[str, str] | None = None) -> RobotDescription:
    """Parse a URDF text with redres's extensions.

    Args:
        text: URDF XML (xacro already expanded).
        source: File it came from, for error messages and relative paths.
        args: Xacro arguments that produced it.

    Raises:
        DescriptionError: Malformed XML, a URDF that is not a tree, a malformed
            ``<constraint>``, ``<transmission>`` or ``<redres>`` element.
    """
    reader = _Reader(str(source) if source else "<string>")
    try:
        root = etree.fromstring(text.encode())
    except etree.XMLSyntaxError as error:
        raise DescriptionError(f"not well-formed XML: {error}", file=reader.source) from None
    if root.tag != "robot":
        raise DescriptionError(f"root element is <{root.tag}>, expected <robot>", file=reader.source)
    _check_tree(root, reader)
    description = RobotDescription(
        name=root.get("name", "robot"), urdf=text, source=source, args=dict(args or {}),
        loops=_read_constraints(root, reader), actuators=_read_transmissions(root, reader),
        joints=_read_joints(root, reader),
    )
    _read_metadata(root, reader, description)
    check_actuated_limits(description)
    return description


XACRO_TRUST_HINT = ("a xacro file is a program (its ${...} and $(eval ...) run Python): load a xacro you "
                    "did not write only if you trust it, with trust_xacro=True (command line: --trust-xacro), "
                    "or expand it yourself and load the URDF")


def expand_xacro(path: Path, args: dict[str, str]) -> str:
    """Expand a xacro file to URDF text (cached on disk: :mod:`~redres.model.xacro_cache`). This
    runs the file's Python expressions: only for trusted files.

    Raises:
        DescriptionError: The xacro processor failed (the message says why).
    """
    return cached_expansion(path, args, _run_xacro)


def _run_xacro(path: Path, args: dict[str, str]) -> tuple[str, list[str]]:
    """The URDF text of a xacro file and the files that it included."""
    import xacro
    from xacrodoc import XacroDoc

    try:
        text = XacroDoc.from_file(str(path), subargs={k: str(v) for k, v in args.items()}).to_urdf_string()
    except Exception as error:  # xacro raises many kinds; all are user-file errors here
        message = str(error).strip() or type(error).__name__
        raise DescriptionError(f"xacro expansion failed: {message}", file=str(path)) from None
    return text, list(dict.fromkeys(xacro.all_includes))


def _read_urdf_text(path: Path) -> str:
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as error:
        raise DescriptionError(f"not a text file (byte {error.start} is not UTF-8); expected a URDF",
                               file=str(path)) from None
    except OSError as error:
        raise DescriptionError(f"cannot read the file: {error.strerror or error}", file=str(path)) from None


def read_description(path: Path, trust_xacro: bool = False, task_frame: str | None = None,
                     task_coordinates: list[str] | None = None, fixed_joints: list[str] | None = None,
                     **xacro_args: str) -> RobotDescription:
    """Read a URDF or xacro file, and its Gepetto sidecar ``robot.yaml`` if present.

    A plain URDF is parsed as XML only (no entity expansion, no network, nothing run). A xacro
    file is a program and is expanded only if ``trust_xacro`` or it is a bundled robot's.

    Args:
        path: The URDF or xacro file.
        trust_xacro: Expand a xacro file (which runs its Python expressions).
        task_frame, task_coordinates: The task, where the files name none (or to replace theirs).
        fixed_joints: Joints to freeze at 0 and no longer actuate, as a ``robot.yaml``'s FIXED
            (e.g. one leg of a biped, to plan the other's foot).
        **xacro_args: Xacro arguments.

    Raises:
        DescriptionError: If the file cannot be read, is invalid, or is an untrusted xacro.
    """
    path = Path(path)
    if not path.is_file():
        raise DescriptionError("no such file" if not path.exists() else "not a file", file=str(path))
    if path.name.endswith(".xacro"):
        from .loading import robots_directory  # here: loading imports this module

        if not (trust_xacro or robots_directory().resolve() in path.resolve().parents):
            raise DescriptionError(f"not expanded: {XACRO_TRUST_HINT}", file=str(path))
        text = expand_xacro(path, xacro_args)
    else:
        if xacro_args:
            raise DescriptionError(
                f"xacro arguments {sorted(xacro_args)} given for a plain URDF file", file=str(path))
        text = _read_urdf_text(path)
    description = parse_urdf(text, source=path, args={k: str(v) for k, v in xacro_args.items()})
    sidecar = path.parent / "robot.yaml"
    if sidecar.is_file():
        from .gepetto_sidecar import read_gepetto_sidecar  # here: that module imports this one

        read_gepetto_sidecar(sidecar, description)
    if fixed_joints:
        from .gepetto_sidecar import freeze_joints

        freeze_joints(description, [str(j) for j in fixed_joints], str(path), element="--fixed-joints")
    if task_frame is not None or task_coordinates is not None:
        if task_frame is None or not task_coordinates:
            missing = "a task frame (--task-frame)" if task_frame is None else "task coordinates (--task-coordinates)"
            raise DescriptionError(f"task frame and task coordinates go together: {missing} missing",
                                   file=str(path))
        description.task_frame, description.task_coordinates = str(task_frame), [str(c) for c in task_coordinates]
    return description
