"""TreeKinematics against Pinocchio, configuration by configuration, on the native and fallback paths."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from redres.model.tree_kinematics import TreeKinematics

from bundled import load_variant

LWA = pin.LOCAL_WORLD_ALIGNED


def _unit(*axis: float) -> str:
    """A URDF axis attribute, normalized."""
    vector = np.array(axis) / np.linalg.norm(axis)
    return " ".join(repr(float(x)) for x in vector)


def _link(name: str) -> str:
    """A URDF link with a unit inertia."""
    return (f'<link name="{name}"><inertial><mass value="1"/><origin xyz="0 0 0"/>'
            f'<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _joint(name: str, kind: str, parent: str, child: str, xyz: str, rpy: str, axis: str) -> str:
    """A URDF joint, its origin given as xyz [m] and rpy [rad]."""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
            f'<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>')


SPATIAL_URDF = "".join([
    '<robot name="spatial">',
    *(_link(name) for name in ("base", "l1", "l2", "l3", "l4", "l5", "b1", "b2", "tool")),
    _joint("r1", "revolute", "base", "l1", "0.1 -0.2 0.3", "0.3 -0.5 0.7", _unit(0.3, 0.5, 0.81)),
    _joint("p1", "prismatic", "l1", "l2", "0.4 0.1 -0.2", "-0.2 0.1 1.1", _unit(-0.2, 0.7, 0.4)),
    _joint("r2", "revolute", "l2", "l3", "0 0.5 0", "1.2 0 -0.4", "1 0 0"),
    _joint("p2", "prismatic", "l3", "l4", "0.2 0 0.1", "0 0.6 0", "0 0 1"),
    _joint("r3", "revolute", "l4", "l5", "-0.3 0.2 0.25", "0.1 0.2 0.3", "0 0 -1"),
    _joint("rb1", "revolute", "l2", "b1", "0.3 -0.1 0.05", "-0.7 0.3 0.2", _unit(-0.6, 0.1, 0.3)),
    _joint("pb2", "prismatic", "b1", "b2", "0.1 0.1 0.1", "0.5 0.5 0.5", "0 1 0"),
    _joint("tool_joint", "fixed", "l5", "tool", "0.05 0.1 0.2", "0.4 -0.3 0.9", "1 0 0"),
    "</robot>"])
"""A spatial tree: unaligned revolute and prismatic axes, a branch at l2 and a fixed tool frame."""
CONTINUOUS_URDF = (SPATIAL_URDF.replace('name="r2" type="revolute"', 'name="r2" type="continuous"')
                   .replace('name="rb1" type="revolute"', 'name="rb1" type="continuous"'))
"""The spatial tree with two 'continuous' joints (q = (cos, sin)), one along an axis of its frame
(Pinocchio's RUBX), one not (RevoluteUnboundedUnaligned)."""


Steps = list[tuple[pin.JointModel, pin.SE3]]
"""Joints in a chain at one place, each placed after the one before."""


def _spherical_tree(ball=lambda name: pin.JointModelSpherical(), steps=None) -> pin.Model:
    """The spatial tree with its r2 and rb1 joints made spherical (Pinocchio's URDF parser gives none),
    a third spherical joint at the end of the chain and a frame on each joint.

    Args:
        ball: Makes the joint that replaces each of the three, given its name.
        steps: Instead, the chain of joints that replaces each of them (same velocities in the same
            order), given its name; the frames ride on the last.
    """
    urdf = pin.buildModelFromXML(SPATIAL_URDF)
    model, ids = pin.Model(), {0: 0}

    def add(parent: int, name: str, joint: pin.JointModel, placement: pin.SE3) -> int:
        if name not in ("r2", "rb1", "s3"):
            chain = [(joint, pin.SE3.Identity())]
        else:
            chain = steps(name) if steps else [(ball(name), pin.SE3.Identity())]
        for k, (step, offset) in enumerate(chain):
            parent = model.addJoint(parent, step, (placement if k == 0 else pin.SE3.Identity()) * offset,
                                    name if k == len(chain) - 1 else f"{name}_{k}")
        return parent

    for i in range(1, urdf.njoints):
        ids[i] = add(ids[urdf.parents[i]], urdf.names[i], urdf.joints[i], urdf.jointPlacements[i])
    rotation = pin.rpy.rpyToMatrix(0.2, -0.4, 0.9)
    end = add(ids[urdf.getJointId("r3")], "s3", pin.JointModelSpherical(),
              pin.SE3(rotation, np.array([0.1, -0.2, 0.15])))
    for j, name in enumerate(list(urdf.names)[1:] + ["s3"], start=1):
        placement = pin.SE3(pin.rpy.rpyToMatrix(0.1 * j, 0.3, -0.2), np.array([0.05 * j, 0.1, -0.07]))
        model.addFrame(pin.Frame(f"{name}_frame", model.getJointId(name), placement, pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("tool", end, pin.SE3(rotation.T, np.array([0.3, 0.1, -0.2])), pin.FrameType.OP_FRAME))
    return model


_AXES = {"r2": (np.array([0.0, 0.6, 0.8]), np.array([1.0, 0.0, 0.0])),
         "rb1": (np.array([0.48, 0.6, -0.64]), np.array([0.8, 0.0, 0.6])),
         "s3": (np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]))}
"""The two axes of each universal joint: orthogonal, and (s3) along axes of the joint's frame."""
_PLACE = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.2, 0.5), np.array([0.02, -0.03, 0.05]))
_AXIS = np.array([0.36, 0.48, 0.8])


def _revolute(axis: np.ndarray) -> pin.JointModel:
    return pin.JointModelRevoluteUnaligned(axis)


def _composite(name: str) -> pin.JointModel:
    """A composite of an unbounded revolute (q = (cos, sin)), a helical and a prismatic joint, placed."""
    joint = pin.JointModelComposite()
    for part, placement in _composite_steps(name):
        joint.addJoint(part, placement)
    return joint


def _composite_steps(name: str) -> Steps:
    return [(pin.JointModelRUBY(), _PLACE), (pin.JointModelHelicalUnaligned(_AXIS, 0.15), _PLACE.inverse()),
            (pin.JointModelPrismaticUnaligned(_AXES[name][1]), _PLACE)]


CHAINED = {
    "spatial ZYX": (lambda name: pin.JointModelSphericalZYX(),
                    lambda name: [(pin.JointModelRZ(), pin.SE3.Identity()), (pin.JointModelRY(), pin.SE3.Identity()),
                                  (pin.JointModelRX(), pin.SE3.Identity())]),
    "spatial universal": (lambda name: pin.JointModelUniversal(*_AXES[name]),
                          lambda name: [(_revolute(a), pin.SE3.Identity()) for a in _AXES[name]]),
    "spatial translation": (lambda name: pin.JointModelTranslation(),
                            lambda name: [(joint, pin.SE3.Identity()) for joint in (
                                pin.JointModelPX(), pin.JointModelPY(), pin.JointModelPZ())]),
    "spatial composite": (_composite, _composite_steps),
}
"""Trees whose r2, rb1 and s3 are joints of several velocities that Pinocchio's motion subspace
gives in the joint's moved frame (so Pinocchio's Jacobian variation leaves out their motion
subspace's own derivative), and each one's twin: the same chain of one-velocity joints."""


PLANAR_URDF = (SPATIAL_URDF.replace('name="p2" type="prismatic"', 'name="p2" type="planar"')
               .replace('name="rb1" type="revolute"', 'name="rb1" type="planar"'))
"""The spatial tree with two planar joints (q = (x, y, cos, sin)); loaded on a free-flyer."""


def _robot_data(path: str) -> str:
    """A URDF shipped by example-robot-data (its data; the Python loaders are a separate package)."""
    try:
        root = importlib.metadata.distribution("example-robot-data").locate_file(
            "cmeel.prefix/share/example-robot-data/robots")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    file = Path(str(root)) / path
    if not file.is_file():
        pytest.skip(f"example-robot-data has no {path}")
    return str(file)


def _model(name: str) -> tuple[pin.Model, np.ndarray]:
    """A test model and a configuration to scatter random configurations around."""
    if name == "3PRRR":
        robot = load_variant("3PRRR")
        return robot.model, robot.q_home
    if name == "spatial":
        model = pin.buildModelFromXML(SPATIAL_URDF)
    elif name == "spatial continuous":
        model = pin.buildModelFromXML(CONTINUOUS_URDF)
        assert {"JointModelRUBX", "JointModelRevoluteUnboundedUnaligned"} <= {j.shortname() for j in model.joints}
    elif name == "spatial spherical":
        model = _spherical_tree(lambda name: pin.JointModelSpherical())
        assert [j.shortname() for j in model.joints].count("JointModelSpherical") == 3
    elif name in CHAINED:
        model = _spherical_tree(CHAINED[name][0])
    elif name == "spatial helical":  # along axes of their frames and along another axis
        model = _spherical_tree(lambda name: {"r2": pin.JointModelHX(0.2), "rb1": pin.JointModelHelicalUnaligned(
            _AXIS, -0.3)}.get(name, pin.JointModelHZ(0.1)))
    elif name == "spatial ellipsoid":
        model = _spherical_tree(lambda name: pin.JointModelEllipsoid(0.1, 0.2, 0.3))
    elif name == "spatial planar":
        model = pin.buildModelFromXML(PLANAR_URDF, pin.JointModelFreeFlyer())
        assert [j.shortname() for j in model.joints].count("JointModelPlanar") == 2
    elif name == "spatial free-flyer":
        model = pin.buildModelFromXML(SPATIAL_URDF, pin.JointModelFreeFlyer())
    elif name == "solo12":
        model = pin.buildModelFromUrdf(_robot_data("solo_description/robots/solo12.urdf"), pin.JointModelFreeFlyer())
    else:
        model = pin.buildModelFromUrdf(_robot_data({"ur5": "ur_description/urdf/ur5_robot.urdf",
                                                    "panda": "panda_description/urdf/panda.urdf"}[name]))
    return model, pin.neutral(model)


def _configurations(model: pin.Model, center: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` random configurations around ``center``, shape (count, nq)."""
    return np.array([pin.integrate(model, center, 0.8 * rng.standard_normal(model.nv)) for _ in range(count)])


def _assert_close(actual: np.ndarray, expected: np.ndarray, tolerance: float = 1e-12) -> None:
    """Equal to ``tolerance`` relative to the largest entry of ``expected`` (absolute below 1)."""
    np.testing.assert_allclose(actual, expected, rtol=0, atol=tolerance * max(1.0, np.abs(expected).max()))


NATIVE = ["3PRRR", "spatial", "spatial continuous", "spatial spherical", "spatial free-flyer", "spatial planar",
          "spatial helical", "solo12", "ur5", "panda"]
FALLBACK = ["spatial ellipsoid"]


@pytest.mark.parametrize("name", NATIVE + FALLBACK + list(CHAINED))
def test_matches_pinocchio(name: str) -> None:
    """Placements, Jacobians and (where Pinocchio's are the time derivatives) Jacobian variations."""
    model, center = _model(name)
    rng = np.random.default_rng(7)
    frames = list(range(model.nframes))
    kinematics = TreeKinematics(model, frames)
    assert kinematics.vectorized == (name not in FALLBACK)
    q = _configurations(model, center, 20, rng)
    velocity = rng.standard_normal((len(q), 2, model.nv))
    states = kinematics.evaluate(q)
    variation = kinematics.jacobian_variation(states, velocity)
    assert states.jacobians.shape == (20, len(frames), 6, model.nv)
    assert variation.shape == (20, 2, len(frames) * 6, model.nv)
    variation = variation.reshape(20, 2, len(frames), 6, model.nv)
    data = model.createData()
    for n, configuration in enumerate(q):
        pin.computeJointJacobians(model, data, configuration)
        pin.updateFramePlacements(model, data)
        _assert_close(states.positions[n], np.array([data.oMf[f].translation for f in frames]))
        _assert_close(states.rotations[n], np.array([data.oMf[f].rotation for f in frames]))
        _assert_close(states.jacobians[n], np.array([pin.getFrameJacobian(model, data, f, LWA) for f in frames]))
        for d in range(2 if name not in CHAINED else 0):
            pin.computeJointJacobiansTimeVariation(model, data, configuration, velocity[n, d])
            pin.updateFramePlacements(model, data)
            _assert_close(variation[n, d],
                          np.array([pin.getFrameJacobianTimeVariation(model, data, f, LWA) for f in frames]))


@pytest.mark.parametrize("name", list(CHAINED))
def test_joints_of_several_velocities_match_their_twins(name: str) -> None:
    """Placements, Jacobians and variations of the tree against Pinocchio's on its twin (the same
    chains of one-velocity joints, whose motion subspaces are constant)."""
    model, twin = _model(name)[0], _spherical_tree(steps=CHAINED[name][1])
    assert (model.nq, model.nv) == (twin.nq, twin.nv) and model.njoints < twin.njoints
    names = [f.name for f in model.frames if f.type == pin.FrameType.OP_FRAME]
    kinematics = TreeKinematics(model, [model.getFrameId(n) for n in names])
    frames = [twin.getFrameId(n) for n in names]
    rng = np.random.default_rng(11)
    q = _configurations(model, pin.neutral(model), 10, rng)
    velocity = rng.standard_normal((len(q), 2, model.nv))
    states = kinematics.evaluate(q)
    variation = kinematics.jacobian_variation(states, velocity).reshape(len(q), 2, len(frames), 6, model.nv)
    data = twin.createData()
    for n, configuration in enumerate(q):
        pin.computeJointJacobians(twin, data, configuration)
        pin.updateFramePlacements(twin, data)
        _assert_close(states.positions[n], np.array([data.oMf[f].translation for f in frames]))
        _assert_close(states.jacobians[n], np.array([pin.getFrameJacobian(twin, data, f, LWA) for f in frames]))
        for d in range(2):
            pin.computeJointJacobiansTimeVariation(twin, data, configuration, velocity[n, d])
            pin.updateFramePlacements(twin, data)
            _assert_close(variation[n, d], np.array([pin.getFrameJacobianTimeVariation(twin, data, f, LWA)
                                                     for f in frames]))


def test_frame_subset_keeps_order() -> None:
    model, center = _model("spatial")
    frames = [model.getFrameId("tool"), 0, model.getFrameId("b2"), model.getFrameId("l3")]
    q = _configurations(model, center, 3, np.random.default_rng(1))
    full = TreeKinematics(model, range(model.nframes)).evaluate(q)
    subset = TreeKinematics(model, frames).evaluate(q)
    np.testing.assert_array_equal(subset.positions, full.positions[:, frames])
    np.testing.assert_array_equal(subset.jacobians, full.jacobians[:, frames])


@pytest.mark.parametrize("name", ["spatial", "spatial spherical", "spatial free-flyer"])
def test_variation_of_chosen_rows_only(name: str) -> None:
    model, center = _model(name)
    rng = np.random.default_rng(3)
    kinematics = TreeKinematics(model, range(model.nframes))
    states = kinematics.evaluate(_configurations(model, center, 8, rng))  # more than a few: the stacked path
    velocity = rng.standard_normal((8, 2, model.nv))
    full = kinematics.jacobian_variation(states, velocity).reshape(8, 2, model.nframes, 6, model.nv)
    slots, components = np.array([4, 0, 4, 2]), np.array([1, 5, 3, 0])
    rows = kinematics.jacobian_variation(states, velocity, rows=(slots, components))
    np.testing.assert_array_equal(rows, full[:, :, slots, components])


@pytest.mark.parametrize("name", ["spatial", "spatial continuous", "spatial spherical", "spatial planar", "3PRRR",
                                  "spatial helical", *CHAINED])
def test_variation_is_time_derivative(name: str) -> None:
    model, center = _model(name)
    rng = np.random.default_rng(3)
    kinematics = TreeKinematics(model, range(model.nframes))
    q = _configurations(model, center, 8, rng)  # more than a few: the stacked path
    velocity = rng.standard_normal((len(q), 1, model.nv))
    variation = kinematics.jacobian_variation(kinematics.evaluate(q), velocity)[:, 0].reshape(
        len(q), model.nframes, 6, model.nv)
    eps = 1e-5
    ahead, behind = ([pin.integrate(model, qn, sign * eps * vn[0]) for qn, vn in zip(q, velocity)] for sign in (1, -1))
    difference = (kinematics.evaluate(np.array(ahead)).jacobians
                  - kinematics.evaluate(np.array(behind)).jacobians) / (2 * eps)
    _assert_close(variation, difference, 1e-6)


@pytest.mark.parametrize("name", ["spatial continuous", "spatial spherical", "spatial planar", "spatial composite"])
def test_configurations_move_as_pinocchio_moves_them(name: str) -> None:
    """integrate and difference against Pinocchio's, steps of any size (up to half a turn back)."""
    model, center = _model(name)
    rng = np.random.default_rng(5)
    kinematics = TreeKinematics(model, [0])
    q = _configurations(model, center, 12, rng)
    velocity = 1.5 * rng.standard_normal((12, model.nv))
    velocity[0] = 0.0
    if name not in ("spatial continuous", "spatial composite"):
        velocity[1] *= 1e-9  # exp3 and log3 near zero (Pinocchio's SO(2) difference rounds such angles to 0)
    moved = kinematics.integrate(q, velocity)
    _assert_close(moved, np.array([pin.integrate(model, a, b) for a, b in zip(q, velocity)]), 1e-14)
    _assert_close(kinematics.difference(q, moved), np.array([pin.difference(model, a, b) for a, b in zip(q, moved)]),
                  1e-12)


def test_rejects_bad_shapes() -> None:
    model, center = _model("spatial")
    kinematics = TreeKinematics(model, [0])
    with pytest.raises(ValueError, match="q must have shape"):
        kinematics.evaluate(center)
    states = kinematics.evaluate(center[None])
    with pytest.raises(ValueError, match="velocity must have shape"):
        kinematics.jacobian_variation(states, np.zeros((1, model.nv)))
