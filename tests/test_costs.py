"""Every registered cost: gradient against central finite differences of H(IK(X, zeta)).

Also the closed forms of H2 and H3 against the paper's formulas, the weighted sum, the
registry and the TOML-facing errors.
"""

from __future__ import annotations

import numpy as np
import pytest

from redres.costs import COSTS, Cost, KinematicPoints, WeightedSum, build_cost
from redres.exceptions import ConfigError, CostNotFound

from bundled import VARIANTS, load_variant
from reference import prrr_closed_form as cf

REDUNDANT_VARIANTS = [v for v in VARIANTS if VARIANTS[v]]
NEEDS_OPTIONS = {"clearance": "needs obstacles", "self_clearance": "needs <collision> elements"}
"""Costs that need options or collision geometry to apply (gradients checked in their own tests), and their error."""


def _at(cost, robot, q):
    """Value and gradient of ``cost`` at one configuration."""
    values, gradients = cost.evaluate(KinematicPoints(robot, q))
    assert values.shape == (1,) and gradients.shape == (1, len(robot.redundant_names))
    return values[0], gradients[0]


def _numeric_gradient(cost, robot, pose, zeta, q, step: float = 1e-6) -> np.ndarray:
    """dH/dzeta by central differences of H(IK(pose, zeta +- step e_j))."""
    numeric = np.empty(len(zeta))
    for j in range(len(zeta)):
        offset = np.zeros(len(zeta))
        offset[j] = step
        plus = _at(cost, robot, robot.inverse_kinematics(pose, zeta + offset, q_guess=q))[0]
        minus = _at(cost, robot, robot.inverse_kinematics(pose, zeta - offset, q_guess=q))[0]
        numeric[j] = (plus - minus) / (2 * step)
    return numeric


def _cases(robot, count: int, seed: int):
    generator = np.random.default_rng(seed)
    cases = []
    while len(cases) < count:
        pose = generator.uniform([-0.05, -0.05, -0.2], [0.05, 0.05, 0.2])
        zeta = generator.uniform(-0.15, 0.15, len(robot.redundant_names))
        try:
            q = robot.inverse_kinematics(pose, zeta, mode=robot.home_mode)
        except Exception:
            continue
        cases.append((pose, zeta, q))
    return cases


@pytest.mark.parametrize("name", COSTS.available())
def test_a_registered_cost_bears_its_registry_name(name):
    assert COSTS.get(name).name == name


@pytest.mark.parametrize("variant", REDUNDANT_VARIANTS)
@pytest.mark.parametrize("name", COSTS.available())
def test_gradient_matches_finite_differences(variant, name):
    robot = load_variant(variant)
    if name in NEEDS_OPTIONS:  # a cost that does not apply without options says so at construction
        with pytest.raises(ConfigError, match=NEEDS_OPTIONS[name]):
            COSTS.get(name)(robot)
        return
    cost = COSTS.get(name)(robot)
    for pose, zeta, q in _cases(robot, 8, seed=11):
        gradient = _at(cost, robot, q)[1]
        numeric = _numeric_gradient(cost, robot, pose, zeta, q)
        scale = max(1.0, np.abs(numeric).max())
        np.testing.assert_allclose(gradient, numeric, atol=1e-6 * scale, rtol=1e-6)


def _closed_form_values(robot, variant, pose, zeta, q):
    full = np.zeros(3)
    full[list(VARIANTS[variant])] = zeta
    theta = np.array([q[robot.model.joints[robot.model.getJointId(f"theta_{i}")].idx_q] for i in (1, 2, 3)])
    beta = theta + np.array([q[robot.model.joints[robot.model.getJointId(f"beta_{i}")].idx_q] for i in (1, 2, 3)])
    return full, theta, beta


@pytest.mark.parametrize("variant", REDUNDANT_VARIANTS)
def test_values_match_the_paper_formulas(variant):
    robot = load_variant(variant)
    geometry = cf.GEOMETRY
    l_t = np.hypot(geometry.l2, geometry.l3)
    zeta_max = 0.2492
    for pose, zeta, q in _cases(robot, 5, seed=5):
        full, theta, beta = _closed_form_values(robot, variant, pose, zeta, q)
        h2 = -np.sum((l_t - cf.distances_AC(pose, full)) ** 2)                          # eq. 21
        h3 = np.sum(1 / (zeta - zeta_max) - 1 / (zeta + zeta_max))                      # eq. 22
        singular = np.linalg.svd(cf.jacobian(pose, full, theta, beta, VARIANTS[variant]), compute_uv=False)
        h1 = -singular[0] / (singular[1] * singular[2])                                  # eq. 19
        assert _at(COSTS.get("link_distance")(robot), robot, q)[0] == pytest.approx(h2, rel=1e-10, abs=1e-14)
        assert _at(COSTS.get("stroke_barrier")(robot), robot, q)[0] == pytest.approx(h3, rel=1e-12)
        assert _at(COSTS.get("jacobian_isotropy")(robot), robot, q)[0] == pytest.approx(h1, rel=1e-9)


@pytest.mark.parametrize("variant", REDUNDANT_VARIANTS)
def test_a_batch_gives_what_each_configuration_gives(variant):
    robot = load_variant(variant)
    cost = build_cost(robot, {"jacobian_isotropy": 0.75, "link_distance": 75.0, "stroke_barrier": 0.025})
    # more than a few: the batch goes through the stacked kinematics, one configuration through Pinocchio
    configurations = np.array([q for _, _, q in _cases(robot, 10, seed=3)])
    values, gradients = cost.evaluate(KinematicPoints(robot, configurations))
    for k, q in enumerate(configurations):
        value, gradient = _at(cost, robot, q)
        # two kinematics, so H1's round-off (it loses 2 log10(cond J) of 16 digits) shows
        assert values[k] == pytest.approx(value, rel=1e-10)
        np.testing.assert_allclose(gradients[k], gradient, rtol=1e-10, atol=1e-11 * np.abs(gradient).max())


def test_barrier_is_minus_infinity_outside_the_stroke():
    robot = load_variant("PRRR+2RRR")
    q = robot.inverse_kinematics([0.0, 0.0, 0.0], [0.0])
    q[robot.redundant_q] = 0.26  # beyond the 0.2492 m stroke (not closed: only the barrier reads it)
    assert _at(COSTS.get("stroke_barrier")(robot), robot, q)[0] == -np.inf


def test_weighted_sum_is_the_sum_of_its_terms():
    robot = load_variant("3PRRR")
    q = _cases(robot, 1, seed=2)[0][2]
    weights = {"jacobian_isotropy": 0.5, "link_distance": 3.0, "stroke_barrier": 0.01}
    total, gradient = _at(build_cost(robot, weights), robot, q)
    expected_value, expected_gradient = 0.0, 0.0
    for name, weight in weights.items():
        value, term = _at(COSTS.get(name)(robot), robot, q)
        expected_value, expected_gradient = expected_value + weight * value, expected_gradient + weight * term
    assert total == pytest.approx(expected_value, rel=1e-12)
    np.testing.assert_allclose(gradient, expected_gradient, rtol=1e-12)


def test_user_cost_registers_by_name_and_is_used():
    robot = load_variant("3PRRR")

    class CentredCarriages(Cost):
        def evaluate(self, points):
            return -np.sum(points.redundant**2, axis=1), -2.0 * points.redundant

    COSTS.register("test_centred_carriages")(CentredCarriages)
    assert CentredCarriages(robot).name == "test_centred_carriages"  # the name, given once, in the decorator
    with pytest.raises(ValueError, match="already registered as 'test_centred_carriages'"):
        COSTS.register("test_other_name")(CentredCarriages)
    q = robot.inverse_kinematics([0.0, 0.0, 0.0], [0.1, 0.0, -0.1])
    value, gradient = _at(build_cost(robot, {"test_centred_carriages": 2.0}), robot, q)
    assert value == pytest.approx(-0.04)
    np.testing.assert_allclose(gradient, [-0.4, 0.0, 0.4])


def test_frame_positions_of_a_user_cost():
    """A user's H2 in numpy from ``points.frame_positions``: its gradient against finite differences
    of the inverse kinematics, and both against the compiled H2."""
    robot = load_variant("3PRRR")
    frames = [f for pair in robot.description.distances for f in (pair.frame_a, pair.frame_b)]
    references = np.array([pair.reference for pair in robot.description.distances])

    class NumpyLinkDistance(Cost):
        name = "test_numpy_link_distance"

        def evaluate(self, points):
            positions, derivatives = points.frame_positions(frames)
            offsets, d_offsets = positions[:, 1::2] - positions[:, 0::2], derivatives[:, 1::2] - derivatives[:, 0::2]
            distances = np.linalg.norm(offsets, axis=2)
            rates = np.einsum("npr,nprj->npj", offsets / distances[:, :, None], d_offsets)
            deviations = references - distances
            return -np.sum(deviations**2, axis=1), 2.0 * np.einsum("np,npj->nj", deviations, rates)

    user, compiled = NumpyLinkDistance(robot), COSTS.get("link_distance")(robot)
    for pose, zeta, q in _cases(robot, 4, seed=12):
        value, gradient = _at(user, robot, q)
        numeric = _numeric_gradient(user, robot, pose, zeta, q)
        np.testing.assert_allclose(gradient, numeric, atol=1e-6 * max(1.0, np.abs(numeric).max()), rtol=1e-6)
        expected_value, expected_gradient = _at(compiled, robot, q)
        assert value == pytest.approx(expected_value, rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(gradient, expected_gradient, rtol=1e-10, atol=1e-14)


def test_unknown_cost_and_bad_weights_are_errors():
    robot = load_variant("3PRRR")
    with pytest.raises(CostNotFound, match="no cost named 'h4'.*jacobian_isotropy"):
        build_cost(robot, {"h4": 1.0})
    for weight in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="link_distance"):
            build_cost(robot, {"link_distance": weight})
    with pytest.raises(ConfigError):
        WeightedSum([(-0.1, COSTS.get("stroke_barrier")(robot))])


@pytest.mark.parametrize("size", [1, 2, 3, 6])
def test_h1_eigen_decomposition_matches_lapack(size):
    """H1's Jacobi eigen-decomposition against LAPACK's, on Gram matrices spanning 12 decades and
    on matrices with a repeated eigenvalue (where only the eigenspace is determined)."""
    from redres.costs.cost_kernels import symmetric_eigen

    generator = np.random.default_rng(size)
    for trial in range(100):
        if trial % 4 == 0 and size > 1:
            basis = np.linalg.qr(generator.standard_normal((size, size)))[0]
            matrix = basis @ np.diag(np.sort(generator.choice([1.0, 2.0], size))) @ basis.T
        else:
            factor = generator.standard_normal((size, size)) * 10.0 ** generator.uniform(-6, 6, size)
            matrix = factor @ factor.T
        eigenvalues, vectors = np.empty(size), np.empty((size, size))
        symmetric_eigen(matrix.copy(), eigenvalues, vectors)
        expected = np.linalg.eigvalsh(matrix)
        scale = np.abs(expected).max()
        np.testing.assert_allclose(eigenvalues, expected, rtol=0, atol=1e-14 * scale)
        np.testing.assert_allclose(vectors.T @ vectors, np.eye(size), atol=1e-14)
        np.testing.assert_allclose(vectors @ np.diag(eigenvalues) @ vectors.T, matrix, atol=1e-14 * scale)
