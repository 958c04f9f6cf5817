"""The clearance costs: distances against a computation by hand and a QP on the hulls, gradients
against finite differences, Panda plans that keep away from an obstacle and off their own links."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin
import proxsuite
import pytest

import redres
from redres.costs import COSTS, KinematicPoints
from redres.exceptions import ConfigError
from redres.tasks import load_task

ELBOW_OBSTACLES = [{"shape": "sphere", "radius": 0.05, "position": [-0.25, 0.1, 0.75]},
                   {"shape": "box", "size": [0.1, 0.1, 0.1], "position": [-0.2, -0.2, 0.6], "rpy": [0.1, 0.2, 0.3]}]


@pytest.fixture(scope="module")
def panda():
    return redres.load("panda")


def _check_zeta_gradient(robot, cost, pose: np.ndarray, zeta: np.ndarray, q: np.ndarray) -> None:
    """The cost's gradient in zeta at q against central differences through the inverse kinematics."""
    value, gradient = cost.evaluate(KinematicPoints(robot, q))
    assert np.isfinite(value[0]) and value[0] < 0  # some pair within the activation distance
    step = 1e-6
    plus = robot.inverse_kinematics(pose, zeta + step, q_guess=q)
    minus = robot.inverse_kinematics(pose, zeta - step, q_guess=q)
    numeric = (cost.evaluate(KinematicPoints(robot, plus))[0][0]
               - cost.evaluate(KinematicPoints(robot, minus))[0][0]) / (2 * step)
    np.testing.assert_allclose(gradient[0], [numeric], rtol=1e-5, atol=1e-7 * max(1.0, abs(numeric)))


def test_clearance_gradient_matches_finite_differences_near_the_elbow(panda):
    cost = COSTS.get("clearance")(panda, obstacles=ELBOW_OBSTACLES, activation=0.3)
    generator = np.random.default_rng(5)
    for _ in range(4):
        pose, zeta = generator.uniform(-0.03, 0.03, 6), generator.uniform(0.0, 0.3, 1)
        q = panda.inverse_kinematics(pose, zeta, q_guess=panda.q_home)
        _check_zeta_gradient(panda, cost, pose, zeta, q)


def test_a_finger_box_to_sphere_distance_matches_the_one_by_hand(panda):
    """The Panda's fingers are boxes: the distance from a sphere is |c - clamp(c)| - r in the box's frame."""
    cost = COSTS.get("clearance")(panda, obstacles=[{"shape": "sphere", "radius": 0.02, "position": [0.0, 0.0, 0.0]}])
    data = panda.model.createData()
    generator = np.random.default_rng(2)
    q = panda.q_home
    pin.forwardKinematics(panda.model, data, q)
    objects = cost.geometry.geometryObjects
    fingers = [k for k, pair in enumerate(cost.geometry.collisionPairs) if "finger" in objects[pair.first].name]
    assert fingers
    for k in fingers[:3]:
        item = objects[cost.geometry.collisionPairs[k].first]
        box = data.oMi[item.parentJoint] * item.placement
        half = item.geometry.halfSide
        local_center = half * generator.uniform(-1, 1, 3) + np.array([0.0, 0.0, 0.05])  # above, or beside, the box
        radius = 0.02
        center = box.act(local_center)
        cost.geometry.geometryObjects[len(objects) - 1].placement = pin.SE3(np.eye(3), center)
        by_hand = np.linalg.norm(local_center - np.clip(local_center, -half, half)) - radius
        assert cost.distances(q)[k] == pytest.approx(by_hand, abs=1e-9)


def test_clearance_options_are_checked(panda):
    with pytest.raises(ConfigError, match="needs obstacles"):
        COSTS.get("clearance")(panda)
    with pytest.raises(ConfigError, match=r"obstacles\[0\].*radius"):
        COSTS.get("clearance")(panda, obstacles=[{"shape": "sphere", "radius": -1.0, "position": [0, 0, 0]}])
    with pytest.raises(ConfigError, match=r"obstacles\[0\].*shape"):
        COSTS.get("clearance")(panda, obstacles=[{"shape": "cone"}])
    with pytest.raises(ConfigError, match="activation"):
        COSTS.get("clearance")(panda, obstacles=ELBOW_OBSTACLES, activation=0.0)
    with pytest.raises(ConfigError, match="takes no options"):
        COSTS.get("clearance")(panda, obstacles=ELBOW_OBSTACLES, margin=0.1)


def test_the_panda_reach_plan_keeps_clear_of_an_obstacle_the_zero_self_motion_comes_close_to(panda, tmp_path):
    """The sphere is 4 cm from the upper arm with panda_joint3 held; the plan with clearance keeps over 8 cm."""
    folder = Path(panda.description.source).parent
    task = load_task(folder / "tasks" / "reach.toml")
    obstacle = {"shape": "sphere", "radius": 0.05, "position": [-0.25, -0.1, 0.72]}
    cost = COSTS.get("clearance")(panda, obstacles=[obstacle], activation=0.15)
    held, q = [], panda.q_home
    for pose in task.poses[:1200:50]:  # panda_joint3 held at home: joint 7 leaves its limits after ~2.4 s
        q = panda.inverse_kinematics(pose, np.zeros(1), q_guess=q)
        held.append(cost.distances(q).min())
    config = (folder / "plan.toml").read_text().replace("[smoothing]", (
        'clearance = 0.02\n[cost_options.clearance]\nactivation = 0.15\n'
        'obstacles = [{shape = "sphere", radius = 0.05, position = [-0.25, -0.1, 0.72]}]\n[smoothing]'))
    plan = redres.plan(panda, task, _write(tmp_path / "plan.toml", config))
    planned = [cost.distances(q).min() for q in plan.q[::25]]
    without = [cost.distances(q).min() for q in redres.plan(panda, task).q[::25]]
    assert min(held) < 0.045 and min(without) < 0.05
    assert min(planned) > 0.08
    actuated = plan.q[:, panda.actuated_q]
    assert np.all(actuated >= panda.lower[panda.actuated_q]) and np.all(actuated <= panda.upper[panda.actuated_q])


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# ---------------------------------------------------------------- between the arm's own links
ROBOT_DATA = Path(str(importlib.metadata.distribution("example-robot-data").locate_file(
    "cmeel.prefix/share/example-robot-data/robots")))
PANDA_URDF = ROBOT_DATA / "panda_description" / "urdf" / "panda.urdf"
PANDA_SRDF = ROBOT_DATA / "panda_description" / "srdf" / "panda.srdf"
# The hand folded back beside the shoulder (a displacement from home, m and rad): held at
# panda_joint3 = 0 the hand passes 1.3 cm from panda_link2; with panda_joint3 near -0.8 rad, 4.4 cm.
FOLD_POSE = [-0.345, -0.207, 0.095, -0.164, -2.304, 0.256]


@pytest.fixture(scope="module")
def self_clearance(panda):
    return COSTS.get("self_clearance")(panda)


@pytest.fixture(scope="module")
def q_fold(panda):
    """The configuration at FOLD_POSE with panda_joint3 = 0, reached from home along the straight line."""
    q = panda.q_home
    for s in np.linspace(0.0, 1.0, 21):
        q = panda.inverse_kinematics(s * np.array(FOLD_POSE), np.zeros(1), q_guess=q)
    return q


def _link(cost, index: int) -> str:
    """The link (frame) a geometry of the cost is attached to."""
    return cost.model.frames[cost.geometry.geometryObjects[index].parentFrame].name


def _srdf_pairs(cost, srdf: Path) -> set[tuple[int, int]]:
    """The pairs of geometries on two bodies that the SRDF (read here apart) does not disable."""
    disabled = {frozenset((item.get("link1"), item.get("link2")))
                for item in ElementTree.parse(srdf).getroot().iter("disable_collisions")}
    objects = cost.geometry.geometryObjects
    return {(a, b) for a in range(len(objects)) for b in range(a + 1, len(objects))
            if objects[a].parentJoint != objects[b].parentJoint
            and frozenset((_link(cost, a), _link(cost, b))) not in disabled}


def test_the_self_pairs_are_the_link_pairs_the_srdf_leaves_on(panda, self_clearance):
    """Every pair of geometries on two bodies, less the SRDF's disabled links."""
    found = {(pair.first, pair.second) for pair in self_clearance.geometry.collisionPairs}
    assert self_clearance.srdf == PANDA_SRDF  # found beside the URDF
    assert found == _srdf_pairs(self_clearance, PANDA_SRDF) and len(found) == 44  # none touches at home
    names = {frozenset(map(lambda name: name.rsplit("_", 1)[0], pair)) for pair in self_clearance.pair_names()}
    assert frozenset(("panda_link2", "panda_hand")) in names and frozenset(("panda_link3", "panda_link4")) not in names


def test_the_xarm_self_pairs_follow_its_srdf():
    robot = redres.load("xarm7")
    cost = COSTS.get("self_clearance")(robot)
    srdf = ROBOT_DATA / "xarm_description" / "srdf" / "xarm7.srdf"
    assert cost.srdf == srdf
    assert {(pair.first, pair.second) for pair in cost.geometry.collisionPairs} == _srdf_pairs(cost, srdf)
    assert len(cost.geometry.collisionPairs) == 11 and np.all(cost.distances(robot.q_home) > 0)


@pytest.mark.parametrize("name, count", [("panda", 6), ("xarm7", 3)])
def test_distances_are_certified_by_their_separating_planes(name, count):
    """At random configurations, every pair's distance (the compiled kernel's) lies between the lower
    bound of the slab normal to its witness points' direction (every vertex, computed here) and their
    own gap, which agree within 1e-12 m: the distance is exact to 1e-12 m. The xArm 7's hulls have
    1800-4000 vertices, the Panda's 100-150 and boxes."""
    robot = redres.load(name)
    cost = COSTS.get("self_clearance")(robot)
    generator, checked = np.random.default_rng(2), 0
    for _ in range(count):
        q = robot.q_home + generator.uniform(-0.8, 0.8, robot.model.nq)
        pin.updateGeometryPlacements(cost.model, cost.data, cost.geometry, cost.geometry_data, q)
        for k, distance, first, second in cost._pairs_within(np.inf):
            pair = cost.geometry.collisionPairs[k]
            if distance <= 0:
                continue
            unit = (second - first) / np.linalg.norm(second - first)
            lower = ((_world_vertices(cost, pair.second) @ unit).min()
                     - (_world_vertices(cost, pair.first) @ unit).max())
            assert lower - 1e-15 <= distance == pytest.approx(np.linalg.norm(second - first), abs=1e-15)
            assert distance - lower < 1e-12
            checked += 1
    assert checked >= 20


def test_the_xarm_pairs_within_activation_are_all_found_where_coal_puts_them_beyond():
    """coal's distance on the xArm 7's large hulls can be centimetres over: the pairs the cost counts
    are those whose certified distance (every vertex against the witness direction, computed here) is
    under d_a, also where coal puts them beyond d_a (some at these configurations)."""
    robot = redres.load("xarm7")
    cost = COSTS.get("self_clearance")(robot)
    generator, coal_beyond = np.random.default_rng(0), 0
    for _ in range(30):
        q = robot.q_home + generator.uniform(-1.2, 1.2, robot.model.nq)
        pin.updateGeometryPlacements(cost.model, cost.data, cost.geometry, cost.geometry_data, q)
        within = {k for k, *_ in cost._pairs_within(cost.activation)}
        certified = set()
        for k, distance, first, second in cost._pairs_within(np.inf):
            pair = cost.geometry.collisionPairs[k]
            unit = (second - first) / np.linalg.norm(second - first)
            lower = ((_world_vertices(cost, pair.second) @ unit).min()
                     - (_world_vertices(cost, pair.first) @ unit).max())
            assert distance - lower < 1e-9 or distance <= 0  # Wolfe's round-off stalls: docs/arms.md
            if distance < cost.activation:
                certified.add(k)
        assert within == certified
        pin.computeDistances(cost.geometry, cost.geometry_data)
        coal_beyond += sum(cost.geometry_data.distanceResults[k].min_distance > cost.activation + 1e-4
                           for k in within)
    assert coal_beyond >= 1


def test_without_an_srdf_adjacent_links_are_left_out(tmp_path):
    """A copy of the Panda's URDF with no SRDF beside it: pairs of parent and child bodies go."""
    (tmp_path / "panda.urdf").write_text(PANDA_URDF.read_text())
    sidecar = (Path(redres.load("panda").description.source).read_text()
               .replace('"example-robot-data:panda_description/urdf/panda.urdf"', '"panda.urdf"'))
    (tmp_path / "arm.toml").write_text(sidecar.replace('default_task = "tasks/reach.toml"\n', ""))
    robot = redres.load(tmp_path)
    cost = COSTS.get("self_clearance")(robot)
    assert cost.srdf is None
    model, objects = robot.model, cost.geometry.geometryObjects
    joints = [(objects[p.first].parentJoint, objects[p.second].parentJoint) for p in cost.geometry.collisionPairs]
    assert joints and all(a != b and model.parents[a] != b and model.parents[b] != a for a, b in joints)
    assert ("panda_link3", "panda_link5") in {(_link(cost, p.first), _link(cost, p.second))
                                              for p in cost.geometry.collisionPairs}  # the SRDF says "Never"
    assert np.all(cost.distances(robot.q_home) > 0)
    with pytest.raises(ConfigError, match="srdf.*does not exist"):
        COSTS.get("self_clearance")(robot, srdf="missing.srdf")
    with pytest.raises(ConfigError, match="takes no options"):
        COSTS.get("self_clearance")(robot, obstacles=[])


def _hull_distance(first: np.ndarray, second: np.ndarray) -> float:
    """The distance between the hulls of two point sets by a QP on their barycentric weights (proxsuite)."""
    k, n = len(first), len(first) + len(second)
    difference = np.hstack([first.T, -second.T])
    sums = np.zeros((2, n))
    sums[0, :k] = sums[1, k:] = 1.0
    qp = proxsuite.proxqp.dense.QP(n, 2, 0, box_constraints=True)
    qp.settings.eps_abs, qp.settings.eps_rel = 1e-14, 0.0
    qp.init(difference.T @ difference, np.zeros(n), sums, np.ones(2), None, None, None, np.zeros(n), np.ones(n))
    qp.solve()
    return float(np.linalg.norm(difference @ qp.results.x))


def _world_vertices(cost, index: int) -> np.ndarray:
    item, placement = cost.geometry.geometryObjects[index], cost.geometry_data.oMg[index]
    if isinstance(item.geometry, pin.hppfcl.Box):
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * item.geometry.halfSide
    else:
        corners = np.array(item.geometry.points())
    return corners @ placement.rotation.T + placement.translation


def test_self_distances_match_a_qp_on_the_hulls_and_bound_coal_s(panda, self_clearance):
    """At random configurations, each pair's distance against a QP on the whole hulls (1e-9 m),
    and never above coal's own (an upper bound: GJK's points are on the shapes), within 1e-5 m of it."""
    generator, checked = np.random.default_rng(8), 0
    geometry, data = self_clearance.geometry, self_clearance.geometry_data
    for _ in range(3):
        q = panda.q_home + generator.uniform(-0.8, 0.8, panda.model.nq)
        distances = self_clearance.distances(q)
        pin.computeDistances(geometry, data)
        for k, pair in enumerate(geometry.collisionPairs):
            coal_distance = data.distanceResults[k].min_distance
            if coal_distance <= 0 or distances[k] > 0.1:
                continue
            reference = _hull_distance(_world_vertices(self_clearance, pair.first),
                                       _world_vertices(self_clearance, pair.second))
            assert distances[k] == pytest.approx(reference, abs=1e-9)
            assert -1e-14 <= coal_distance - distances[k] < 1e-5
            checked += 1
    assert checked >= 10


def _point_jacobian(cost, joint: int, point: np.ndarray) -> np.ndarray:
    """d(point)/dq (3, nv) of a point [m] fixed to the body of ``joint``, by Pinocchio's joint Jacobian."""
    jacobian = pin.getJointJacobian(cost.model, cost.data, joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    return jacobian[:3] - pin.skew(point - cost.data.oMi[joint].translation) @ jacobian[3:]


def test_self_distances_are_differentiable_by_their_witness_points(panda, self_clearance, q_fold):
    """Each pair's dd/dq = u^T (J_b(p_b) - J_a(p_a)) against central differences of the distance along
    random directions of q (1e-6 relative), near the folded pose where the hand nears the shoulder.
    There coal's own distance jumps by up to ~2e-6 m between the two sides (docs/arms.md)."""
    generator, checked = np.random.default_rng(11), 0
    for _ in range(6):
        q = q_fold + generator.uniform(-0.15, 0.15, panda.model.nq)
        direction, step = generator.standard_normal(panda.model.nq), 1e-6
        pin.computeJointJacobians(self_clearance.model, self_clearance.data, q)
        pin.updateGeometryPlacements(self_clearance.model, self_clearance.data, self_clearance.geometry,
                                     self_clearance.geometry_data)
        close = self_clearance._pairs_within(0.1)
        numeric = (self_clearance.distances(q + step * direction)
                   - self_clearance.distances(q - step * direction)) / (2 * step)
        for k, distance, first, second in close:
            pair = self_clearance.geometry.collisionPairs[k]
            objects = self_clearance.geometry.geometryObjects
            unit = (second - first) / distance
            slope = unit @ (_point_jacobian(self_clearance, objects[pair.second].parentJoint, second)
                            - _point_jacobian(self_clearance, objects[pair.first].parentJoint, first)) @ direction
            assert slope == pytest.approx(numeric[k], rel=1e-6, abs=1e-7)
            checked += 1
    assert checked > 10


def test_self_clearance_gradient_matches_finite_differences_of_the_cost(panda, self_clearance, q_fold):
    """The cost's gradient in zeta (through the inverse kinematics) near the folded pose."""
    generator = np.random.default_rng(3)
    for _ in range(4):
        pose = np.array(FOLD_POSE) + generator.uniform(-0.01, 0.01, 6)
        zeta = generator.uniform(-0.3, 0.0, 1)
        q = panda.inverse_kinematics(pose, zeta, q_guess=q_fold)
        _check_zeta_gradient(panda, self_clearance, pose, zeta, q)


def test_self_clearance_gradient_along_the_null_space(panda, self_clearance, q_fold):
    """With the null-space parametrisation the cost is evaluated at q + N z: its gradient in z against
    central differences of H(q + h N e_j)."""
    from redres.null_space.kinematics import NullSpacePoints, null_bases, task_jacobian

    jacobian = task_jacobian(panda, q_fold[None])[1]
    bases = null_bases(jacobian)
    value, gradient = self_clearance.evaluate(NullSpacePoints(panda, q_fold[None], bases, jacobian))
    assert np.isfinite(value[0]) and value[0] < 0
    step = 1e-6
    shifted = [self_clearance.evaluate(KinematicPoints(panda, panda.integrate(q_fold[None], sign * step
                                                                              * bases[:, :, 0])))[0][0]
               for sign in (1.0, -1.0)]
    assert gradient[0, 0] == pytest.approx((shifted[0] - shifted[1]) / (2 * step), rel=1e-5)


def _coal_self_distances(robot):
    """min over the SRDF's pairs of coal's distances, by a geometry model built here from the URDF apart
    from redres (the full Panda with its fingers at 0, meshes as their convex hulls)."""
    model = pin.buildModelFromUrdf(str(PANDA_URDF))
    geometry = pin.buildGeomFromUrdf(model, str(PANDA_URDF), pin.GeometryType.COLLISION,
                                     package_dirs=[str(ROBOT_DATA.parent.parent)])
    for item in geometry.geometryObjects:
        if isinstance(item.geometry, pin.hppfcl.BVHModelBase):
            item.geometry.buildConvexRepresentation(False)
            item.geometry = item.geometry.convex
    geometry.addAllCollisionPairs()
    pin.removeCollisionPairs(model, geometry, str(PANDA_SRDF))
    data, geometry_data = model.createData(), pin.GeometryData(geometry)
    indices = [model.joints[model.getJointId(name)].idx_q for name in robot.actuated_names]

    def smallest(actuated: np.ndarray) -> float:
        q = pin.neutral(model)
        q[indices] = actuated
        pin.computeDistances(model, data, geometry, geometry_data, q)
        return min(result.min_distance for result in geometry_data.distanceResults)
    return smallest


@pytest.mark.slow
def test_a_panda_plan_with_self_clearance_keeps_the_hand_off_the_shoulder(panda, tmp_path):
    """The hand folds back beside the shoulder: held at panda_joint3 = 0, and in the default plan, it
    passes within 1.5 cm of panda_link2; with self_clearance the plan keeps every link pair over 3 cm
    (coal's distances on a geometry model built apart from redres)."""
    task = load_task(_write(tmp_path / "fold.toml", (
        'name = "fold"\ncoordinates = ["x", "y", "z", "rx", "ry", "rz"]\ndt = 0.002\nprofile = "quintic"\n'
        f"poses = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0], {FOLD_POSE}]\ndurations = [3.0]\n")))
    smallest = _coal_self_distances(panda)
    held, q = [], panda.q_home
    for pose in task.poses[::25]:
        q = panda.inverse_kinematics(pose, np.zeros(1), q_guess=q)
        held.append(smallest(q[panda.actuated_q]))
    folder = Path(panda.description.source).parent
    config = (folder / "plan.toml").read_text().replace("[smoothing]", (
        "self_clearance = 1.0\n[cost_options.self_clearance]\nactivation = 0.05\n[smoothing]"))
    plan = redres.plan(panda, task, _write(tmp_path / "plan.toml", config))
    without = redres.plan(panda, task)
    planned = [smallest(q) for q in plan.q[::5, panda.actuated_q]]
    assert min(held) < 0.015 and min(smallest(q) for q in without.q[::5, panda.actuated_q]) < 0.015
    assert min(planned) > 0.03
    actuated = plan.q[:, panda.actuated_q]
    assert np.all(actuated >= panda.lower[panda.actuated_q]) and np.all(actuated <= panda.upper[panda.actuated_q])


def test_parallel_faces_are_a_kink_and_the_cost_says_so(panda):
    """A box obstacle set face to face with a finger box, 2 cm off: the nearest points are not unique,
    the distance's one-sided derivatives under a rotation differ, and kink() names the pair; turned
    about two axes, a single corner is nearest and there is no kink."""
    cost = COSTS.get("clearance")(panda, obstacles=[{"shape": "box", "size": [0.01, 0.01, 0.01],
                                                      "position": [0.0, 0.0, 0.0]}], activation=0.03)
    objects = cost.geometry.geometryObjects
    finger = next(k for k, item in enumerate(objects) if item.name == "panda_leftfinger_3")
    data = panda.model.createData()
    pin.forwardKinematics(panda.model, data, panda.q_home)
    box = data.oMi[objects[finger].parentJoint] * objects[finger].placement
    offset = objects[finger].geometry.halfSide[2] + 0.005 + 0.02
    obstacle = objects[len(objects) - 1]

    def place(angle: float) -> None:
        turn = pin.SE3(pin.rpy.rpyToMatrix(angle, 1.5 * angle, 0.0), np.array([0.0, 0.0, offset]))
        obstacle.placement = box * turn

    place(0.0)
    points = KinematicPoints(panda, panda.q_home[None])
    assert "panda_leftfinger_3" in cost.kink(points) and "obstacle_0" in cost.kink(points)
    pair = next(k for k, p in enumerate(cost.geometry.collisionPairs) if p.first == finger)
    assert cost.distances(panda.q_home)[pair] == pytest.approx(0.02, abs=1e-12)
    step, slopes = 1e-6, []
    for sign in (1.0, -1.0):
        place(sign * step)
        slopes.append((cost.distances(panda.q_home)[pair] - 0.02) / step)
    assert abs(slopes[0] + slopes[1]) > 1e-3  # d(+h) - d(0) and d(-h) - d(0) both drop: a ridge
    place(0.2)
    assert cost.kink(points) == ""
