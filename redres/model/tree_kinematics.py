"""Forward kinematics of a Pinocchio tree model at many configurations at once.

For a tree of revolute, prismatic and unbounded revolute joints (URDF 'continuous', configuration
(cos q_i, sin q_i)), with aligned or unaligned axes a_i, joint i with parent p and placement M_i
is placed in the world at oMi = oMp * M_i * exp(a_i q_i), the motion
being a rotation by q_i [rad] about a_i (Rodrigues) or a translation a_i q_i [m]; a frame on joint
i is at oMf = oMi * M_f. With w_j and o_j the world axis and origin of joint j, column j of the
LOCAL_WORLD_ALIGNED Jacobian of a frame at p_f is [w_j x (p_f - o_j); w_j] (revolute) or
[w_j; 0] (prismatic) when j supports the frame, zero otherwise. Along a joint velocity v, with
Omega_j the angular velocity of body j and v_f, v_oj the velocities of the points p_f and o_j,
its time derivative is [(Omega_j x w_j) x (p_f - o_j) + w_j x (v_f - v_oj); Omega_j x w_j]
(revolute) or [Omega_j x w_j; 0] (prismatic). The loops over configurations, joints and
Jacobian entries are compiled (:mod:`~redres.model.tree_kernels`); this module builds their
index arrays once per model. A spherical joint (q a unit quaternion (x, y, z, w), v the angular
velocity in its own frame) is R_i = R_p R0 R(q) and has three revolute columns about the axes of
R_i through its centre; their variations turn with the joint's body (its angular velocity after
all three). A free-flyer (q = (t, quaternion)) and a planar joint (q = (x, y, cos, sin)) add
translation columns along the axes of R_i (prismatic ones, turning with the body), their
configurations moved by exp6 and SE(2)'s exp as Pinocchio's. A helical joint of pitch h turns as a
revolute joint and shifts by h q along its axis, its column [w x (p - o) + h w; w]. Universal,
ZYX-angle (SphericalZYX), translation and composite joints are chains of such one-velocity steps
at one place (each axis turned by the steps before it), so that their Jacobian variations are the
time derivatives (Pinocchio's leave out the derivative of these joints' motion subspaces). A model
with any other joint type (ellipsoid, mimic) falls back to Pinocchio, one configuration at a time.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from . import tree_kernels

_LWA = pin.LOCAL_WORLD_ALIGNED
_ALIGNED = {f"JointModel{kind}{name}": (kind != "P", axis, kind == "RUB")
            for kind in ("R", "P", "RUB") for name, axis in zip("XYZ", np.eye(3))}
"""Revolute (R), prismatic (P) and unbounded revolute (RUB: URDF 'continuous', q = (cos, sin)) joints
along an axis of their own frame: (revolute?, axis, unbounded?)."""
_UNALIGNED = {"JointModelRevoluteUnaligned": (True, False), "JointModelPrismaticUnaligned": (False, False),
              "JointModelRevoluteUnboundedUnaligned": (True, True)}
"""The same along any axis: (revolute?, unbounded?)."""
_HELICAL = {f"JointModelH{name}": axis for name, axis in zip("XYZ", np.eye(3))}
"""Helical joints along an axis of their own frame (a turn by q [rad] and a shift of pitch * q [m])."""
_CHAINS = {"JointModelSphericalZYX": (np.eye(3)[[2, 1, 0]], True),
           "JointModelTranslation": (np.eye(3), False)}
"""Joints that are chains of one-velocity steps at one place: ZYX Euler angles q = (z, y, x) [rad]
(R = Rz Ry Rx, each angle's column a rotation about its axis after the ones before), translation
q = (x, y, z) [m] along the axes of its frame: (the steps' axes, revolute?)."""
_MULTIPLE = {"JointModelSpherical": (1, (0, 1, 2), (2, 3, 3)),
             "JointModelFreeFlyer": (2, (3, 4, 5, 0, 1, 2), (4, 3, 3, 3, 3, 3)),
             "JointModelPlanar": (3, (3, 4, 2), (5, 3, 3))}
"""Joints of several velocities, in the joint's own frame: spherical (q a unit quaternion (x, y, z, w),
v the angular velocity [rad/s]), free-flyer (q = (t [m], quaternion), v = (linear [m/s], angular)),
planar (q = (x, y [m], cos, sin), v = (vx, vy [m/s], rate about z [rad/s])): (their code in the
kernels, each column's axis: 0-2 a rotation about that axis, 3-5 a translation along axis k - 3,
each column's layout code)."""


@dataclass(frozen=True)
class _Segment:
    """One step of the kernels' chain: a Pinocchio joint is one or several of them (a universal
    joint two turns, a composite joint its parts), each moved by configuration entries from
    ``idx_q`` and velocity columns ``idx_v`` to ``idx_v + nv``.

    Attributes:
        placement: Placement after the previous step (the first: after the joint's placement).
        axis: Unit axis in the step's frame (zero for a joint of several velocities).
        revolute: Whether q turns about the axis [rad].
        slide: Shift along the axis per unit of q (1 prismatic, the pitch [m/rad] helical, else 0).
        unbounded: q = (cos, sin) of the angle.
        multiple: 0, or the code of a joint of several velocities (:data:`_MULTIPLE`).
    """

    placement: pin.SE3
    axis: np.ndarray
    revolute: bool
    slide: float
    unbounded: bool
    multiple: int
    idx_q: int
    idx_v: int
    nv: int


def _skew(axis: np.ndarray) -> np.ndarray:
    """The matrix K with K b = axis x b, shape (3, 3)."""
    x, y, z = axis
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _segments(joint: pin.JointModel) -> list[_Segment] | None:
    """The steps of a natively supported joint, None for another type (an ellipsoid or mimic joint,
    or a composite holding one)."""
    name, identity, q, v = joint.shortname(), pin.SE3.Identity(), joint.idx_q, joint.idx_v

    def one(axis: np.ndarray, revolute: bool, slide: float = 0.0, unbounded: bool = False, at: int = 0) -> _Segment:
        return _Segment(identity, np.asarray(axis, dtype=float), revolute, slide, unbounded, 0, q + at, v + at, 1)

    if name in _MULTIPLE:
        return [_Segment(identity, np.zeros(3), True, 0.0, False, _MULTIPLE[name][0], q, v, joint.nv)]
    if name in _ALIGNED:
        revolute, axis, unbounded = _ALIGNED[name]
        return [one(axis, revolute, 0.0 if revolute else 1.0, unbounded)]
    if name in _UNALIGNED:
        revolute, unbounded = _UNALIGNED[name]
        data = joint.createData()  # the axis from the (constant) motion subspace: [linear; angular]
        joint.calc(data, np.array([1.0, 0.0]) if unbounded else np.zeros(1))
        motion = np.array(data.S, dtype=float).ravel()
        return [one(motion[3:] if revolute else motion[:3], revolute, 0.0 if revolute else 1.0, unbounded)]
    if name in _HELICAL:
        return [one(_HELICAL[name], True, joint.extract().pitch)]
    if name == "JointModelHelicalUnaligned":
        concrete = joint.extract()
        return [one(concrete.axis, True, concrete.pitch)]
    if name == "JointModelUniversal":
        concrete = joint.extract()
        return [one(concrete.axis1, True), one(concrete.axis2, True, at=1)]
    if name in _CHAINS:
        axes, revolute = _CHAINS[name]
        return [one(axis, revolute, 0.0 if revolute else 1.0, at=k) for k, axis in enumerate(axes)]
    if name == "JointModelComposite":
        concrete, steps = joint.extract(), []
        for part, placement in zip(concrete.joints, concrete.jointPlacements):
            inner = _segments(part)
            if not inner:
                return None
            steps += [replace(inner[0], placement=placement * inner[0].placement)] + inner[1:]
        return steps or None
    return None


def _quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a b of quaternions (x, y, z, w), shape (N, 4)."""
    x, y, z, w = a.T
    bx, by, bz, bw = b.T
    return np.column_stack([w * bx + x * bw + y * bz - z * by, w * by - x * bz + y * bw + z * bx,
                            w * bz + x * by - y * bx + z * bw, w * bw - x * bx - y * by - z * bz])


def _exp_quaternion(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation vectors [rad], shape (N, 3) -> (N, 4)."""
    angle = np.linalg.norm(rotation, axis=1)
    half_sine = np.where(angle > 1e-12, np.sin(0.5 * angle) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.column_stack([rotation * half_sine[:, None], np.cos(0.5 * angle)])


def _turn_quaternion(quaternion: np.ndarray, rotation: np.ndarray, hemisphere: bool) -> np.ndarray:
    """Quaternions (N, 4) times exp3 of local rotation vectors (N, 3) [rad], renormalised, and if
    ``hemisphere`` in that of the first (Pinocchio's SE(3) integrate does so, its SO(3) one not)."""
    turned = _quaternion_product(quaternion, _exp_quaternion(rotation))
    turned /= np.linalg.norm(turned, axis=1, keepdims=True)
    if not hemisphere:
        return turned
    return np.where(np.sum(turned * quaternion, axis=1, keepdims=True) < 0.0, -turned, turned)


def _log_quaternion(quaternion: np.ndarray) -> np.ndarray:
    """Rotation vectors [rad] in [0, pi] of unit quaternions (x, y, z, w), shape (N, 4) -> (N, 3)."""
    quaternion = np.where(quaternion[:, 3:] < 0.0, -quaternion, quaternion)  # the shorter way round
    vector, w = quaternion[:, :3], quaternion[:, 3]
    sine = np.linalg.norm(vector, axis=1)
    angle = 2.0 * np.arctan2(sine, w)
    scale = np.where(sine > 1e-12, angle / np.where(sine > 1e-12, sine, 1.0), 2.0 / np.maximum(w, 1e-300))
    return vector * scale[:, None]


def _quaternion_matrix(quaternion: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions (x, y, z, w), shape (N, 4) -> (N, 3, 3)."""
    x, y, z, w = quaternion.T
    return np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
                     2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                     2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=1).reshape(-1, 3, 3)


def _left_jacobian(rotation: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """V(w) b = b + (1 - cos t)/t^2 w x b + (t - sin t)/t^3 w x (w x b), t = |w|, for rows (N, 3)."""
    angle = np.linalg.norm(rotation, axis=1)
    small = angle < 1e-6
    safe = np.where(small, 1.0, angle)
    first = np.where(small, 0.5 - angle**2 / 24, (1 - np.cos(safe)) / safe**2)
    second = np.where(small, 1 / 6 - angle**2 / 120, (safe - np.sin(safe)) / safe**3)
    once = np.cross(rotation, vector)
    return vector + first[:, None] * once + second[:, None] * np.cross(rotation, once)


def _planar_left_jacobian(rate: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """SE(2)'s V(rate) b = [[sin r/r, -(1 - cos r)/r], [(1 - cos r)/r, sin r/r]] b, rows (N, 2)."""
    small = np.abs(rate) < 1e-6
    safe = np.where(small, 1.0, rate)
    along = np.where(small, 1 - rate**2 / 6, np.sin(safe) / safe)
    across = np.where(small, 0.5 * rate, (1 - np.cos(safe)) / safe)
    return np.column_stack([along * vector[:, 0] - across * vector[:, 1], across * vector[:, 0] + along * vector[:, 1]])


@dataclass(frozen=True)
class FrameStates:
    """World placements and LOCAL_WORLD_ALIGNED Jacobians of frames at N configurations.

    The last two fields serve :meth:`TreeKinematics.jacobian_variation`; they are None off the
    native path.

    Attributes:
        positions: Frame origins in the world [m], shape (N, F, 3).
        rotations: Frame orientations in the world, shape (N, F, 3, 3).
        jacobians: LWA frame Jacobians, linear rows 0-2 [m/rad or 1], angular rows 3-5 [1 or 0],
            shape (N, F, 6, nv).
        q: The configurations, shape (N, nq).
        joint_axes: World axis of the joint of each velocity column, shape (N, nv, 3).
        joint_origins: World origin of that joint [m], shape (N, nv, 3).
    """

    positions: np.ndarray
    rotations: np.ndarray
    jacobians: np.ndarray
    q: np.ndarray = field(repr=False)
    joint_axes: np.ndarray | None = field(default=None, repr=False)
    joint_origins: np.ndarray | None = field(default=None, repr=False)


class TreeKinematics:
    """Batched frame placements, Jacobians and Jacobian variations of a Pinocchio tree model.

    Args:
        model: The tree model; it is read once here and must not change afterwards.
        frames: Ids of the frames of ``model`` to evaluate, in the order of the output arrays.
        rows: Which Jacobian rows to compute, a boolean mask (F, 6); the others may be left
            zero (default: all).
    """

    def __init__(self, model: pin.Model, frames: Sequence[int], rows: np.ndarray | None = None):
        self.model = model
        self.frames = tuple(int(f) for f in frames)
        self._data = model.createData()
        self._plans: dict[tuple[bytes, bytes], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        steps = [_segments(model.joints[i]) for i in range(1, model.njoints)]
        self._vectorized = all(step is not None for step in steps)
        if not self._vectorized:
            return
        # the kernels' chain of steps (index 0: the universe), parents first; body[i]: the step that
        # carries joint i's body (its last)
        segments: list[_Segment] = [_Segment(pin.SE3.Identity(), np.zeros(3), False, 0.0, False, 0, 0, 0, 0)]
        parents, body = [0], [0]
        for i in range(1, model.njoints):
            for k, segment in enumerate(steps[i - 1] or []):
                if k == 0:
                    segment = replace(segment, placement=model.jointPlacements[i] * segment.placement)
                parents.append(body[model.parents[i]] if k == 0 else len(segments) - 1)
                segments.append(segment)
            body.append(len(segments) - 1)
        # per step: parent, configuration entry, revolute?, unbounded?, slide, and the columns of
        # [R0, R0 K, R0 K^2, R0 a, t0] for placement (R0, t0) and axis a (K: a's cross matrix)
        self._parents = np.array(parents, dtype=np.int64)
        self._idx_q = np.array([segment.idx_q for segment in segments], dtype=np.int64)
        self._revolute = np.array([segment.revolute for segment in segments])
        self._unbounded = np.array([segment.unbounded for segment in segments])
        self._slide = np.array([segment.slide for segment in segments])
        self._multiple = np.array([segment.multiple for segment in segments], dtype=np.int64)
        self._constants = np.zeros((len(segments), 11, 3))
        for i, segment in enumerate(segments[1:], start=1):
            rotation, axis = segment.placement.rotation, segment.axis
            skew = _skew(axis)
            self._constants[i] = np.column_stack([rotation, rotation @ skew, rotation @ skew @ skew,
                                                  rotation @ axis, segment.placement.translation]).T
        # velocity column c belongs to step column_joint[c]; the columns of a joint of several velocities
        # turn about or slide along its frame's axes column_axis[c] (else -1) and form a chain;
        # column_of[s]: step s's last column
        self._column_joint = np.zeros(model.nv, dtype=np.int64)
        self._column_axis = np.full(model.nv, -1, dtype=np.int64)
        self._layout = np.zeros(model.nv, dtype=np.int64)  # 0 vector, 1 (cos, sin), 2-5 a multiple's columns
        column_of = {0: model.nv}  # the universe, at rest
        for s, segment in enumerate(segments[1:], start=1):
            columns = list(range(segment.idx_v, segment.idx_v + segment.nv))
            self._column_joint[columns] = s
            column_of[s] = columns[-1]
            if segment.multiple:
                kind = _MULTIPLE[next(name for name, k in _MULTIPLE.items() if k[0] == segment.multiple)]
                self._column_axis[columns] = kind[1]
                self._layout[columns] = kind[2]
            elif segment.unbounded:
                self._layout[columns] = 1
        self._column_body = np.array([column_of[int(s)] for s in self._column_joint], dtype=np.int64)
        self._column_revolute = np.where(self._column_axis < 0, self._revolute[self._column_joint],
                                         self._column_axis < 3)
        self._column_slide = np.where(self._column_axis < 0, self._slide[self._column_joint],
                                      (self._column_axis >= 3).astype(float))
        self._column_order = np.array([c for segment in segments[1:]
                                       for c in range(segment.idx_v, segment.idx_v + segment.nv)], dtype=np.int64)
        self._column_parent = np.array([column_of[int(self._parents[self._column_joint[c]])]
                                        if c == segments[int(self._column_joint[c])].idx_v else c - 1
                                        for c in range(model.nv)], dtype=np.int64)
        # frames: their parent joints and the columns of their [R0 | t0] placements, (F, 4, 3)
        parent_joints = [model.frames[f].parentJoint for f in self.frames]
        self._frame_joint = np.array([body[j] for j in parent_joints], dtype=np.int64)
        self._frame_column = np.array([column_of[body[j]] for j in parent_joints], dtype=np.int64)
        self._frame_constants = np.array([np.column_stack([model.frames[f].placement.rotation,
                                                           model.frames[f].placement.translation]).T
                                          for f in self.frames]).reshape(len(self.frames), 4, 3)
        # the nonzero Jacobian columns, (frame slot, column) pairs
        pairs = [(s, c) for s, joint in enumerate(parent_joints) for k in model.supports[joint] if k
                 for c in range(model.joints[k].idx_v, model.joints[k].idx_v + model.joints[k].nv)]
        self._pair_frame, self._pair_column = np.array(pairs, dtype=np.int64).reshape(-1, 2).T.copy()
        # the Jacobian entries to fill: (component, pair) and their places in a flat (F, 6, nv)
        wanted = np.ones((len(self.frames), 6), dtype=bool) if rows is None else np.asarray(rows, dtype=bool)
        component, pair = np.nonzero(wanted[self._pair_frame].T)
        self._fill = tuple(np.ascontiguousarray(a, dtype=np.int64) for a in (
            component, pair, (self._pair_frame[pair] * 6 + component) * model.nv + self._pair_column[pair]))
        self.state_arguments = (self._parents, self._idx_q, self._revolute, self._unbounded, self._constants,
                                self._frame_joint, self._frame_constants, self._column_joint, self._pair_frame,
                                self._pair_column, *self._fill, self._multiple, self._column_axis, self._slide)
        """The arguments of :func:`~redres.model.tree_kernels.frame_states` after q, but its last."""

    @property
    def configuration_layout(self) -> tuple[np.ndarray, np.ndarray]:
        """For each velocity column, its step's (first) configuration entry and its kind: 0 a vector
        entry, 1 an unbounded revolute joint's angle (q = (cos, sin)), 2, 4 and 5 the first column of
        a spherical, free-flyer and planar joint, 3 their other columns; native trees only."""
        return self._idx_q[self._column_joint], self._layout

    @property
    def vectorized(self) -> bool:
        """True when every joint type is supported natively (compiled kernels; else Pinocchio per configuration)."""
        return self._vectorized

    def integrate(self, q: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """q (+) velocity for configurations (N, nq) and tangents (N, nv), as ``pin.integrate``."""
        if self.model.nq == self.model.nv:  # all joints 1-DOF: the configuration space is a vector space
            return q + velocity
        if self._vectorized:  # (cos, sin) turned by the angle, a quaternion times exp3 of the step
            entry, layout = self.configuration_layout
            moved = np.array(q, dtype=float)
            vector, unbounded, spherical = layout == 0, layout == 1, np.flatnonzero(layout == 2)
            moved[:, entry[vector]] += velocity[:, vector]
            first, angle = entry[unbounded], velocity[:, unbounded]
            cosine, sine, c, s = np.cos(angle), np.sin(angle), q[:, first], q[:, first + 1]
            moved[:, first], moved[:, first + 1] = c * cosine - s * sine, s * cosine + c * sine
            for column in spherical:
                at = entry[column]
                moved[:, at:at + 4] = _turn_quaternion(q[:, at:at + 4], velocity[:, column:column + 3], False)
            for column in np.flatnonzero(layout == 4):  # exp6: t + R V(w) v, quaternion times exp3(w)
                at, linear, angular = entry[column], velocity[:, column:column + 3], velocity[:, column + 3:column + 6]
                moved[:, at:at + 3] += np.einsum("nij,nj->ni", _quaternion_matrix(q[:, at + 3:at + 7]),
                                                 _left_jacobian(angular, linear))
                moved[:, at + 3:at + 7] = _turn_quaternion(q[:, at + 3:at + 7], angular, True)
            for column in np.flatnonzero(layout == 5):  # SE(2)'s exp
                at, rate = entry[column], velocity[:, column + 2]
                shift = _planar_left_jacobian(rate, velocity[:, column:column + 2])
                c, s = q[:, at + 2], q[:, at + 3]
                moved[:, at] += c * shift[:, 0] - s * shift[:, 1]
                moved[:, at + 1] += s * shift[:, 0] + c * shift[:, 1]
                turned = np.column_stack([c * np.cos(rate) - s * np.sin(rate), s * np.cos(rate) + c * np.sin(rate)])
                moved[:, at + 2:at + 4] = turned / np.linalg.norm(turned, axis=1, keepdims=True)
            return moved
        return np.array([pin.integrate(self.model, a, b) for a, b in zip(q, velocity)]).reshape(np.shape(q))

    def difference(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        """The tangents (N, nv) that :meth:`integrate` takes configurations ``q`` to ``target`` (N, nq) with."""
        if self.model.nq == self.model.nv:
            return target - q
        if self._vectorized:  # the angle from (c, s) to (c', s'), log3 of a quaternion's relative rotation
            entry, layout = self.configuration_layout
            tangent = np.empty((len(q), self.model.nv))
            vector, unbounded = layout == 0, layout == 1
            tangent[:, vector] = target[:, entry[vector]] - q[:, entry[vector]]
            first = entry[unbounded]
            c, s, c_to, s_to = q[:, first], q[:, first + 1], target[:, first], target[:, first + 1]
            tangent[:, unbounded] = np.arctan2(c * s_to - s * c_to, c * c_to + s * s_to)
            for column in np.flatnonzero(layout == 2):
                at = entry[column]
                inverse = q[:, at:at + 4] * np.array([-1.0, -1.0, -1.0, 1.0])
                tangent[:, column:column + 3] = _log_quaternion(_quaternion_product(inverse, target[:, at:at + 4]))
            for column in np.flatnonzero(layout == 4):  # log6 of the relative placement
                at = entry[column]
                inverse = q[:, at + 3:at + 7] * np.array([-1.0, -1.0, -1.0, 1.0])
                angular = _log_quaternion(_quaternion_product(inverse, target[:, at + 3:at + 7]))
                local = np.einsum("nji,nj->ni", _quaternion_matrix(q[:, at + 3:at + 7]),
                                  target[:, at:at + 3] - q[:, at:at + 3])
                tangent[:, column:column + 3] = np.linalg.solve(
                    np.array([_left_jacobian(w[None].repeat(3, 0), np.eye(3)).T for w in angular]),
                    local[:, :, None])[:, :, 0]
                tangent[:, column + 3:column + 6] = angular
            for column in np.flatnonzero(layout == 5):  # SE(2)'s log
                at = entry[column]
                c, s, c_to, s_to = q[:, at + 2], q[:, at + 3], target[:, at + 2], target[:, at + 3]
                rate = np.arctan2(c * s_to - s * c_to, c * c_to + s * s_to)
                dx, dy = target[:, at] - q[:, at], target[:, at + 1] - q[:, at + 1]
                local = np.column_stack([c * dx + s * dy, -s * dx + c * dy])
                along, across = _planar_left_jacobian(rate, np.array([[1.0, 0.0]])).T
                size = along * along + across * across
                tangent[:, column] = (along * local[:, 0] + across * local[:, 1]) / size
                tangent[:, column + 1] = (-across * local[:, 0] + along * local[:, 1]) / size
                tangent[:, column + 2] = rate
            return tangent
        return np.array([pin.difference(self.model, a, b) for a, b in zip(q, target)]).reshape(len(q), self.model.nv)

    def evaluate(self, q: np.ndarray) -> FrameStates:
        """Placements and LWA Jacobians of the frames at configurations ``q`` of shape (N, nq)."""
        q = np.array(q, dtype=float)  # a copy: the states keep it
        if q.ndim != 2 or q.shape[1] != self.model.nq:
            raise ValueError(f"q must have shape (N, {self.model.nq}), got {q.shape}")
        if self._vectorized:
            return self._evaluate(q)
        return self._evaluate_pinocchio(q)

    def jacobian_variation(self, states: FrameStates, velocity: np.ndarray,
                           rows: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """Time derivatives of rows of the LWA frame Jacobians along joint velocities, shape (N, D, R, nv).

        Args:
            states: The result of :meth:`evaluate` at N configurations.
            velocity: D joint velocities per configuration [rad/s or m/s], shape (N, D, nv).
            rows: (frame slots, components 0-5) of the R rows wanted; default all F * 6 rows,
                frame by frame (reshape to (N, D, F, 6, nv)).
        """
        velocity = np.asarray(velocity, dtype=float)
        expected = (states.q.shape[0], self.model.nv)
        if velocity.ndim != 3 or (velocity.shape[0], velocity.shape[2]) != expected:
            raise ValueError(f"velocity must have shape ({expected[0]}, D, {expected[1]}), got {velocity.shape}")
        if rows is None:
            rows = (np.repeat(np.arange(len(self.frames)), 6), np.tile(np.arange(6), len(self.frames)))
        slots, components = (np.asarray(r, dtype=int) for r in rows)
        if self._vectorized and states.joint_axes is not None:
            return self._variation(states, velocity, slots, components)
        return self._variation_pinocchio(states.q, velocity)[:, :, slots, components]

    def _row_plan(self, slots: np.ndarray,
                  components: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Index arrays for the Jacobian rows (slots, components), cached per request.

        Returns:
            For each nonzero output entry: its component, its (frame, supporting column) pair
            and its place in the flat (R * nv) rows; then the pairs named, each once.
        """
        key = (slots.tobytes(), components.tobytes())
        if key not in self._plans:
            source_component: list[int] = []
            source_pair: list[int] = []
            place: list[int] = []
            for r, (slot, component) in enumerate(zip(slots, components)):
                for p in np.flatnonzero(self._pair_frame == slot):
                    source_component.append(component)
                    source_pair.append(int(p))
                    place.append(r * self.model.nv + self._pair_column[p])
            self._plans[key] = (np.array(source_component, dtype=np.int64), np.array(source_pair, dtype=np.int64),
                                np.array(place, dtype=np.int64), np.unique(np.array(source_pair, dtype=np.int64)))
        return self._plans[key]

    def _evaluate(self, q: np.ndarray) -> FrameStates:
        positions, rotations, jacobians, axes, origins = tree_kernels.frame_states(
            q, *self.state_arguments, len(self.frames) * 6 * self.model.nv)
        return FrameStates(positions, rotations, jacobians.reshape(len(q), len(self.frames), 6, self.model.nv), q,
                           axes, origins)

    def _variation(self, states: FrameStates, velocity: np.ndarray, slots: np.ndarray,
                   components: np.ndarray) -> np.ndarray:
        variation = tree_kernels.jacobian_variation(
            states.positions, states.joint_axes, states.joint_origins, np.ascontiguousarray(velocity),
            self._column_order, self._column_parent, self._column_body, self._column_revolute, self._column_slide,
            self._frame_column,
            self._pair_frame, self._pair_column, *self._row_plan(slots, components), len(slots) * self.model.nv)
        return variation.reshape(velocity.shape[:2] + (len(slots), self.model.nv))

    def _evaluate_pinocchio(self, q: np.ndarray) -> FrameStates:
        model, data, frames = self.model, self._data, self.frames
        positions = np.empty((len(q), len(frames), 3))
        rotations = np.empty((len(q), len(frames), 3, 3))
        jacobians = np.empty((len(q), len(frames), 6, model.nv))
        for n, configuration in enumerate(q):
            pin.computeJointJacobians(model, data, configuration)
            pin.updateFramePlacements(model, data)
            for s, f in enumerate(frames):
                positions[n, s], rotations[n, s] = data.oMf[f].translation, data.oMf[f].rotation
                jacobians[n, s] = pin.getFrameJacobian(model, data, f, _LWA)
        return FrameStates(positions, rotations, jacobians, q)

    def _variation_pinocchio(self, q: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """All frames' variations, shape (N, D, F, 6, nv)."""
        model, data = self.model, self._data
        variation = np.empty(velocity.shape[:2] + (len(self.frames), 6, model.nv))
        for n, d in np.ndindex(*velocity.shape[:2]):
            pin.computeJointJacobiansTimeVariation(model, data, q[n], velocity[n, d])
            pin.updateFramePlacements(model, data)
            for s, f in enumerate(self.frames):
                variation[n, d, s] = pin.getFrameJacobianTimeVariation(model, data, f, _LWA)
        return variation
