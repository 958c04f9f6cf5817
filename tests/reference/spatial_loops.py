"""Spatial loops whose cuts keep rotation rows, written as redres URDF descriptions (for the tests
of the compiled closure equations and for benchmarks/bench_kinematics.py)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def _numbers(values) -> str:
    """Numbers as a URDF attribute."""
    return " ".join(repr(float(v)) for v in values)


def spatial_loop_urdf(kind: str, seed: int | None = None, coordinates: str = "x y", tilted: bool = False) -> str:
    """A spatial loop of two legs: a chain of revolute joints j1-j6 (j1-j7 for a fixed cut) from the
    world and one revolute joint jb, the chain's end cut onto jb's link at their home placement, by
    a revolute (5 rows) or fixed cut (6 rows); j1 and jb actuated, the task ``coordinates`` (two) of
    a point on l3, measured in the world or (``tilted``) in a turned and shifted reference frame."""
    rng = np.random.default_rng(32 if seed is None else seed)  # the default: a well-conditioned loop of each kind
    count = 6 if kind == "revolute" else 7
    joints, home = [], {}
    for k, name in enumerate([f"j{k}" for k in range(1, count + 1)] + ["jb"], start=1):
        axis = rng.standard_normal(3)
        axis /= np.linalg.norm(axis)
        xyz = rng.uniform(-0.15, 0.15, 3) + (np.array([0.0, 0.0, 0.1]) if k == 1 else np.zeros(3))
        rpy = rng.uniform(-1.0, 1.0, 3)
        parent = "world" if name in ("j1", "jb") else f"l{k - 1}"
        home[name] = float(rng.uniform(-0.5, 0.5))
        joints.append(f'<link name="l{name[1:]}"/><joint name="{name}" type="revolute"><parent link="{parent}"/>'
                      f'<child link="l{name[1:]}"/><origin xyz="{_numbers(xyz)}" rpy="{_numbers(rpy)}"/>'
                      f'<axis xyz="{_numbers(axis)}"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>')
    body = "".join(joints) + ('<link name="effector"/><joint name="effector_joint" type="fixed"><parent link="l3"/>'
                              '<child link="effector"/><origin xyz="0.05 0.02 0.01" rpy="0 0 0"/></joint>')
    tree = pin.buildModelFromXML(f'<robot name="tree"><link name="world"/>{body}</robot>')
    data = tree.createData()
    pin.framesForwardKinematics(tree, data, np.array([home[tree.names[i]] for i in range(1, tree.njoints)]))
    end = data.oMf[tree.getFrameId("lb")].inverse() * data.oMf[tree.getFrameId(f"l{count}")] * pin.SE3(
        np.eye(3), np.array([0.1, 0.0, 0.0]))
    axes = ('<parent_axis xyz="0 0 1"/>', '<child_axis xyz="0 0 1"/>') if kind == "revolute" else ("", "")
    cut = (f'<constraint name="cut" type="{kind}"><parent link="lb"/><parent_origin xyz="{_numbers(end.translation)}"'
           f' rpy="{_numbers(pin.rpy.matrixToRpy(end.rotation))}"/>{axes[0]}'
           f'<child link="l{count}"/><child_origin xyz="0.1 0 0" rpy="0 0 0"/>{axes[1]}</constraint>')
    transmissions = "".join(
        f'<transmission name="{name}_transmission"><type>transmission_interface/SimpleTransmission</type>'
        f'<joint name="{name}"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>'
        f'</joint><actuator name="{name}_motor"><mechanicalReduction>1</mechanicalReduction></actuator>'
        '</transmission>' for name in ("j1", "jb"))
    values = "".join(f'<joint name="{name}" value="{value!r}"/>' for name, value in home.items())
    reference = ('<link name="reference"/><joint name="reference_joint" type="fixed"><parent link="world"/>'
                 '<child link="reference"/><origin xyz="0.1 -0.2 0.05" rpy="0.5 -0.4 0.3"/></joint>') if tilted else ""
    where = ' reference="reference"' if tilted else ""
    return (f'<robot name="spatial_{kind}_loop"><link name="world"/>{body}{reference}{cut}{transmissions}'
            f'<redres><task frame="effector" coordinates="{coordinates}"{where}/><home>{values}</home></redres></robot>')
