"""Gradient projection: the reference tracks the task, solves the BDF equations (checked by an
independent polynomial fit), converges to the flow as asked (against scipy's stiff ODE solver),
estimates its error honestly, climbs H, and starts at a maximum."""

from __future__ import annotations

import re

import numpy as np
import pytest
import scipy.integrate
import scipy.optimize

from redres.costs import PAPER_WEIGHTS, KinematicPoints, build_cost
from redres.exceptions import ConfigError, RedresError
from redres.redundancy import gradient_projection, maximize_at_pose
from redres.tasks import Task, quintic_segments

from bundled import load_variant

SI_WEIGHTS = {"jacobian_isotropy": 0.75, "link_distance": 75.0, "stroke_barrier": 0.025}


def _task(poses, durations, dt=0.002) -> Task:
    time, samples = quintic_segments(np.array(poses, dtype=float), np.array(durations, dtype=float), dt)
    return Task("test", ("x", "y", "rz"), time, samples, dt)


@pytest.fixture(scope="module")
def robot():
    return load_variant("2PRRR+RRR")


def _at(cost, robot, q):
    values, gradients = cost.evaluate(KinematicPoints(robot, q))
    return values[0], gradients[0]


def _bdf_misfit(times, zeta, gradients):
    """|p'(t_k) - grad H_k| * (t_k - t_{k-1}) at each step k >= 1 of a grid, with p the polynomial of degree
    min(4, k) through the step and the ones before it (numpy's polynomial fit, not redres' weights)."""
    misfits = []
    for k in range(1, len(times)):
        order = min(4, k)
        nodes = times[k - order: k + 1] - times[k]
        fit = np.polynomial.polynomial.polyfit(nodes, zeta[k - order: k + 1], order)
        misfits.append(np.abs(fit[1] - gradients[k]).max() * (times[k] - times[k - 1]))
    return np.array(misfits)


def test_reference_tracks_the_task_and_solves_the_bdf_equations():
    robot = load_variant("3PRRR")
    task = _task([[0.0, 0.0, 0.0], [0.03, -0.02, 0.15]], [0.2])
    cost = build_cost(robot, SI_WEIGHTS)
    reference = gradient_projection(robot, cost, task)
    assert reference.residual <= 1e-9
    assert reference.knots[0] == 0 and reference.knots[-1] == task.stages
    assert len(reference.knots) < task.stages  # a coarser grid than the task's does
    for k in range(task.stages + 1):  # every sample, knot or interpolated, is a closed configuration
        q = reference.q[k]
        np.testing.assert_allclose(robot.pose(q), task.poses[k], atol=1e-10)
        assert np.abs(robot.loop_residual(q)).max() < 1e-10
        np.testing.assert_allclose(robot.redundant(q), reference.zeta[k], atol=1e-12)
    knots = reference.knots
    values, gradients = zip(*(_at(cost, robot, reference.q[k]) for k in knots))  # one at a time
    np.testing.assert_allclose(values, reference.cost, rtol=1e-12)
    assert _bdf_misfit(task.time[knots], reference.zeta[knots], np.array(gradients)).max() < 3e-9


def _task_flow(robot, cost, waypoints, durations, times, zeta0, q0, rtol=1e-8, atol=1e-10):
    """zeta' = grad H along quintic segments between ``waypoints``, by scipy's Radau (stiff, adaptive
    steps far below the task's 2 ms where the flow is fast), the poses from the quintics themselves."""
    waypoints, durations = np.asarray(waypoints, dtype=float), np.asarray(durations, dtype=float)
    ends = np.cumsum(durations)
    last = {"q": q0}

    def right_side(t, zeta):
        segment = min(int(np.searchsorted(ends, t, side="right")), len(durations) - 1)
        tau = (t - (ends[segment] - durations[segment])) / durations[segment]
        blend = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        pose = waypoints[segment] + (waypoints[segment + 1] - waypoints[segment]) * blend
        last["q"] = robot.inverse_kinematics(pose, zeta, q_guess=last["q"], mode=robot.home_mode)
        return _at(cost, robot, last["q"])[1]

    solution = scipy.integrate.solve_ivp(right_side, (0.0, ends[-1]), zeta0, method="Radau", t_eval=times,
                                         rtol=rtol, atol=atol)
    assert solution.success
    return solution.y.T


def test_reference_meets_the_asked_accuracy_against_the_flow():
    """Local error estimates track the error against scipy's Radau, and a tighter accuracy gives a finer
    grid and a closer reference; on a fast motion, the task's 2 ms samples bound it."""
    robot = load_variant("3PRRR")
    cost = build_cost(robot, SI_WEIGHTS)
    start, end = [0.0, 0.0, 0.0], [0.03, -0.02, 0.15]
    task = _task([start, end], [0.4])
    exact = None
    errors, knots = [], []
    for accuracy in (1e-5, 1e-7):
        reference = gradient_projection(robot, cost, task, accuracy=accuracy)
        if exact is None:
            exact = _task_flow(robot, cost, [start, end], [0.4], task.time, reference.zeta[0], reference.q[0],
                               rtol=1e-11, atol=1e-13)
        errors.append(np.abs(reference.zeta - exact).max())
        knots.append(len(reference.knots))
        assert reference.error <= accuracy
        assert errors[-1] < 2.0 * accuracy  # [m]: 5.8e-6 and 4.6e-8 measured
        assert errors[-1] > 0.2 * reference.error  # the estimate is not wildly pessimistic
    assert knots[0] < knots[1] < task.stages
    fast = _task([start, [0.02, -0.015, 0.15]], [0.06])  # 0.06 s: too fast for a coarse grid
    reference = gradient_projection(robot, cost, fast, accuracy=1e-7)
    exact = _task_flow(robot, cost, [start, [0.02, -0.015, 0.15]], [0.06], fast.time, reference.zeta[0],
                       reference.q[0], rtol=1e-11, atol=1e-13)
    np.testing.assert_array_equal(reference.knots, np.arange(fast.stages + 1))
    assert np.abs(reference.zeta - exact).max() < 3.0 * reference.error  # 4.8e-6 against 4.4e-6 estimated


def test_start_is_a_local_maximum_found_by_an_independent_optimiser(robot):
    cost = build_cost(robot, SI_WEIGHTS)
    pose = np.array([0.01, 0.02, 0.05])
    q0 = robot.inverse_kinematics(pose, np.zeros(2))
    zeta, q = maximize_at_pose(robot, cost, pose, np.zeros(2), q0, robot.home_mode)
    value, gradient = _at(cost, robot, q)
    assert np.linalg.norm(gradient) < 1e-6

    def negative(z):
        return -_at(cost, robot, robot.inverse_kinematics(pose, z, q_guess=q0))[0]

    other = scipy.optimize.minimize(negative, np.zeros(2), method="Nelder-Mead",
                                    options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 4000})
    np.testing.assert_allclose(zeta, other.x, atol=1e-6)
    assert value >= -other.fun - 1e-12 * abs(value)  # H1 carries about 14 significant digits


def test_flow_at_a_frozen_pose_never_decreases_h():
    robot = load_variant("3PRRR")
    cost = build_cost(robot, SI_WEIGHTS)
    task = _task([[0.02, 0.0, 0.1], [0.02, 0.0, 0.1]], [0.4])
    reference = gradient_projection(robot, cost, task, zeta_start=np.array([0.1, -0.1, 0.05]),
                                    maximize_start=False)
    assert np.all(np.diff(reference.cost) >= -1e-9)  # round-off once converged
    assert reference.cost[-1] > reference.cost[0]


def test_task_of_another_robot_is_refused(robot):
    task = Task("xy", ("x", "y"), np.array([0.0, 0.1]), np.zeros((2, 2)), 0.1)
    with pytest.raises(ConfigError, match="coordinates"):
        gradient_projection(robot, build_cost(robot, PAPER_WEIGHTS), task)


def test_prrr_2rrr_pick_and_place_solves_bdf4_through_the_carriage_jump():
    """Table 2's weights drive PRRR+2RRR's carriage across its stroke in about 0.1 s near t = 1.7 s:
    the coarse grids cannot follow, the task's grid is marched window by window."""
    from redres.planning.pipeline import default_task

    robot = load_variant("PRRR+2RRR")
    task = default_task(robot)
    cost = build_cost(robot, PAPER_WEIGHTS)
    reference = gradient_projection(robot, cost, task)
    assert reference.residual <= 1e-9
    np.testing.assert_array_equal(reference.knots, np.arange(task.stages + 1))
    jump = np.flatnonzero((task.time > 1.5) & (task.time < 1.9))
    assert np.ptp(reference.zeta[jump]) > 0.2  # [m]: the carriage does cross its stroke here
    zeta = reference.zeta
    for k in jump:  # one configuration at a time; BDF4's classical coefficients
        np.testing.assert_allclose(robot.pose(reference.q[k]), task.poses[k], atol=1e-10)
        gradient = _at(cost, robot, reference.q[k])[1]
        derivative = (25 * zeta[k] - 48 * zeta[k - 1] + 36 * zeta[k - 2] - 16 * zeta[k - 3] + 3 * zeta[k - 4]) / 12
        np.testing.assert_allclose(derivative, task.dt * gradient, atol=3e-9)


def test_secant_update_is_symmetric_and_meets_the_secant_equation():
    from redres.redundancy.bdf import secant_update

    rng = np.random.default_rng(2)
    hessians = rng.standard_normal((5, 3, 3))
    hessians = hessians + np.swapaxes(hessians, 1, 2)
    step, change = rng.standard_normal((5, 3)), rng.standard_normal((5, 3))
    step[4] = 0.0  # no step: no information, no change
    updated = secant_update(hessians, step, change)
    np.testing.assert_allclose(updated, np.swapaxes(updated, 1, 2), atol=1e-12)
    np.testing.assert_allclose(np.einsum("kij,kj->ki", updated[:4], step[:4]), change[:4], atol=1e-12)
    np.testing.assert_array_equal(updated[4], hessians[4])


@pytest.mark.parametrize("variant", ["2PRRR+RRR", "3PRRR"])
def test_curvatures_are_the_second_derivatives_of_the_inverse_kinematics(variant):
    """W = d^2 q / dzeta_i dzeta_j against central second differences of the inverse kinematics, and
    q + V d + W[d, d] / 2 is off by O(|d|^3) (halving d divides the error by about 8; by 4 without W)."""
    robot = load_variant(variant)
    nr = len(robot.redundant_names)
    pose, zeta = np.array([0.01, -0.02, 0.1]), np.linspace(0.05, -0.04, nr)
    q = robot.inverse_kinematics(pose, zeta, mode=robot.home_mode)
    derivatives = robot.redundancy_derivatives(q, curvatures=True)
    tangents, curvatures = derivatives.tangents, derivatives.curvatures

    def closed(offset):
        return robot.inverse_kinematics(pose, zeta + offset, q_guess=q)

    h = 1e-4
    for i, j in np.ndindex(nr, nr):
        e_i, e_j = h * np.eye(nr)[i], h * np.eye(nr)[j]
        second = (closed(e_i + e_j) - closed(e_i - e_j) - closed(e_j - e_i) + closed(-e_i - e_j)) / (4 * h * h)
        np.testing.assert_allclose(curvatures[:, i, j], second, atol=1e-5 * max(1.0, np.abs(second).max()))
    direction = np.linspace(1.0, -0.5, nr)
    errors = {}
    for scale in (2e-2, 1e-2):
        delta = scale * direction
        first = q + tangents @ delta
        errors[scale] = (np.abs(closed(delta) - first).max(),
                         np.abs(closed(delta) - first - 0.5 * np.einsum("vij,i,j->v", curvatures, delta, delta)).max())
    assert 3.0 < errors[2e-2][0] / errors[1e-2][0] < 5.0
    assert 6.0 < errors[2e-2][1] / errors[1e-2][1] < 10.0


def test_configuration_guesses_move_to_second_order():
    """Guesses at zeta_r + d (|d| <= 2 mm, as the smoothing moves it) are as close to the closed
    configurations as the guesses at zeta_r itself (the knots' interpolation), to 2e-6 m; a move
    to first order, even from the exact configurations at zeta_r, is over 2e-5 m off."""
    robot = load_variant("3PRRR")
    time, samples = quintic_segments(np.array([[0, 0, 0], [0.03, -0.02, 0.2]]), np.array([1.0]), 0.002)
    task = Task("guesses", ("x", "y", "rz"), time, samples, 0.002)
    reference = gradient_projection(robot, build_cost(robot, PAPER_WEIGHTS), task)
    assert len(reference.knots) < len(time) / 4  # the guesses interpolate between knots
    interpolation = np.abs(reference.configuration_guesses(reference.zeta) - reference.q).max()
    delta = 2e-3 * np.sin(np.linspace(0.0, 6.0, len(time)))[:, None] * np.array([1.0, -0.7, 0.5])
    zeta = reference.zeta + delta
    guesses = reference.configuration_guesses(zeta)
    closed = robot.inverse_kinematics_path(task.poses, zeta, q_guess=guesses)
    first_order = reference.q + np.einsum("kvj,kj->kv", robot.velocity_maps(reference.q)[1], delta)
    assert np.abs(guesses - closed).max() <= interpolation + 2e-6  # measured: 8.0e-7, interpolation 2.6e-7
    assert np.abs(first_order - closed).max() > 2e-5  # measured: 4.1e-5, the move's second order counts


@pytest.fixture(scope="module")
def prrr_2rrr():
    robot = load_variant("PRRR+2RRR")
    return robot, build_cost(robot, PAPER_WEIGHTS)


@pytest.mark.slow
def test_march_follows_the_flow_where_a_coarse_grid_took_a_spurious_root(prrr_2rrr):
    """A coarse grid's BDF steps can land on a spurious root (a step's implicit equation has several
    where H is not concave); marched from that solution, the task's grid stayed on it (0.036 m off the
    flow for 0.1 s, found by a random search against Radau). Windows whose estimates betray it are
    solved again from zeta held still."""
    robot, cost = prrr_2rrr
    waypoints = [[-0.02, -0.09, np.radians(-5.0)], [-0.04146694, -0.12690889, -0.31812396],
                 [-0.01557899, -0.07904155, -0.19238607]]
    durations = [0.8, 1.0]
    task = _task(waypoints, durations)
    reference = gradient_projection(robot, cost, task)
    np.testing.assert_array_equal(reference.knots, np.arange(task.stages + 1))  # the march did run
    exact = _task_flow(robot, cost, waypoints, durations, task.time, reference.zeta[0], reference.q[0])
    assert np.abs(reference.zeta - exact).max() < 1e-5  # [m]: 2.6e-6 measured
    assert reference.error < 1e-5


@pytest.mark.slow
def test_a_step_across_which_the_flow_jumps_is_taken_as_a_proximal_step(prrr_2rrr):
    """Where a local maximum of H vanishes, the carriage's flow jumps 0.06 m to the next maximum, by the
    stroke barrier, in well under the task's 2 ms. No Newton iteration from the step before finds that
    step's root; the maximiser of H - |zeta - c|^2 / (2 h) does. Against Radau: the samples after the jump
    are back on the flow; within a sample of it they are off (the implicit step sees the next pose, where
    the maximum is gone, and jumps a sample early), and the error estimate flags it."""
    robot, cost = prrr_2rrr
    waypoints, durations = [[-0.02, -0.09, -0.0873], [-0.0353, -0.1046, -0.3337], [-0.0462, -0.128, 0.1162]], [0.4, 0.8]
    task = _task(waypoints, durations)
    reference = gradient_projection(robot, cost, task)
    exact = _task_flow(robot, cost, waypoints, durations, task.time, reference.zeta[0], reference.q[0])
    jumps = np.flatnonzero(np.abs(np.diff(exact[:, 0])) > 0.02)
    assert len(jumps) == 1  # Radau's samples straddle one jump of the flow, of 0.06 m
    error = np.abs(reference.zeta - exact)[:, 0]
    off = np.flatnonzero(error > 1e-4)
    assert set(off) <= {jumps[0] - 1, jumps[0], jumps[0] + 1}  # within 2 ms of the jump
    assert error[jumps[0] + 2:].max() < 1e-5  # [m]: back on the flow after it
    assert reference.error > 1e-3  # the estimate flags the jump, far above the 1e-6 asked (1.4e-2; 4.3e-2 off)
    for k in range(task.stages + 1)[::50]:
        np.testing.assert_allclose(robot.pose(reference.q[k]), task.poses[k], atol=1e-10)


def test_a_flow_that_reaches_a_ridge_of_h1_fails_naming_it():
    """H1 = -sigma_1 / (sigma_2 sigma_3) is not differentiable where sigma_1 = sigma_2, and
    maximising the isotropy of J seeks such ridges. On this task (found by a random search) the
    flow of the 3PRRR reaches one at t = 0.54 s: no BDF step exists there, and the error names
    the time and the ridge. The ridge is checked independently: from the zeta where the
    message says the flow got, Nelder-Mead on the singular values of A^-1 B finds the
    singular values meeting at that pose, and the cost's kink test agrees."""
    robot = load_variant("3PRRR")
    cost = build_cost(robot, PAPER_WEIGHTS)
    waypoints = [[-0.02, -0.09, np.radians(-5.0)], [-0.05732948, -0.13759190, -0.08981353],
                 [0.01434948, -0.09709194, 0.13026663]]
    task = _task(waypoints, [0.6, 0.4])
    with pytest.raises(RedresError, match=r"t = 0\.5\d+ s.*two largest singular values of J meet") as info:
        gradient_projection(robot, cost, task)
    message = str(info.value)
    time = float(re.search(r"t = ([0-9.]+) s", message).group(1))
    zeta = np.array(re.search(r"zeta = \[([^\]]+)\]", message).group(1).split(), dtype=float)
    pose = task.poses[int(round(time / task.dt))]

    def gap(z):
        singular = np.linalg.svd(robot.jacobian(robot.inverse_kinematics(pose, z, mode=robot.home_mode)),
                                 compute_uv=False)
        return (singular[0] - singular[1]) / singular[0]

    assert gap(zeta) < 0.05  # the message's zeta (4 digits) is near the ridge
    ridge = scipy.optimize.minimize(gap, zeta, method="Nelder-Mead", options={"xatol": 1e-9, "fatol": 1e-12}).x
    assert np.abs(ridge - zeta).max() < 1e-3 and gap(ridge) < 1e-5
    at_ridge = KinematicPoints(robot, robot.inverse_kinematics(pose, ridge, mode=robot.home_mode)[None])
    assert "singular values of J meet" in cost.kink(at_ridge)
    away = KinematicPoints(robot, robot.inverse_kinematics(pose, robot.redundant(robot.q_home), mode=robot.home_mode)[None])
    assert gap(robot.redundant(robot.q_home)) > 0.01 and cost.kink(away) == ""


@pytest.mark.slow
def test_a_refined_grid_far_off_at_a_one_sample_step_is_marched():
    """A refined grid can end on a spurious root at a step it cannot split (here the task's last
    sample, 0.35 m off the flow, its estimate 7e-2, found by a random search against Radau).
    A refined grid whose estimates exceed 100 times the accuracy is therefore marched; a merely
    fast flow (a few times the accuracy at 2 ms steps) is not."""
    robot = load_variant("2PRRR+RRR")
    cost = build_cost(robot, PAPER_WEIGHTS)
    waypoints = [[-0.02, -0.09, np.radians(-5.0)], [0.00979686, -0.11911604, -0.16593004],
                 [0.0099268, -0.02065929, -0.15086636]]
    durations = [0.4, 1.2]
    task = _task(waypoints, durations)
    reference = gradient_projection(robot, cost, task)
    exact = _task_flow(robot, cost, waypoints, durations, task.time, reference.zeta[0], reference.q[0])
    assert np.abs(reference.zeta - exact).max() < 1e-5  # [m]: 2.5e-8 measured; 0.35 m before
    assert reference.error < 1e-6
    fast = _task([[0.0, 0.0, 0.0], [0.02, -0.015, 0.15], [0.02, -0.015, 0.15]], [0.06, 0.5])
    three_prrr = load_variant("3PRRR")
    fast_reference = gradient_projection(three_prrr, build_cost(three_prrr, SI_WEIGHTS), fast)
    assert 1e-6 < fast_reference.error < 1e-4  # [m]: 4.4e-6, the 2 ms steps' limit on the fast part
    assert len(fast_reference.knots) < fast.stages  # not marched
