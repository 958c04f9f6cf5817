"""The measured facts behind the README's reading of Table 2's units."""

from __future__ import annotations

import numpy as np
import pytest

from bundled import load_variant


def _scaled(jacobian: np.ndarray, robot, scale: float) -> np.ndarray:
    """J with lengths in 1/scale m (scale = 1000: millimetres)."""
    task = np.array([scale if c in ("x", "y", "z") else 1.0 for c in robot.task_coordinates])
    actuated = np.array([scale if n.startswith("zeta") else 1.0 for n in robot.actuated_names])
    return jacobian * task[:, None] / actuated[None, :]


def test_singular_values_of_j_match_the_papers_description_in_si_not_in_mm():
    robot = load_variant("3PRRR")
    q = robot.inverse_kinematics([0.0, 0.0, 0.0], [0.05, 0.05, 0.05])
    si = np.linalg.svd(robot.jacobian(q), compute_uv=False)
    mm = np.linalg.svd(_scaled(robot.jacobian(q), robot, 1000.0), compute_uv=False)
    np.testing.assert_allclose(si, [9.82, 0.753, 0.753], rtol=2e-3)
    np.testing.assert_allclose(mm, [131.4, 131.4, 1.71], rtol=2e-3)
    assert si[0] > 10 * si[1] and si[1] == pytest.approx(si[2], rel=1e-6)  # sigma1 >> sigma2 ~ sigma3
    assert mm[0] == pytest.approx(mm[1], rel=1e-3) and mm[1] > 50 * mm[2]  # not what the paper shows


def test_barrier_push_five_centimetres_from_the_stroke_end():
    """README: in SI, c3 = 0.025 pushes back at about 10 m/s 5 cm from a stroke end."""
    from redres.costs import COSTS, KinematicPoints

    robot = load_variant("PRRR+2RRR")
    q = robot.inverse_kinematics([0.0, 0.0, 0.0], [0.2])
    gradient = COSTS.get("stroke_barrier")(robot).evaluate(KinematicPoints(robot, q))[1][0]
    assert 0.025 * gradient[0] == pytest.approx(-10.2, rel=1e-2)
