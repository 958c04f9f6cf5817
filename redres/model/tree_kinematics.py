"""Forward kinematics of a Pinocchio tree model at many configurations at once, in numpy.

For a tree of 1-DOF revolute and prismatic joints (aligned or unaligned axes a_i), joint i with
parent p and placement M_i is placed in the world at oMi = oMp * M_i * exp(a_i q_i), the motion
being a rotation by q_i [rad] about a_i (Rodrigues) or a translation a_i q_i [m]; a frame on joint
i is at oMf = oMi * M_f. With w_j and o_j the world axis and origin of joint j, column j of the
LOCAL_WORLD_ALIGNED Jacobian of a frame at p_f is [w_j x (p_f - o_j); w_j] (revolute) or
[w_j; 0] (prismatic) when j supports the frame, zero otherwise. Along a joint velocity v, with
Omega_j the angular velocity of body j and v_f, v_oj the velocities of the points p_f and o_j,
its time derivative is [(Omega_j x w_j) x (p_f - o_j) + w_j x (v_f - v_oj); Omega_j x w_j]
(revolute) or [Omega_j x w_j; 0] (prismatic). The joints are a Python loop; the configurations
are stacked arrays. A model with any other joint type falls back to Pinocchio, one
configuration at a time, with the same results; so do a few configurations, for speed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

_LWA = pin.LOCAL_WORLD_ALIGNED
_FEW = 6
"""Up to this many configurations, Pinocchio one at a time is faster than the stacked arrays."""
_ALIGNED = {f"JointModel{kind}{name}": (kind == "R", axis) for kind in "RP" for name, axis in zip("XYZ", np.eye(3))}
"""Revolute (R) and prismatic (P) joints along an axis of their own frame: (revolute?, axis)."""


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of 3-vectors stored along the first axis, broadcast on the others."""
    out = np.empty(np.broadcast(a, b).shape)
    for k, (k1, k2) in enumerate(((1, 2), (2, 0), (0, 1))):
        np.multiply(a[k1], b[k2], out=out[k])
        out[k] -= a[k2] * b[k1]
    return out


def _skew(axis: np.ndarray) -> np.ndarray:
    """The matrix K with K b = axis x b, shape (3, 3)."""
    x, y, z = axis
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _native_joint(joint: pin.JointModel) -> tuple[bool, np.ndarray] | None:
    """(revolute?, unit axis in the joint frame) of a natively supported joint, None for another type."""
    name = joint.shortname()
    if name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        return name == "JointModelRevoluteUnaligned", np.array(joint.extract().axis, dtype=float)
    return _ALIGNED.get(name)


@dataclass(frozen=True)
class FrameStates:
    """World placements and LOCAL_WORLD_ALIGNED Jacobians of frames at N configurations.

    The last three fields serve :meth:`TreeKinematics.jacobian_variation`; they put vector
    components first and configurations last, and are None off the native path.

    Attributes:
        positions: Frame origins in the world [m], shape (N, F, 3).
        rotations: Frame orientations in the world, shape (N, F, 3, 3).
        jacobians: LWA frame Jacobians, linear rows 0-2 [m/rad or 1], angular rows 3-5 [1 or 0],
            shape (N, F, 6, nv).
        q: The configurations, shape (N, nq).
        joint_axes: World axis of the joint of each velocity column, shape (3, nv, N).
        joint_origins: World origin of that joint [m], shape (3, nv, N).
        frame_origins: ``positions`` as (3, F, N) [m].
    """

    positions: np.ndarray
    rotations: np.ndarray
    jacobians: np.ndarray
    q: np.ndarray = field(repr=False)
    joint_axes: np.ndarray | None = field(default=None, repr=False)
    joint_origins: np.ndarray | None = field(default=None, repr=False)
    frame_origins: np.ndarray | None = field(default=None, repr=False)


class TreeKinematics:
    """Vectorized frame placements, Jacobians and Jacobian variations of a Pinocchio tree model.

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
        self._plans: dict[tuple[bytes, bytes], tuple[np.ndarray, ...]] = {}
        joints = [_native_joint(model.joints[i]) for i in range(1, model.njoints)]
        self._vectorized = all(joint is not None for joint in joints)
        if not self._vectorized:
            return
        parents = [int(p) for p in model.parents]
        depth = [0] * model.njoints
        for i in range(1, model.njoints):
            depth[i] = depth[parents[i]] + 1
        # joints level by level (a joint's parent is on the level before): one batch of arrays per level.
        # For joint placement (R0, t0) and axis a, constants @ R_p holds, for each row r of the parent
        # rotation R_p, the rows r of [R_p R0, R_p R0 K, R_p R0 K^2, R_p R0 a, R_p t0] (K: a's cross matrix)
        self._levels = []
        for level in range(1, max(depth) + 1):
            members = [i for i in range(1, model.njoints) if depth[i] == level]
            constants = []
            for i in members:
                rotation, axis = model.jointPlacements[i].rotation, joints[i - 1][1]
                skew = _skew(axis)
                constants.append(np.column_stack([rotation, rotation @ skew, rotation @ skew @ skew,
                                                  rotation @ axis, model.jointPlacements[i].translation]).T)
            self._levels.append((np.array(members), np.array([parents[i] for i in members]),
                                 np.array(constants)[:, None], np.array([model.joints[i].idx_q for i in members])))
        # which configuration entries are revolute joints' angles (the others: prismatic joints' strokes)
        self._revolute_q = np.zeros((model.nq, 1))
        for i in range(1, model.njoints):
            self._revolute_q[model.joints[i].idx_q] = float(joints[i - 1][0])
        # velocity column c belongs to joint column_joint[c]; the body of a joint moves with its parent's
        self._column_joint = np.argsort([model.joints[i].idx_v for i in range(1, model.njoints)]) + 1
        column_of = {int(j): c for c, j in enumerate(self._column_joint)}
        column_of[0] = model.nv  # the universe, at rest
        revolute = [False] + [kind for kind, _ in joints]
        self._column_revolute = np.array(revolute, dtype=float)[self._column_joint]
        self._column_levels = [(np.array([column_of[int(j)] for j in members]),
                                np.array([column_of[int(p)] for p in level_parents]))
                               for members, level_parents, *_ in self._levels]
        # frames: their parent joints and transposed [R0 | t0] placements, (F, 1, 4, 3)
        parent_joints = [model.frames[f].parentJoint for f in self.frames]
        self._frame_joint = np.array(parent_joints, dtype=int)
        self._frame_column = np.array([column_of[j] for j in parent_joints], dtype=int)
        self._frame_constants = np.array([np.column_stack([model.frames[f].placement.rotation,
                                                           model.frames[f].placement.translation]).T
                                          for f in self.frames]).reshape(len(self.frames), 1, 4, 3)
        # the nonzero Jacobian columns, (frame slot, column) pairs, and their places in a flat (F, 6, nv)
        pairs = [(s, column_of[k]) for s, joint in enumerate(parent_joints) for k in model.supports[joint] if k]
        self._pair_frame, self._pair_column = np.array(pairs, dtype=int).reshape(-1, 2).T
        # the Jacobian entries to fill: (component, pair) and their places in a flat (F, 6, nv)
        wanted = np.ones((len(self.frames), 6), dtype=bool) if rows is None else np.asarray(rows, dtype=bool)
        component, pair = np.nonzero(wanted[self._pair_frame].T)
        place = (self._pair_frame[pair] * 6 + component) * model.nv + self._pair_column[pair]
        linear = component < 3
        self._fill = ((component[linear], pair[linear], place[linear]),
                      (component[~linear] - 3, pair[~linear], place[~linear]))

    @property
    def vectorized(self) -> bool:
        """True when every joint type is supported natively (no loop over configurations)."""
        return self._vectorized

    def evaluate(self, q: np.ndarray) -> FrameStates:
        """Placements and LWA Jacobians of the frames at configurations ``q`` of shape (N, nq)."""
        q = np.array(q, dtype=float)  # a copy: the states keep it
        if q.ndim != 2 or q.shape[1] != self.model.nq:
            raise ValueError(f"q must have shape (N, {self.model.nq}), got {q.shape}")
        if self._vectorized and len(q) > _FEW:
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

    def _row_plan(self, slots: np.ndarray, components: np.ndarray) -> tuple[np.ndarray, ...]:
        """Index arrays for the Jacobian rows (slots, components), cached per request.

        Returns:
            The pairs (frame, supporting column) that the rows need; for each nonzero output
            entry its component, its pair among those, and its place in (R * nv); the frame
            slots these pairs are on, and each pair's index among them.
        """
        key = (slots.tobytes(), components.tobytes())
        if key not in self._plans:
            pairs = np.flatnonzero(np.isin(self._pair_frame, slots))
            local = {int(p): i for i, p in enumerate(pairs)}
            source_component, source_pair, place = [], [], []
            for r, (slot, component) in enumerate(zip(slots, components)):
                for p in pairs[self._pair_frame[pairs] == slot]:
                    source_component.append(component)
                    source_pair.append(local[int(p)])
                    place.append(r * self.model.nv + self._pair_column[p])
            used, pair_slot = np.unique(self._pair_frame[pairs], return_inverse=True)
            self._plans[key] = (pairs, np.array(source_component, dtype=int), np.array(source_pair, dtype=int),
                                np.array(place, dtype=int), used, pair_slot)
        return self._plans[key]

    def _evaluate(self, q: np.ndarray) -> FrameStates:
        # arrays are (components..., N) here, so that numpy's inner loops run over the configurations
        n = q.shape[0]
        rotations = np.empty((self.model.njoints, 3, 3, n))  # row r of joint i's rotation: rotations[i, r]
        rotations[0] = np.eye(3)[:, :, None]
        origins, axes = np.zeros((self.model.njoints, 3, n)), np.zeros((self.model.njoints, 3, n))
        # Rodrigues: R0 exp(K angle) = R0 (I + sin K + (1 - cos) K^2); prismatic: a translation along a
        angles = q.T  # (nq, N)
        sines = np.sin(angles) * self._revolute_q
        versines = (1.0 - np.cos(angles)) * self._revolute_q
        strokes = angles - angles * self._revolute_q
        for members, level_parents, constants, idx_q in self._levels:
            moved = constants @ rotations[level_parents]  # (L, 3, 11, N)
            rotations[members] = (moved[:, :, 0:3] + sines[idx_q, None, None] * moved[:, :, 3:6]
                                  + versines[idx_q, None, None] * moved[:, :, 6:9])
            axes[members] = moved[:, :, 9]
            origins[members] = origins[level_parents] + moved[:, :, 10] + moved[:, :, 9] * strokes[idx_q, None]
        placed = self._frame_constants @ rotations[self._frame_joint]  # (F, 3, 4, N)
        frame_rotations = placed[:, :, :3]
        positions = (placed[:, :, 3] + origins[self._frame_joint]).transpose(1, 0, 2)  # (3, F, N)
        joint_axes = axes[self._column_joint].transpose(1, 0, 2)
        joint_origins = origins[self._column_joint].transpose(1, 0, 2)
        revolute_axes = joint_axes * self._column_revolute[:, None]
        axis = revolute_axes[:, self._pair_column]
        linear = (_cross(axis, positions[:, self._pair_frame] - joint_origins[:, self._pair_column])
                  + (joint_axes - revolute_axes)[:, self._pair_column])
        jacobians = np.zeros((len(self.frames) * 6 * self.model.nv, n))  # configurations last: fast row fills
        for rows, (component, pair, place) in zip((linear, axis), self._fill):
            jacobians[place] = rows[component, pair]
        jacobians = jacobians.T  # a view, (N, F * 6 * nv)
        return FrameStates(np.ascontiguousarray(positions.transpose(2, 1, 0)),
                           frame_rotations.transpose(3, 0, 1, 2),  # a view
                           jacobians.reshape(n, len(self.frames), 6, self.model.nv), q,
                           joint_axes, joint_origins, positions)

    def _variation(self, states: FrameStates, velocity: np.ndarray, slots: np.ndarray,
                   components: np.ndarray) -> np.ndarray:
        # arrays are (components..., D, N) here; the per-configuration ones have a D axis of size 1
        n, d = velocity.shape[:2]
        pairs, source_component, source_pair, place, used, pair_slot = self._row_plan(slots, components)
        axes, origins = states.joint_axes[:, :, None], states.joint_origins[:, :, None]
        revolute = self._column_revolute[:, None, None]
        revolute_axes = axes * revolute
        at_origin = axes - revolute_axes - _cross(revolute_axes, origins)
        # spatial velocities (angular; linear at the world origin) of the body of each column, then of the frames
        bodies = np.zeros((6, self.model.nv + 1, d, n))  # the last column: the universe, at rest
        np.multiply(np.concatenate([revolute_axes, at_origin]), velocity.transpose(2, 1, 0), out=bodies[:, :-1])
        for columns, parent_columns in self._column_levels:
            bodies[:, columns] += bodies[:, parent_columns]
        pair_frame, columns = self._pair_frame[pairs], self._pair_column[pairs]
        frames = bodies[:, self._frame_column[used]]
        bodies = bodies[:, :-1]
        # velocities of the frames' origins and of the joints' origins, each computed once
        frame_velocity = frames[3:] + _cross(frames[:3], states.frame_origins[:, used, None])
        origin_velocity = bodies[3:] + _cross(bodies[:3], origins)
        turning = _cross(bodies[:3], axes)  # d w_j / dt
        revolute_turning = turning * revolute
        pair_turning = revolute_turning[:, columns]
        linear = _cross(pair_turning, states.frame_origins[:, pair_frame, None] - origins[:, columns])
        linear += _cross(revolute_axes[:, columns], frame_velocity[:, pair_slot] - origin_velocity[:, columns])
        linear += (turning - revolute_turning)[:, columns]
        block = np.concatenate([linear, pair_turning])  # (6, pairs, D, N)
        flat = np.zeros((len(slots) * self.model.nv, d, n))  # configurations last: fast row fills
        flat[place] = block[source_component, source_pair]
        return flat.reshape(len(slots), self.model.nv, d, n).transpose(3, 2, 0, 1)  # a view, (N, D, R, nv)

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
