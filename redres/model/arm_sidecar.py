"""Serial arms as redres robots: a URDF of any serial arm plus a small TOML sidecar ``arm.toml``.

The sidecar names what a plain arm URDF does not say; redres writes it into the URDF's
``<transmission>`` and ``<redres>`` elements and reads the result as any description::

    urdf = "example-robot-data:panda_description/urdf/panda.urdf"  # or a path beside this file
    locked = ["panda_finger_joint1", "panda_finger_joint2"]        # movable joints held fixed
    redundant = ["panda_joint3"]                                    # the redundancy parameters
    default_task = "tasks/reach.toml"                               # optional, beside this file
    [task]
    frame = "panda_hand_tcp"                      # the end-effector frame
    coordinates = ["x", "y", "z", "rx", "ry", "rz"]
    characteristic_length = 0.5                   # [m], weighs angles against lengths in H1
    [home]                                        # [rad or m], joints not named stay at 0
    panda_joint4 = -2.2

Every movable joint that is not locked is an actuator (in the URDF's order). The task is
measured in a frame ``task_reference`` that redres adds, fixed to the arm's base at the
end-effector's home placement: the task coordinates are the end-effector's displacement from
its home pose (positions in metres, the rotation vector in radians), so that the rotation
vector stays far from its cut at pi.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from lxml import etree

from .._toml import read_toml
from ..exceptions import DescriptionError
from .description import RobotDescription, parse_urdf

ARM_SIDECAR = "arm.toml"
"""The sidecar's file name: a folder holding one is a serial-arm robot."""

_KEYS = {"urdf", "locked", "redundant", "default_task", "task", "home"}
_TASK_KEYS = {"frame", "coordinates", "characteristic_length"}
_ROBOT_DATA = "example-robot-data:"
REFERENCE_FRAME = "task_reference"


def robot_data_share() -> Path | None:
    """The ``share`` folder of example-robot-data (its URDFs' ``package://`` root), or None if not installed."""
    import importlib.metadata  # ~40 ms: only for the arms, not at every start of the command line

    try:
        return Path(str(importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")))
    except importlib.metadata.PackageNotFoundError:
        return None


def _robot_data_file(relative: str, sidecar: Path) -> Path:
    """A file shipped by example-robot-data (its ``share/example-robot-data/robots`` data)."""
    share = robot_data_share()
    if share is None:
        raise DescriptionError("this arm's URDF comes from example-robot-data, which is not installed: "
                               "pip install redres[arms]", file=str(sidecar))
    return share / "example-robot-data" / "robots" / relative


def _strings(table: dict, key: str, sidecar: Path) -> list[str]:
    value = table.get(key, [])
    if not isinstance(value, list) or not all(isinstance(item, str) for item in value):
        raise DescriptionError(f"'{key}' must be a list of joint names, found {value!r}", file=str(sidecar))
    return value


def _home_placement(text: str, frame: str, home: dict[str, float], sidecar: Path) -> tuple[np.ndarray, np.ndarray]:
    """Position [m] and roll-pitch-yaw [rad] of ``frame`` at the home configuration."""
    import pinocchio as pin

    model = pin.buildModelFromXML(text)
    if not model.existFrame(frame):
        raise DescriptionError(f"[task] frame {frame!r} is not a link or joint of the URDF", file=str(sidecar))
    q = pin.neutral(model)
    for name, value in home.items():
        if not model.existJointName(name) or model.joints[model.getJointId(name)].nq != 1:
            raise DescriptionError(f"[home] names {name!r}, which is not a 1-DOF joint of the URDF", file=str(sidecar))
        q[model.joints[model.getJointId(name)].idx_q] = value
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    placement = data.oMf[model.getFrameId(frame)]
    return placement.translation.copy(), pin.rpy.matrixToRpy(placement.rotation)


def _sidecar_table(sidecar: Path) -> dict:
    """The sidecar's TOML table."""
    try:
        return read_toml(sidecar, "arm sidecar")
    except Exception as error:  # ConfigError: re-raised as a description error of this file
        raise DescriptionError(str(error)) from None


def _urdf_file(table: dict, sidecar: Path) -> Path:
    """The URDF file that the sidecar's table names."""
    source = table.get("urdf")
    if not isinstance(source, str):
        raise DescriptionError("'urdf' must name the arm's URDF file", file=str(sidecar))
    urdf = (_robot_data_file(source[len(_ROBOT_DATA):], sidecar) if source.startswith(_ROBOT_DATA)
            else sidecar.parent / source)
    if not urdf.is_file():
        raise DescriptionError(f"the URDF {source!r} does not exist", file=str(sidecar))
    return urdf


def arm_urdf(sidecar: Path) -> Path:
    """The URDF file of the arm that ``sidecar`` (an ``arm.toml``) declares.

    Raises:
        DescriptionError: An unreadable sidecar or a missing URDF.
    """
    return _urdf_file(_sidecar_table(Path(sidecar)), Path(sidecar))


def read_arm_sidecar(sidecar: Path) -> RobotDescription:
    """The description of the serial arm that ``sidecar`` (an ``arm.toml``) declares.

    Raises:
        DescriptionError: An unknown key, a missing URDF, joints or frames the URDF does not have.
    """
    sidecar = Path(sidecar)
    table = _sidecar_table(sidecar)
    unknown = sorted(set(table) - _KEYS) + sorted(f"task.{k}" for k in set(table.get("task", {})) - _TASK_KEYS)
    if unknown:
        raise DescriptionError(f"unknown keys {unknown}; known: {sorted(_KEYS)}, task.{sorted(_TASK_KEYS)}",
                               file=str(sidecar))
    urdf = _urdf_file(table, sidecar)
    task = table.get("task")
    if not isinstance(task, dict) or not isinstance(task.get("frame"), str):
        raise DescriptionError("[task] must give the end-effector 'frame'", file=str(sidecar))
    coordinates = _strings(task, "coordinates", sidecar) or ["x", "y", "z", "rx", "ry", "rz"]
    home = table.get("home", {})
    if not isinstance(home, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                             for v in home.values()):
        raise DescriptionError("[home] must map joint names to numbers [rad or m]", file=str(sidecar))
    locked, redundant = _strings(table, "locked", sidecar), _strings(table, "redundant", sidecar)

    root = etree.fromstring(urdf.read_bytes())
    root.set("name", sidecar.parent.name)  # the robot is named after its folder, as bundled robots are
    for transmission in root.findall("transmission"):  # the sidecar declares the actuators
        root.remove(transmission)
    joints = {joint.get("name"): joint for joint in root.findall("joint")}
    for name in locked + redundant:
        if name not in joints:
            raise DescriptionError(f"joint {name!r} is not in {urdf.name}", file=str(sidecar))
    for name in locked:
        joints[name].set("type", "fixed")
    actuated = [name for name, joint in joints.items() if joint.get("type") not in ("fixed", "floating", None)]
    for name in actuated:
        transmission = etree.SubElement(root, "transmission", name=f"{name}_transmission")
        etree.SubElement(transmission, "joint", name=name)
        actuator = etree.SubElement(transmission, "actuator", name=f"{name}_motor")
        etree.SubElement(actuator, "mechanicalReduction").text = "1"
    text = etree.tostring(root, encoding="unicode")
    position, rpy = _home_placement(text, task["frame"], {k: float(v) for k, v in home.items()}, sidecar)

    children = {joint.find("child").get("link") for joint in root.findall("joint")}
    base = next(link.get("name") for link in root.findall("link") if link.get("name") not in children)
    etree.SubElement(root, "link", name=REFERENCE_FRAME)
    joint = etree.SubElement(root, "joint", name=f"{REFERENCE_FRAME}_joint", type="fixed")
    etree.SubElement(joint, "parent", link=base)
    etree.SubElement(joint, "child", link=REFERENCE_FRAME)
    etree.SubElement(joint, "origin", xyz=" ".join(f"{v:.17g}" for v in position),
                     rpy=" ".join(f"{v:.17g}" for v in rpy))
    metadata = etree.SubElement(root, "redres")
    task_element = etree.SubElement(metadata, "task", frame=task["frame"], coordinates=" ".join(coordinates),
                                    reference=REFERENCE_FRAME)
    if "characteristic_length" in task:
        task_element.set("characteristic_length", str(float(task["characteristic_length"])))
    etree.SubElement(metadata, "redundant", joints=" ".join(redundant))
    home_element = etree.SubElement(metadata, "home")
    for name in actuated:
        etree.SubElement(home_element, "joint", name=name, value=f"{float(home.get(name, 0.0)):.17g}")
    if "default_task" in table:
        etree.SubElement(metadata, "default_task", file=str(table["default_task"]))
    return parse_urdf(etree.tostring(root, encoding="unicode"), source=sidecar)
