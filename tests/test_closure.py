"""Loop-cut rows on a spatial tree: the Jacobians' variations against finite differences of the
Jacobians, and the Jacobians against finite differences of the residual, for every cut type."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from redres.model.closure import LoopConstraint
from redres.model.description import CutSide, LoopClosureSpec
from redres.model.tree_kinematics import TreeKinematics

from test_tree_kinematics import SPATIAL_URDF


def _side(link: str, rotation_seed: int) -> CutSide:
    rotation = pin.exp3(np.random.default_rng(rotation_seed).standard_normal(3))
    return CutSide(link, np.array([0.05, -0.02, 0.1]), rotation, np.array([0.0, 0.0, 1.0]))


@pytest.fixture(params=["revolute", "spherical", "fixed"])
def cut(request):
    model = pin.buildModelFromXML(SPATIAL_URDF)
    loop = LoopConstraint(LoopClosureSpec("cut", request.param, _side("b2", 1), _side("tool", 2)), model, (1, 0))
    kinematics = TreeKinematics(model, [loop.parent_frame, loop.child_frame])
    return model, loop, kinematics


def _configurations(model, count, seed):
    rng = np.random.default_rng(seed)
    return pin.neutral(model) + 0.6 * rng.standard_normal((count, model.nq))


def test_jacobian_variation_is_the_derivative_of_the_jacobian(cut):
    model, loop, kinematics = cut
    q = _configurations(model, 8, 4)  # any configuration: the Jacobian rows are functions of q
    velocity = np.random.default_rng(5).standard_normal((len(q), 2, model.nv))
    states = kinematics.evaluate(q)
    variations = kinematics.jacobian_variation(states, velocity).reshape(len(q), 2, 2, 6, model.nv)
    analytic = loop.jacobian_variation(states.rotations, states.jacobians, variations, velocity)
    step = 1e-6
    for d in range(2):
        ahead, behind = (kinematics.evaluate(q + sign * step * velocity[:, d]) for sign in (1, -1))
        numeric = (loop.jacobian(ahead.rotations, ahead.jacobians, full=True)
                   - loop.jacobian(behind.rotations, behind.jacobians, full=True)) / (2 * step)
        np.testing.assert_allclose(analytic[:, d], numeric, atol=1e-7)


@pytest.mark.parametrize("kind", ["revolute", "spherical", "fixed"])
def test_jacobian_is_the_derivative_of_the_residual_where_the_cut_is_closed(kind):
    for n, q in enumerate(_configurations(pin.buildModelFromXML(SPATIAL_URDF), 4, 6)):
        model = pin.buildModelFromXML(SPATIAL_URDF)
        parent = _side("b2", 1)
        # the child side placed on the tool link where the parent cut frame is at q: the cut is closed there
        tool, base = model.getFrameId("tool"), model.getFrameId("b2")
        world = TreeKinematics(model, [tool, base]).evaluate(q[None])
        on_tool = (pin.SE3(world.rotations[0, 0], world.positions[0, 0]).inverse()
                   * pin.SE3(world.rotations[0, 1], world.positions[0, 1]) * pin.SE3(parent.rotation, parent.translation))
        child = CutSide("tool", on_tool.translation, on_tool.rotation, parent.axis)
        loop = LoopConstraint(LoopClosureSpec("cut", kind, parent, child), model, (1, 0))
        kinematics = TreeKinematics(model, [loop.parent_frame, loop.child_frame])

        def residual(at):
            states = kinematics.evaluate(np.repeat(at[None], 8, axis=0))  # more than a few: the stacked path
            return loop.residual(states.positions, states.rotations, full=True)[0], states

        value, states = residual(q)
        assert np.abs(value).max() < 1e-12
        jacobian = loop.jacobian(states.rotations, states.jacobians, full=True)[0]
        step, numeric = 1e-6, np.empty_like(jacobian)
        for j in range(model.nv):
            offset = np.zeros(model.nq)
            offset[j] = step
            numeric[:, j] = (residual(q + offset)[0] - residual(q - offset)[0]) / (2 * step)
        np.testing.assert_allclose(jacobian, numeric, atol=1e-8, err_msg=f"configuration {n}")
