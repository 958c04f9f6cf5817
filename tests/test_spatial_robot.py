"""The bundled hexapod (6-UPS, 6-PUPS): its description against the closed forms of
tests/reference/hexapod_closed_form.py, and its default task's type-II singularity."""

import numpy as np
import pinocchio as pin
import pytest
from reference import hexapod_closed_form as hexapod

from redres.model.description import expand_xacro, parse_urdf
from redres.model.loading import bundled_robots
from redres.tasks import load_task

VARIANTS = ("6-UPS", "6-PUPS")


def _description(variant: str):
    path = bundled_robots()["hexapod"]
    return parse_urdf(expand_xacro(path, {"variant": variant}), path, {"variant": variant})


def _default_task():
    description = _description("6-PUPS")
    return load_task(description.default_task)


def _configuration(model: pin.Model, pose: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    """q from the closed forms: virtual joints from the pose (R = Rz(yaw) Ry(pitch) Rx(roll)),
    U angles and leg lengths from the legs."""
    q = pin.neutral(model)
    x, r = hexapod.platform(pose)
    roll, pitch, yaw = pin.rpy.matrixToRpy(r)
    u1, u2 = hexapod.u_angles(pose, zeta)
    values = dict(x=x[0], y=x[1], z=x[2], yaw=yaw, pitch=pitch, roll=roll)
    for i in range(6):
        values.update({f"u1_{i + 1}": u1[i], f"u2_{i + 1}": u2[i], f"l_{i + 1}": hexapod.leg_lengths(pose, zeta)[i]})
        if model.existJointName(f"zeta_{i + 1}"):
            values[f"zeta_{i + 1}"] = zeta[i]
    for name, value in values.items():
        q[model.joints[model.getJointId(name)].idx_q] = value
    return q


@pytest.mark.parametrize("variant", VARIANTS)
def test_tree_closes_at_the_closed_form_inverse_kinematics(variant):
    """At U angles and leg lengths from the closed forms, Pinocchio's rod tips meet the platform's
    S joints (the loops close) and the U centres sit on the carriages' rails."""
    description = _description(variant)
    model = pin.buildModelFromXML(description.urdf)
    data = model.createData()
    assert model.nv == (30 if variant == "6-PUPS" else 24) and len(description.loops) == 6
    assert [a.joint for a in description.actuators] == [f"l_{i}" for i in range(1, 7)] + (
        [f"zeta_{i}" for i in range(1, 7)] if variant == "6-PUPS" else [])
    task = _default_task()
    generator = np.random.default_rng(3)
    for k in np.linspace(0, len(task.poses) - 1, 9).astype(int):
        zeta = generator.uniform(-0.1, 0.1, 6) if variant == "6-PUPS" else np.zeros(6)
        pose = task.poses[k]
        pin.framesForwardKinematics(model, data, _configuration(model, pose, zeta))
        legs = hexapod.joints(pose, zeta)
        for i in range(6):
            tip = data.oMf[model.getFrameId(f"rod_{i + 1}")].translation
            assert np.allclose(tip, data.oMf[model.getFrameId(f"S_{i + 1}")].translation, atol=1e-12)
            assert np.allclose(tip, legs["P"][i], atol=1e-12)
            assert np.allclose(data.oMf[model.getFrameId(f"U_{i + 1}")].translation, legs["B"][i], atol=1e-12)


def test_description_figures_match_the_reference():
    """Home leg lengths, leg and U limits as the reference states them."""
    description = _description("6-PUPS")
    model = pin.buildModelFromXML(description.urdf)
    home = hexapod.leg_lengths(np.zeros(6))
    for i in range(6):
        assert description.home[f"l_{i + 1}"] == pytest.approx(home[i], abs=1e-12)
        joint = model.joints[model.getJointId(f"l_{i + 1}")]
        assert model.lowerPositionLimit[joint.idx_q] == pytest.approx(hexapod.L_LIMITS[0])
        assert model.upperPositionLimit[joint.idx_q] == pytest.approx(hexapod.L_LIMITS[1])
        u = model.joints[model.getJointId(f"u1_{i + 1}")]
        assert model.upperPositionLimit[u.idx_q] == pytest.approx(hexapod.U_MAX)
        zeta = model.joints[model.getJointId(f"zeta_{i + 1}")]
        assert model.upperPositionLimit[zeta.idx_q] == pytest.approx(hexapod.ZETA_MAX)


def test_default_task_meets_the_6ups_singularity_that_carriages_avoid():
    """Along the default task det A of the 6-UPS changes sign twice, at a turn of ~90 deg about the
    vertical (Fichter's singularity); with the carriages at zeta_i = 0.06 m/rad * rz it keeps its
    sign, and the legs and U joints stay within their limits in both cases."""
    task = _default_task()
    assert task.coordinates == ("x", "y", "z", "rx", "ry", "rz")
    det = np.linalg.det(hexapod.singularity_matrices(task.poses)[0])
    changes = np.flatnonzero(np.diff(np.sign(det)))
    assert len(changes) == 2
    assert np.allclose(np.degrees(task.poses[changes, 5]), 90.0, atol=0.5)
    zeta = np.clip(0.06 * task.poses[:, 5:6], -hexapod.ZETA_MAX, hexapod.ZETA_MAX) * np.ones((1, 6))
    det_redundant = np.linalg.det(hexapod.singularity_matrices(task.poses, zeta)[0])
    assert np.all(det_redundant / det_redundant[0] > 0.1)
    for carriages in (None, zeta):
        lengths = hexapod.leg_lengths(task.poses, carriages)
        assert hexapod.L_LIMITS[0] < lengths.min() and lengths.max() < hexapod.L_LIMITS[1]
        assert np.abs(hexapod.u_angles(task.poses, carriages)).max() < hexapod.U_MAX


def test_plucker_rows_give_the_leg_rates():
    """The reference's own A and B against central differences of its leg lengths."""
    generator = np.random.default_rng(4)
    pose, zeta = np.array([0.01, -0.02, 0.03, 0.1, -0.2, 0.9]), generator.uniform(-0.1, 0.1, 6)
    twist = generator.standard_normal(6)  # (Xdot, omega) in world axes
    rate = generator.standard_normal(6)   # zeta dot
    a, b = hexapod.singularity_matrices(pose, zeta)
    step = 1e-6

    def lengths(t):
        r = pin.exp3(t * twist[3:]) @ hexapod.rotation(pose[3:])
        moved = np.concatenate([pose[:3] + t * twist[:3], pin.log3(r)])
        return hexapod.leg_lengths(moved, zeta - t * rate)

    ldot = (lengths(step) - lengths(-step)) / (2 * step)
    assert np.allclose(a @ twist, b @ np.concatenate([ldot, -rate]), atol=1e-8)
