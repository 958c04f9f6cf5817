"""Task coordinates (redres.model.task_coordinates) against Pinocchio and finite differences."""

import numpy as np
import pinocchio as pin
import pytest

from redres.model.task_coordinates import TaskCoordinates, jlog3, log3


def _rotations(count: int, generator: np.random.Generator, largest: float = 3.1) -> np.ndarray:
    axes = generator.standard_normal((count, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = generator.uniform(0.0, largest, count)
    angles[:4] = [0.0, 1e-9, 1e-3, 3.14159]  # the series branch, and next to pi
    return np.array([pin.exp3(a * n) for a, n in zip(angles, axes)]), angles[:, None] * axes


def test_log3_and_jlog3_match_pinocchio():
    rotations, theta = _rotations(200, np.random.default_rng(1))
    ours = log3(rotations)
    assert np.allclose(ours, [pin.log3(r) for r in rotations], atol=1e-9)
    assert np.allclose(ours, theta, atol=1e-9)
    assert np.allclose(jlog3(ours[:150]), [pin.Jlog3(r) for r in rotations[:150]], atol=1e-8)


def _sample_model():
    """A 6-joint serial arm (Pinocchio's sample manipulator) and its last frame."""
    model = pin.buildSampleModelManipulator()
    return model, model.createData(), model.nframes - 1


def _frame_terms(model, data, frame, q):
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    placement = data.oMf[frame]
    jacobian = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    return placement.translation.copy(), placement.rotation.copy(), jacobian.copy()


def _reference():
    axes = pin.rpy.rpyToMatrix(0.3, -0.5, 1.1)
    return dict(reference="tilted", origin=np.array([0.1, -0.2, 0.3]), axes=axes)


@pytest.mark.parametrize("names", [("x", "y", "z", "rx", "ry", "rz"), ("rx", "ry", "rz"), ("x", "z", "ry"),
                                   ("x", "y", "rz")])
def test_coordinates_and_their_jacobian(names):
    """Values against Pinocchio (log3 of R_F^T R), the Jacobian against central differences along
    q, its variation against central differences of the Jacobian."""
    model, data, frame = _sample_model()
    task = TaskCoordinates(names, **_reference())
    generator = np.random.default_rng(2)
    for _ in range(5):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        p, r, jac = _frame_terms(model, data, frame, q)
        values, matrix = task.terms(p[None], r[None], jac[None])
        relative = task.axes.T @ r
        full = np.concatenate([task.axes.T @ (p - task.origin), pin.log3(relative)])
        expected = [full[["x", "y", "z", "rx", "ry", "rz"].index(n)] for n in names]
        if task.planar and "rz" in names:
            expected[names.index("rz")] = np.arctan2(relative[1, 0], relative[0, 0])
        assert np.allclose(values[0], expected, atol=1e-12)
        step = 1e-6
        numeric = np.empty_like(matrix[0])
        for j in range(model.nv):
            e = np.zeros(model.nv)
            e[j] = step
            plus = task.terms(*[a[None] for a in _frame_terms(model, data, frame, q + e)])[0][0]
            minus = task.terms(*[a[None] for a in _frame_terms(model, data, frame, q - e)])[0][0]
            numeric[:, j] = task.error(plus[None], minus[None])[0] / (2 * step)
        assert np.allclose(matrix[0], numeric, atol=1e-7)
        velocity = generator.standard_normal((1, 2, model.nv))
        # the frame Jacobian's own variation along each velocity, by differences
        frame_variation = np.empty((1, 2, 6, model.nv))
        task_variation = np.empty((1, 2, len(names), model.nv))
        for d in range(2):
            after = [a[None] for a in _frame_terms(model, data, frame, q + step * velocity[0, d])]
            before = [a[None] for a in _frame_terms(model, data, frame, q - step * velocity[0, d])]
            frame_variation[0, d] = (after[2][0] - before[2][0]) / (2 * step)
            task_variation[0, d] = (task.terms(*after)[1][0] - task.terms(*before)[1][0]) / (2 * step)
        ours = task.jacobian_variation(r[None], jac[None], frame_variation, velocity)
        assert np.allclose(ours, task_variation, atol=1e-6)


def test_planar_angle_is_the_rotation_vector_about_z():
    """For a rotation about F's z axis the planar angle and the rotation vector agree."""
    task_planar, task_spatial = TaskCoordinates(("rz",)), TaskCoordinates(("rx", "ry", "rz"))
    angles = np.linspace(-3.0, 3.0, 13)
    rotations = np.array([pin.exp3(np.array([0.0, 0.0, a])) for a in angles])
    jacobians = np.zeros((len(angles), 6, 1))
    jacobians[:, 5] = 1.0  # a revolute joint about z
    planar, planar_row = task_planar.terms(np.zeros((13, 3)), rotations, jacobians)
    spatial, spatial_rows = task_spatial.terms(np.zeros((13, 3)), rotations, jacobians)
    assert np.allclose(planar[:, 0], angles) and np.allclose(spatial, np.c_[0 * angles, 0 * angles, angles])
    assert np.allclose(planar_row[:, 0], spatial_rows[:, 2])


def test_planar_robot_in_a_tilted_plane_plans_as_in_the_world_plane():
    """The 3PRRR mounted in a tilted plane, its task x y rz measured in that plane's frame: the
    same actuator values along the pick-and-place as the 3PRRR in the world's x-y plane, and its
    platform where the plane's placement puts it."""
    from bundled import load_variant

    from redres.model.description import expand_xacro, parse_urdf
    from redres.model.loading import bundled_robots
    from redres.model.robot_model import RobotModel
    from redres.planning.pipeline import default_task

    flat = load_variant("2PRRR+RRR")
    path = bundled_robots()["3prrr"]
    text = expand_xacro(path, {"variant": "2PRRR+RRR"})
    placement = pin.SE3(pin.rpy.rpyToMatrix(0.4, -0.3, 0.5), np.array([0.1, 0.2, 0.3]))
    rpy = " ".join(repr(float(a)) for a in pin.rpy.matrixToRpy(placement.rotation))
    xyz = " ".join(repr(float(a)) for a in placement.translation)
    text = text.replace('<parent link="world"/>', '<parent link="plane"/>')
    text = text.replace('<link name="world"/>', f'<link name="world"/><link name="plane"/><joint name="plane_joint" '
                        f'type="fixed"><parent link="world"/><child link="plane"/><origin xyz="{xyz}" rpy="{rpy}"/>'
                        '</joint>', 1)
    text = text.replace('coordinates="x y rz"', 'coordinates="x y rz" reference="plane"')
    assert text.count('reference="plane"') == 1
    tilted = RobotModel(parse_urdf(text, path, {"variant": "2PRRR+RRR"}))
    assert not tilted.equations.compiled_task and flat.equations.compiled_task
    task = default_task(flat)
    rows = np.arange(0, len(task.poses), 50)
    zeta = np.column_stack([0.05 * np.sin(task.time[rows]), -0.04 * task.time[rows]])
    expected = flat.inverse_kinematics_path(task.poses[rows], zeta, times=task.time[rows])
    ours = tilted.inverse_kinematics_path(task.poses[rows], zeta, times=task.time[rows])
    np.testing.assert_allclose(tilted.actuated(ours), flat.actuated(expected), rtol=0, atol=1e-9)
    np.testing.assert_allclose(tilted.pose(ours), task.poses[rows], rtol=0, atol=1e-12)
    np.testing.assert_allclose(tilted.jacobian(ours), flat.jacobian(expected), rtol=0, atol=1e-8)
    positions = tilted.frame_positions(ours, ["platform"])[0][:, 0]
    in_plane = np.column_stack([task.poses[rows, :2], np.zeros(len(rows))])
    np.testing.assert_allclose(positions, placement.translation + in_plane @ placement.rotation.T, atol=1e-12)
