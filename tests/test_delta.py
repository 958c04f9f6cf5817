"""The Delta written three ways (tests/data/delta/): revolute joints only (the platform at the end
of leg 1's chain, legs 2 and 3 cut at the platform), its platform on a URDF floating joint with
every leg cut to it, and Gepetto's format with two S-S rods per leg (SPHERICAL substitutions,
point cuts: six rods spinning freely). Each against the closed form of
tests/reference/delta_closed_form.py and against the others along a trajectory; the compiled
kinematics against Pinocchio's on the spherical one; the redundant PRUU+2RUU planned with either
platform."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import redres
from redres.planning import plan
from tests.reference import delta_closed_form as closed_form

DATA = Path(__file__).parent / "data" / "delta"
XACRO = DATA / "delta.urdf.xacro"


def load(variant: str, platform: str):
    return redres.load(XACRO, trust_xacro=True, variant=variant, platform=platform)


@pytest.fixture(scope="module")
def robots():
    loaded = {(variant, platform): load(variant, platform)
              for variant in ("3RUU", "PRUU+2RUU") for platform in ("leg", "floating")}
    loaded["3RUU", "spherical"] = redres.load(DATA / "spherical")
    return loaded


def _joint(robot, q: np.ndarray, name: str) -> np.ndarray:
    return q[..., robot.model.joints[robot.model.getJointId(name)].idx_q]


def _path(samples: int = 121) -> np.ndarray:
    """Platform centres [m] on a tilted circle of 6 cm radius around home, shape (samples, 3)."""
    angle = np.linspace(0.0, 2 * np.pi, samples)
    return np.column_stack([0.06 * np.cos(angle) - 0.06, 0.06 * np.sin(angle),
                            -0.42 + 0.03 * np.sin(2 * angle)])


def _carriage(samples: int = 121) -> np.ndarray:
    """A carriage motion along :func:`_path` [m], shape (samples, 1)."""
    return 0.04 * np.sin(np.linspace(0.0, 2 * np.pi, samples))[:, None]


def test_mobility_idle_freedoms_and_legs(robots) -> None:
    for (variant, platform), robot in robots.items():
        redundancy = 1 if variant == "PRUU+2RUU" else 0
        idle = 6 if platform == "spherical" else 0
        assert (robot.mobility.actuators, robot.mobility.end_effector, robot.mobility.redundancy,
                robot.mobility.idle, robot.mobility.mechanism) == (3 + redundancy, 3, redundancy, idle,
                                                                   3 + redundancy + idle)
        legs = {block.cut: block.joints for block in robot.mode_blocks if block.cut}
        if platform == "spherical":  # each rod spins alone, held by its ball joint's spin about its axis
            rods = [f"s{i}{side}" for i in (1, 2, 3) for side in "ab"]
            assert [f.joints for f in robot.idle_freedoms] == [(rod,) for rod in rods]
            assert legs == {f"rod_{rod[1:]}_tip-platform_{rod[1:]}": (f"theta_{rod[1]}", rod) for rod in rods}
        else:  # one point block per leg cut to the platform; leg 1 carries it when it is not floating
            cut = (1, 2, 3) if platform == "floating" else (2, 3)
            assert legs == {f"cut_{i}": (f"theta_{i}", f"e{i}_u", f"e{i}_w") for i in cut}
    # the floating joint's translation columns are the task: named by the joint, not by a column index
    assert robots["3RUU", "floating"].task_joint_names == ["platform_free"]


def test_inverse_kinematics_and_jacobian_against_the_closed_form(robots) -> None:
    rng = np.random.default_rng(11)
    poses = np.array([0.0, 0.0, -0.42]) + rng.uniform(-1, 1, (12, 3)) * np.array([0.08, 0.08, 0.04])
    zeta = rng.uniform(-0.05, 0.05, 12)
    for (variant, platform), robot in robots.items():
        redundant = variant == "PRUU+2RUU"
        z = zeta if redundant else np.zeros(12)
        q = robot.inverse_kinematics_path(poses, z[:, None] if redundant else np.zeros((12, 0)))
        expected = closed_form.inverse_kinematics(poses, z)
        np.testing.assert_allclose(robot.actuated(q)[:, :3], expected["theta"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(robot.pose(q), poses, rtol=0, atol=1e-9)
        np.testing.assert_allclose(robot.jacobian(q), closed_form.jacobian(poses, expected["theta"], z, redundant),
                                   rtol=0, atol=1e-9)
        if platform != "spherical":
            for i in range(3):
                for key in ("e_u", "e_w", "p_w") + (("p_u",) if i == 0 and platform == "leg" else ()):
                    name = f"{key[0]}{i + 1}_{key[2]}"
                    np.testing.assert_allclose(_joint(robot, q, name), expected[key][:, i], rtol=0, atol=1e-9,
                                               err_msg=name)


def test_the_same_delta_along_a_trajectory(robots) -> None:
    """Revolute-only, floating platform and spherical rods: the same actuated joints, platform
    positions and J (1e-9), the spherical rods' ball joints continuous and their spins held."""
    poses = _path()
    none = np.zeros((len(poses), 0))
    position = lambda r, c: r.frame_positions(c, ["platform"])[0][:, 0]  # noqa: E731
    for variant, redundant, platforms in (("3RUU", none, ("floating", "spherical")),
                                          ("PRUU+2RUU", _carriage(), ("floating",))):
        reference = robots[variant, "leg"]
        q_reference = reference.inverse_kinematics_path(poses, redundant)
        for platform in platforms:
            robot = robots[variant, platform]
            q = robot.inverse_kinematics_path(poses, redundant)
            np.testing.assert_allclose(robot.actuated(q), reference.actuated(q_reference), rtol=0, atol=1e-9)
            np.testing.assert_allclose(position(robot, q), position(reference, q_reference), rtol=0, atol=1e-9)
            np.testing.assert_allclose(robot.jacobian(q), reference.jacobian(q_reference), rtol=0, atol=1e-9)
            assert np.abs(robot.loop_residual(q)).max() < 1e-9
    robot = robots["3RUU", "spherical"]
    q = robot.inverse_kinematics_path(poses, none)
    tangent = robot.difference(np.broadcast_to(robot.q_home, q.shape), q)
    balls = []
    for freedom in robot.idle_freedoms:
        ball = robot.model.joints[robot.model.getJointId(freedom.held)].idx_v
        assert freedom.held_v == ball  # the spin about the ball's x: the rod's own axis
        balls += [ball, ball + 1, ball + 2]
        # Newton never steps along a rod's spin, but steps about the ball's other axes compose into a
        # small turn about the rod (docs/idle-freedoms.md): a few mrad here, against 0.3 rad of swing
        assert np.abs(tangent[:, freedom.held_v]).max() < 0.01
        assert np.abs(tangent[:, freedom.held_v + 1: freedom.held_v + 3]).max() > 0.1
    steps = np.abs(robot.difference(q[:-1], q[1:]))
    assert steps[:, balls].max() < 5 * steps[:, robot.actuated_v].max()


def test_compiled_kinematics_against_pinocchio_on_the_spherical_delta(monkeypatch) -> None:
    """The spherical Delta (a free-flyer, six ball joints, point cuts) runs the compiled kinematics and
    Newton; forced onto Pinocchio's per-configuration path and the numpy Newton, it gives the same."""
    fast, slow = redres.load(DATA / "spherical"), redres.load(DATA / "spherical")
    monkeypatch.setattr(slow.data.tree, "_vectorized", False)  # frames from Pinocchio, Newton in numpy
    assert fast.data.tree.vectorized and fast.equations.fast and not slow.data.tree.vectorized
    poses = _path(61)
    none = np.zeros((len(poses), 0))
    q_fast, q_slow = fast.inverse_kinematics_path(poses, none), slow.inverse_kinematics_path(poses, none)
    np.testing.assert_allclose(q_fast, q_slow, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.jacobian(q_fast), slow.jacobian(q_fast), rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.constraint_jacobian(q_fast), slow.constraint_jacobian(q_fast), rtol=0,
                               atol=1e-12)
    for maps_fast, maps_slow in zip(fast.velocity_maps(q_fast), slow.velocity_maps(q_fast)):
        np.testing.assert_allclose(maps_fast, maps_slow, rtol=0, atol=1e-10)
    actuated = fast.actuated(q_fast)
    np.testing.assert_allclose(fast.forward_kinematics(actuated[30], q_guess=q_fast[29]),
                               slow.forward_kinematics(actuated[30], q_guess=q_fast[29]), rtol=0, atol=1e-9)


def test_plans_with_and_without_a_floating_platform(robots) -> None:
    """The PRUU+2RUU's default task planned with either platform, and written in Gepetto's format
    with S-S rods (spherical joints, a free-flyer, 6 idle freedoms: tests/data/delta/spherical_carriage):
    the same plan (the same J and carriage), its motors those of the closed form at its carriage,
    within their limits."""
    plans = {platform: plan(robots["PRUU+2RUU", platform]) for platform in ("leg", "floating")}
    spherical = redres.load(DATA / "spherical_carriage")
    assert spherical.mobility.idle == 6 and spherical.redundant_names == ["zeta_1"]
    plans["spherical"] = plan(spherical, DATA / "tasks" / "pick_and_place.toml", DATA / "plan.toml")
    leg = plans["leg"]
    for other in ("floating", "spherical"):
        np.testing.assert_allclose(plans[other].zeta, leg.zeta, rtol=0, atol=1e-9)
        np.testing.assert_allclose(plans[other].actuated, leg.actuated, rtol=0, atol=1e-9)
    robot = robots["PRUU+2RUU", "leg"]
    for result in plans.values():
        expected = closed_form.inverse_kinematics(result.pose, result.zeta[:, 0])
        np.testing.assert_allclose(result.actuated[:, :3], expected["theta"], rtol=0, atol=1e-9)
        lower, upper = robot.lower[robot.actuated_q], robot.upper[robot.actuated_q]
        assert np.all(result.actuated >= lower - 1e-9) and np.all(result.actuated <= upper + 1e-9)
        assert np.all(np.sign(result.det_a) == np.sign(result.det_a[0]))


def test_plans_of_the_delta_without_redundancy(robots) -> None:
    """The 3RUU's plans (the inverse kinematics alone) along the pick-and-place, written three ways:
    the motors of the closed form (1e-9), the loops closed."""
    for platform in ("leg", "floating", "spherical"):
        robot = robots["3RUU", platform]
        result = plan(robot, DATA / "tasks" / "pick_and_place.toml")
        np.testing.assert_allclose(result.actuated, closed_form.inverse_kinematics(result.pose)["theta"], rtol=0,
                                   atol=1e-9)
        assert np.abs(robot.loop_residual(result.q)).max() < 1e-9
