"""The compiled closure equations against the general path (each loop's own residual and Jacobian,
the task rows in numpy), and the compiled Newton pass of the inverse kinematics against the numpy
Newton on Pinocchio's kinematics (the path of robots with other joint types): same roots, same verdicts."""

from __future__ import annotations

import numpy as np
import pytest

import redres
from redres.model import newton
from redres.model.equations import ClosureEquations
from redres.planning.pipeline import default_task

from bundled import load_variant
from reference.spatial_loops import spatial_loop_urdf


NO_TASK = (np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp), np.zeros((4, 3)))
"""The compiled kernels' task arguments for loop rows alone."""


def _both_paths(robot: redres.RobotModel, monkeypatch: pytest.MonkeyPatch, solve):
    """``solve()`` by the compiled pass, then by numpy on Pinocchio's kinematics."""
    compiled = solve()
    with monkeypatch.context() as patch:
        patch.setattr(robot.data.tree, "_vectorized", False)  # frames from Pinocchio, Newton in numpy
        patch.setattr(robot.data, "cache", None)
        reference = solve()
    robot.data.cache = None
    return compiled, reference


@pytest.mark.parametrize("variant", ["3RRR", "3PRRR"])
def test_closure_equations_match_the_general_path(variant: str, monkeypatch) -> None:
    """Off the closed set (random q), with task errors of any size, the angle's a turn off."""
    robot = load_variant(variant)
    rng = np.random.default_rng(10)
    q = robot.q_home + 0.1 * rng.standard_normal((9, robot.model.nq))
    poses = robot.pose(q) + 0.05 * rng.standard_normal((9, len(robot.task_coordinates)))
    poses[::2, 2] += 2 * np.pi * rng.choice([-1, 1], 5)
    states = robot.data.states(q)
    residual, matrix = robot.equations.system(states, poses)
    loops_only = robot.equations.system(states)[0]
    general = ClosureEquations(robot.model.nv, robot.equations.loops, robot.equations.task)
    assert robot.equations.fast and not general.fast  # the same kept rows, in numpy
    expected_residual, expected_matrix = general.system(states, poses)
    np.testing.assert_allclose(residual, expected_residual, rtol=0, atol=1e-15)
    np.testing.assert_allclose(matrix, expected_matrix, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(loops_only, residual[:, :len(robot.rows)])
    assert np.abs(residual[:, -1]).max() < 0.3  # the wrapped angle error


@pytest.mark.parametrize("variant", ["PRRR+2RRR", "3PRRR"])
def test_inverse_kinematics_finds_the_same_roots_and_failures(variant: str, monkeypatch) -> None:
    robot = load_variant(variant)
    task = default_task(robot)
    rng = np.random.default_rng(11)
    rows = np.arange(0, len(task.poses), 25)
    poses = task.poses[rows].copy()
    poses[::7, 0] += 0.5  # out of reach: Newton fails there
    poses[3, 2] += 2 * np.pi  # the angle, one turn off: the error wraps
    lower, upper = robot.lower[robot.redundant_q], robot.upper[robot.redundant_q]
    zeta = lower + (upper - lower) * rng.uniform(0.3, 0.7, (len(rows), len(lower)))
    guess = robot.q_home + 0.05 * rng.standard_normal((len(rows), robot.model.nq))
    guess[:, robot.redundant_q] = zeta
    solve = lambda: newton.solve(robot.data, guess, robot.layout.unknown_v, poses)  # noqa: E731
    (q, converged, matrices, norms), (q_ref, converged_ref, matrices_ref, norms_ref) = \
        _both_paths(robot, monkeypatch, solve)
    np.testing.assert_array_equal(converged, converged_ref)
    assert converged.sum() >= len(rows) // 2 and not converged[::7].any()
    np.testing.assert_allclose(norms[converged], norms_ref[converged], atol=1e-10)  # the last evaluation's
    np.testing.assert_allclose(q[converged], q_ref[converged], atol=1e-10)
    np.testing.assert_allclose(matrices[converged], matrices_ref[converged], atol=1e-9)
    assert np.abs(robot.loop_residual(q[converged])).max() < 1e-11
    np.testing.assert_allclose(robot.pose(q[converged])[:, :2], poses[converged, :2], atol=1e-11)


def test_closing_the_loops_alone(monkeypatch) -> None:
    """Forward kinematics: the loops closed for the passive joints, the actuated held."""
    robot = load_variant("3PRRR")
    rng = np.random.default_rng(12)
    actuated = robot.actuated(robot.q_home) + 0.02 * rng.standard_normal((6, len(robot.actuated_names)))
    solve = lambda: np.array([robot.forward_kinematics(a, q_guess=robot.q_home) for a in actuated])  # noqa: E731
    q, q_ref = _both_paths(robot, monkeypatch, solve)
    np.testing.assert_allclose(q, q_ref, atol=1e-10)
    np.testing.assert_array_equal(robot.actuated(q), actuated)
    assert np.abs(robot.loop_residual(q)).max() < 1e-11


@pytest.fixture(scope="module", params=["revolute", "fixed"])
def spatial_loop(request, tmp_path_factory) -> redres.RobotModel:
    """A spatial loop whose kept rows include its cut's rotation rows (2 of a revolute cut, 3 of a fixed one)."""
    path = tmp_path_factory.mktemp("loops") / f"spatial_{request.param}.urdf"
    path.write_text(spatial_loop_urdf(request.param))
    robot = redres.load(path)
    (loop,) = robot.equations.loops
    assert loop.type == request.param and list(loop.kept) == list(range(loop.size))
    return robot


def test_rotation_rows_match_the_general_path(spatial_loop: redres.RobotModel) -> None:
    """Off the closed set (random q): the compiled loop and task rows, and their variations along
    tangents, against each cut's own residual, Jacobian and variation in numpy."""
    robot = spatial_loop
    rng = np.random.default_rng(13)
    q = robot.q_home + 0.3 * rng.standard_normal((9, robot.model.nq))
    poses = robot.pose(q) + 0.05 * rng.standard_normal((9, 2))
    states = robot.data.states(q)
    general = ClosureEquations(robot.model.nv, robot.equations.loops, robot.equations.task)
    assert robot.equations.fast and not general.fast
    residual, matrix = robot.equations.system(states, poses)
    expected_residual, expected_matrix = general.system(states, poses)
    assert np.abs(expected_residual[:, 3:-2]).min() > 1e-3  # the rotation rows are not closed
    np.testing.assert_allclose(residual, expected_residual, rtol=0, atol=1e-15)
    np.testing.assert_allclose(matrix, expected_matrix, rtol=0, atol=1e-15)
    velocity = rng.standard_normal((9, 2, robot.model.nv))
    loops, task = robot.equations.jacobian_variation(robot.data.tree, states, velocity)
    expected_loops, expected_task = general.jacobian_variation(robot.data.tree, states, velocity)
    np.testing.assert_allclose(loops, expected_loops, rtol=0, atol=1e-13)
    np.testing.assert_allclose(task, expected_task, rtol=0, atol=1e-13)


def test_rotation_rows_jacobian_is_their_derivative_when_closed(spatial_loop: redres.RobotModel) -> None:
    """On the closed set, the compiled rows' Jacobian against central differences of their residual
    (the rows' Jacobian is exact there), and its variation against differences of the Jacobian."""
    robot = spatial_loop
    rng = np.random.default_rng(14)
    q = robot.q_home
    tangent = rng.standard_normal(robot.model.nv)
    eps = 1e-6
    ahead, behind = (robot.data.tree.integrate(q[None], sign * eps * tangent[None]) for sign in (1, -1))
    states = robot.data.states(q[None])
    _, matrix = robot.equations.loop_terms(states)
    residuals = [robot.equations.loop_terms(robot.data.tree.evaluate(x))[0][0] for x in (ahead, behind)]
    np.testing.assert_allclose(matrix[0] @ tangent, (residuals[0] - residuals[1]) / (2 * eps), rtol=0, atol=1e-8)
    variation = robot.equations.jacobian_variation(robot.data.tree, states, tangent[None, None])[0][0, 0]
    matrices = [robot.equations.loop_terms(robot.data.tree.evaluate(x))[1][0] for x in (ahead, behind)]
    np.testing.assert_allclose(variation, (matrices[0] - matrices[1]) / (2 * eps), rtol=0, atol=1e-7)


def _assert_same_newton(robot: redres.RobotModel, monkeypatch: pytest.MonkeyPatch, seed: int, spread: float) -> None:
    """newton.solve from configurations ``spread`` [rad or m] about home to poses 0.01 about home's,
    every fifth out of reach: the compiled pass and the numpy Newton on Pinocchio's kinematics find
    the same roots (1e-10), fail at the same poses, and end at the same Jacobians."""
    rng = np.random.default_rng(seed)
    poses = robot.pose(robot.q_home) + rng.uniform(-0.01, 0.01, (12, len(robot.task_coordinates)))
    poses[::5, 0] += 5.0  # out of reach: Newton fails there
    guess = robot.data.tree.integrate(np.repeat(robot.q_home[None], 12, axis=0),
                                      spread * rng.standard_normal((12, robot.model.nv)))
    solve = lambda: newton.solve(robot.data, guess, robot.layout.unknown_v, poses)  # noqa: E731
    (q, converged, matrices, norms), (q_ref, converged_ref, matrices_ref, norms_ref) = \
        _both_paths(robot, monkeypatch, solve)
    np.testing.assert_array_equal(converged, converged_ref)
    assert converged.sum() >= 8 and not converged[::5].any()
    np.testing.assert_allclose(norms[converged], norms_ref[converged], atol=1e-10)
    np.testing.assert_allclose(q[converged], q_ref[converged], atol=1e-10)
    np.testing.assert_allclose(matrices[converged], matrices_ref[converged], atol=1e-9)
    assert np.abs(robot.loop_residual(q[converged])).max() < 1e-11
    np.testing.assert_allclose(robot.pose(q[converged]), poses[converged], atol=1e-11)


def test_rotation_rows_newton_finds_the_same_roots_and_failures(spatial_loop: redres.RobotModel,
                                                                 monkeypatch) -> None:
    """The compiled Newton on loop rotation rows against the numpy Newton on Pinocchio's kinematics."""
    _assert_same_newton(spatial_loop, monkeypatch, 15, 0.02)


def test_rotation_rows_close_the_loop_alone(spatial_loop: redres.RobotModel, monkeypatch) -> None:
    """Forward kinematics through the rotation rows: the same closed configurations on both paths."""
    robot = spatial_loop
    actuated = robot.actuated(robot.q_home) + np.linspace(-0.02, 0.02, 5)[:, None] * np.array([1.0, -0.5])
    solve = lambda: np.array([robot.forward_kinematics(a, q_guess=robot.q_home) for a in actuated])  # noqa: E731
    q, q_ref = _both_paths(robot, monkeypatch, solve)
    np.testing.assert_allclose(q, q_ref, atol=1e-10)
    np.testing.assert_array_equal(robot.actuated(q), actuated)
    assert np.abs(robot.loop_residual(q)).max() < 1e-11


@pytest.fixture(scope="module", params=["hexapod 6-UPS", "z rx tilted", "y rz tilted", "x y tilted"])
def task_robot(request, tmp_path_factory) -> redres.RobotModel:
    """Robots whose task rows are no rows of the task frame's world Jacobian: the hexapod's spatial
    pose (a rotation vector), and a spatial loop's point with a rotation-vector component, a planar
    angle or positions, each in a turned reference frame."""
    if request.param == "hexapod 6-UPS":
        return redres.load("hexapod", variant="6-UPS")
    coordinates = request.param.removesuffix(" tilted")
    path = tmp_path_factory.mktemp("tasks") / "loop.urdf"
    path.write_text(spatial_loop_urdf("revolute", coordinates=coordinates, tilted=True))
    return redres.load(path)


def test_task_rows_match_the_general_path(task_robot: redres.RobotModel) -> None:
    """The compiled task rows (positions in the reference frame, a planar angle in it, a rotation
    vector with J_log) against TaskCoordinates.terms in numpy, off the closed set."""
    robot = task_robot
    assert not robot.equations.compiled_task and robot.equations.fast
    rng = np.random.default_rng(16)
    q = np.array([robot.data.tree.integrate(robot.q_home[None], 0.3 * rng.standard_normal((1, robot.model.nv)))[0]
                  for _ in range(9)])
    poses = robot.pose(q) + 0.05 * rng.standard_normal((9, len(robot.task_coordinates)))
    states = robot.data.states(q)
    general = ClosureEquations(robot.model.nv, robot.equations.loops, robot.equations.task)
    residual, matrix = robot.equations.system(states, poses)
    expected_residual, expected_matrix = general.system(states, poses)
    np.testing.assert_allclose(residual, expected_residual, rtol=0, atol=1e-14)
    np.testing.assert_allclose(matrix, expected_matrix, rtol=0, atol=1e-14 * np.abs(expected_matrix).max())
    velocity = rng.standard_normal((9, 3, robot.model.nv))
    loops, task = robot.equations.jacobian_variation(robot.data.tree, states, velocity)
    expected_loops, expected_task = general.jacobian_variation(robot.data.tree, states, velocity)
    np.testing.assert_allclose(loops, expected_loops, rtol=0, atol=1e-13)
    np.testing.assert_allclose(task, expected_task, rtol=0, atol=1e-13 * np.abs(expected_task).max())


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-3, 0.04, 0.06, 1.0, 2.6, 2.9, 3.1, 3.14159])
def test_rotation_vector_rows_at_any_angle(angle: float) -> None:
    """The compiled rotation-vector rows on synthetic frame states: log3 through its small-angle and
    near-pi branches and J_log (and its derivative) through its series and closed form, against
    TaskCoordinates.terms and jacobian_variation."""
    import pinocchio as pin

    from redres.model import closure_kernels
    from redres.model.task_coordinates import TaskCoordinates

    rng = np.random.default_rng(int(angle * 1000) + 17)
    reference = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.6, 1.1), np.array([0.2, -0.1, 0.4]))
    task = TaskCoordinates(("ry", "x", "rz", "z", "rx"), "reference", reference.translation, reference.rotation)
    axes = rng.standard_normal((6, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    rotations = np.array([reference.rotation @ pin.exp3(angle * a) for a in axes])[:, None]
    positions = rng.standard_normal((6, 1, 3))
    jacobians = rng.standard_normal((6, 1, 6, 4))
    poses = 0.1 * rng.standard_normal((6, 5))
    equations = ClosureEquations(4, (), task, selected=True)
    assert not equations.compiled_task
    residual, matrix = closure_kernels.systems(positions, rotations, jacobians, poses, *equations.gather,
                                               *equations.row_kinds, *equations.task_kinds)
    values, expected = task.terms(positions[:, 0], rotations[:, 0], jacobians[:, 0])
    # within 3e-6 of pi, arccos amplifies the trace's rounding (1e-16) to ~4e-11 in phi: in theta and J_log
    tolerance = 1e-13 if angle < 3.14 else 1e-10
    np.testing.assert_allclose(residual, task.error(values, poses), rtol=0, atol=tolerance)
    np.testing.assert_allclose(matrix, expected, rtol=0, atol=tolerance)
    np.testing.assert_allclose(np.linalg.norm(values[:, [4, 0, 2]], axis=1), angle, rtol=0, atol=1e-10)
    variations, velocity = rng.standard_normal((6, 2, 6, 4)), rng.standard_normal((6, 2, 4))
    expected = task.jacobian_variation(rotations[:, 0], jacobians[:, 0], variations, velocity)
    compiled = closure_kernels.task_variation(rotations[:, 0], jacobians[:, 0], variations, velocity,
                                              *equations.task_kinds)
    np.testing.assert_allclose(compiled, expected, rtol=0, atol=tolerance * np.abs(expected).max())


def test_task_rows_newton_finds_the_same_roots_and_failures(task_robot: redres.RobotModel, monkeypatch) -> None:
    """The compiled Newton on spatial-pose and reference-frame task rows against the numpy Newton on
    Pinocchio's kinematics."""
    _assert_same_newton(task_robot, monkeypatch, 18, 0.005)


def _point_pairs(model, body: int, world, points: np.ndarray) -> list[int]:
    """Frames at ``points`` of ``body`` (its own coordinates), each followed by a world-fixed frame
    where that point lies at the body's placement ``world``: cut pairs that close at that placement."""
    import pinocchio as pin

    frames = []
    for k, point in enumerate(points):
        frames.append(model.addFrame(pin.Frame(f"on_body_{k}", body, pin.SE3(np.eye(3), point),
                                               pin.FrameType.OP_FRAME)))
        frames.append(model.addFrame(pin.Frame(f"fixed_{k}", 0, pin.SE3(np.eye(3), world.act(point)),
                                               pin.FrameType.OP_FRAME)))
    return frames


def test_newton_turns_a_spherical_joint_onto_its_closed_form_root() -> None:
    """A prismatic joint (held) carrying a spherical one whose frame points (1, 0, 0) and (0, 1, 0)
    must meet two world points placed by a known rotation R*: the compiled Newton steps on the
    quaternion (q = (x, y, z, w)) and ends at R* itself, the quaternion of unit norm."""
    import pinocchio as pin

    from redres.model import closure_kernels
    from redres.model.tree_kinematics import TreeKinematics

    model = pin.Model()
    slide = model.addJoint(0, pin.JointModelPrismaticUnaligned(np.array([0.6, 0.0, 0.8])),
                           pin.SE3(pin.rpy.rpyToMatrix(0.3, 0.1, -0.2), np.array([0.1, 0.2, 0.3])), "slide")
    ball = model.addJoint(slide, pin.JointModelSpherical(), pin.SE3(pin.rpy.rpyToMatrix(-0.4, 0.2, 0.5),
                                                                     np.array([0.0, 0.1, 0.2])), "ball")
    q_star = pin.normalize(model, np.r_[0.25, np.random.default_rng(3).standard_normal(4)])
    data = model.createData()
    pin.framesForwardKinematics(model, data, q_star)
    world = data.oMi[ball]
    frames = _point_pairs(model, ball, world, np.eye(3)[:2])
    tree = TreeKinematics(model, frames)
    assert tree.vectorized
    rng = np.random.default_rng(4)
    start = np.array([pin.integrate(model, q_star, np.r_[0.0, 0.2 * rng.standard_normal(3)]) for _ in range(6)])
    child, parent, component = (np.array(rows, dtype=np.intp) for rows in ([0, 0, 2], [1, 1, 3], [1, 2, 2]))
    free = np.array([1, 2, 3], dtype=np.intp)
    solved, converged, matrices, _ = closure_kernels.newton(
        start, np.zeros((len(start), 0)), free, *tree.configuration_layout, tree.state_arguments,
        len(frames) * 6 * model.nv, child, parent, component, np.zeros(3, dtype=np.intp), np.zeros((3, 3, 3)),
        *NO_TASK, 1e-12, 1e-6, 10.0, 30)
    assert converged.all()
    np.testing.assert_array_equal(solved[:, 0], start[:, 0])  # the slide is not solved for
    np.testing.assert_allclose(np.linalg.norm(solved[:, 1:], axis=1), 1.0, rtol=0, atol=1e-15)
    for q in solved:
        pin.forwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMi[ball].rotation, world.rotation, rtol=0, atol=1e-10)
    expected = np.array(newton_matrix(tree, solved, child, parent, component))
    np.testing.assert_allclose(matrices, expected, rtol=0, atol=1e-5)  # at the last evaluation: a step < 1e-6 off


def newton_matrix(tree, q: np.ndarray, child: np.ndarray, parent: np.ndarray, component: np.ndarray) -> list:
    """The loop rows' Jacobian (free columns 1-3) at each q, from Pinocchio's frame Jacobians."""
    import pinocchio as pin

    data = tree.model.createData()
    matrices = []
    for configuration in q:
        pin.computeJointJacobians(tree.model, data, configuration)
        pin.updateFramePlacements(tree.model, data)
        jacobians = [pin.getFrameJacobian(tree.model, data, f, pin.LOCAL_WORLD_ALIGNED) for f in tree.frames]
        matrices.append([jacobians[i][k, 1:] - jacobians[j][k, 1:] for i, j, k in zip(child, parent, component)])
    return matrices


def _joints(kind: str) -> list:
    """The chain of joints that carries the body in :func:`test_newton_places_a_free_body_at_its_closed_form_root`."""
    import pinocchio as pin

    composite = pin.JointModelComposite()
    composite.addJoint(pin.JointModelTranslation(), pin.SE3.Identity())
    composite.addJoint(pin.JointModelSphericalZYX(), pin.SE3(pin.rpy.rpyToMatrix(0.4, -0.3, 0.2), np.zeros(3)))
    return {"free-flyer": [pin.JointModelFreeFlyer()], "planar": [pin.JointModelPlanar()],
            "translation and ZYX": [pin.JointModelTranslation(), pin.JointModelSphericalZYX()],
            "composite": [composite],
            "universal": [pin.JointModelUniversal(np.array([0.0, 0.0, 1.0]), np.array([0.6, 0.8, 0.0]))],
            "helical": [pin.JointModelHelicalUnaligned(np.array([0.36, 0.48, 0.8]), 0.25)]}[kind]


_ROWS = {"free-flyer": [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)], "planar": [(0, 0), (0, 1), (1, 2)],
         "universal": [(1, 1), (2, 1)], "helical": [(1, 1)]}
"""(point, component) rows: all of the origin and two then one of the unit points' (6 velocities);
the planar joint's plane is spanned by the placement's first two axes, met by 3 rows."""


@pytest.mark.parametrize("kind", ["free-flyer", "planar", "translation and ZYX", "composite", "universal", "helical"])
def test_newton_places_a_free_body_at_its_closed_form_root(kind: str) -> None:
    """A body on a free-flyer (q = (t, x, y, z, w)), planar (q = (x, y, cos, sin)), ZYX, universal,
    helical or composite joint, whose origin and unit points must meet world points placed by a
    known placement: the compiled Newton steps on their configurations and ends at that placement."""
    import pinocchio as pin

    from redres.model import closure_kernels
    from redres.model.tree_kinematics import TreeKinematics

    model = pin.Model()
    body = 0
    for k, joint in enumerate(_joints(kind)):
        placement = pin.SE3(pin.rpy.rpyToMatrix(0.3, 0.1, -0.2), np.array([0.1, 0.2, 0.3]))
        body = model.addJoint(body, joint, placement if k == 0 else pin.SE3.Identity(), f"body_{k}")
    rng = np.random.default_rng(5)
    q_star = pin.integrate(model, pin.neutral(model), rng.standard_normal(model.nv))
    data = model.createData()
    pin.forwardKinematics(model, data, q_star)
    world = data.oMi[body]
    frames = _point_pairs(model, body, world, np.vstack([np.zeros(3), np.eye(3)[:2]]))
    tree = TreeKinematics(model, frames)
    assert tree.vectorized
    rows = _ROWS.get(kind, _ROWS["free-flyer"])
    child = np.array([2 * point for point, _ in rows], dtype=np.intp)
    component = np.array([c for _, c in rows], dtype=np.intp)
    start = np.array([pin.integrate(model, q_star, 0.2 * rng.standard_normal(model.nv)) for _ in range(6)])
    solved, converged, _, _ = closure_kernels.newton(
        start, np.zeros((len(start), 0)), np.arange(model.nv, dtype=np.intp), *tree.configuration_layout,
        tree.state_arguments, len(frames) * 6 * model.nv, child, child + 1, component,
        np.zeros(len(rows), dtype=np.intp), np.zeros((len(rows), 3, 3)), *NO_TASK, 1e-12, 1e-6, 10.0, 30)
    assert converged.all()
    for q in solved:
        pin.forwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMi[body].homogeneous, world.homogeneous, rtol=0, atol=1e-10)
    if kind in ("free-flyer", "planar"):
        unit = solved[:, 3:] if kind == "free-flyer" else solved[:, 2:]
        np.testing.assert_allclose(np.linalg.norm(unit, axis=1), 1.0, rtol=0, atol=1e-15)
