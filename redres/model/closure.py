"""Loop-closure constraints of a cut tree: residuals and Jacobians from frame placements.

Every row is expressed in the world frame, at the cut's frames (Pinocchio's
``LOCAL_WORLD_ALIGNED``): three translation rows p_child - p_parent [m], then the
rotation rows [rad] that the cut type keeps (none for a spherical cut, the two axes
perpendicular to the hinge for a revolute cut, all three for a fixed cut). Which of
these rows are independent is found by :mod:`redres.model.analysis` at load time.

The functions work on the frame arrays of :class:`redres.model.tree_kinematics.FrameStates`
for N configurations at once; a loop knows the slots of its two frames in those arrays.
"""

from __future__ import annotations

import copy

import numpy as np
import pinocchio as pin

from ..exceptions import FrameNotFound
from .description import LoopClosureSpec

ROTATION_ROWS = {"spherical": 0, "revolute": 2, "fixed": 3}


def _perpendicular_basis(axis: np.ndarray) -> np.ndarray:
    """Two unit vectors completing ``axis`` to a right-handed orthonormal basis, shape (3, 2)."""
    helper = np.eye(3)[np.argmin(np.abs(axis))]
    first = np.cross(axis, helper)
    first /= np.linalg.norm(first)
    return np.column_stack([first, np.cross(axis, first)])


def _log3(rotation: np.ndarray) -> np.ndarray:
    """Rotation vectors [rad] of rotation matrices (..., 3, 3); accurate away from pi."""
    vee = 0.5 * np.stack([rotation[..., 2, 1] - rotation[..., 1, 2], rotation[..., 0, 2] - rotation[..., 2, 0],
                          rotation[..., 1, 0] - rotation[..., 0, 1]], axis=-1)
    cosine = np.clip(0.5 * (np.trace(rotation, axis1=-2, axis2=-1) - 1.0), -1.0, 1.0)
    angle = np.arccos(cosine)
    sine = np.sin(angle)
    scale = np.where(sine > 1e-8, angle / np.where(sine > 1e-8, sine, 1.0), 1.0 + angle**2 / 6.0)
    return vee * scale[..., None]


def add_cut_frame(model: pin.Model, link: str, placement: pin.SE3, name: str, where: str) -> int:
    """Add an operational frame at ``placement`` on ``link``; return its id.

    Raises:
        FrameNotFound: If ``link`` is not a frame of the model, listing the links.
    """
    if not model.existFrame(link):
        links = sorted({f.name for f in model.frames if f.type == pin.FrameType.BODY})
        raise FrameNotFound(f"link or frame {link!r} does not exist; links are: {', '.join(links)}",
                            element=where)
    anchor = model.frames[model.getFrameId(link)]
    return model.addFrame(pin.Frame(name, anchor.parentJoint, model.getFrameId(link),
                                    anchor.placement * placement, pin.FrameType.OP_FRAME))


class LoopConstraint:
    """One loop cut, bound to a Pinocchio model.

    Args:
        spec: The declared cut.
        model: The tree model; two operational frames are added to it.
        slots: Indices of the (child, parent) frames in the frame arrays it is given.
    """

    def __init__(self, spec: LoopClosureSpec, model: pin.Model, slots: tuple[int, int]):
        self.name = spec.name
        self.type = spec.type
        self.parent_frame = add_cut_frame(
            model, spec.parent.link, pin.SE3(spec.parent.rotation, spec.parent.translation),
            f"{spec.name}::parent", spec.where)
        self.child_frame = add_cut_frame(
            model, spec.child.link, pin.SE3(spec.child.rotation, spec.child.translation),
            f"{spec.name}::child", spec.where)
        self.child_slot, self.parent_slot = slots
        self.parent_axis = spec.parent.axis
        self.child_axis = spec.child.axis
        self._perpendicular = _perpendicular_basis(spec.parent.axis)
        self.size = 3 + ROTATION_ROWS[spec.type]
        self.kept = np.arange(self.size)

    def keeping(self, rows: np.ndarray) -> LoopConstraint:
        """The same cut evaluating only the local ``rows`` (the independent ones) unless asked for all."""
        kept = copy.copy(self)
        kept.kept = np.asarray(rows, dtype=int)
        return kept

    def _rows(self, full: bool) -> tuple[np.ndarray, bool]:
        rows = np.arange(self.size) if full else self.kept
        return rows, bool(np.any(rows >= 3))

    def kept_row_kinds(self) -> tuple[np.ndarray, np.ndarray]:
        """How the compiled kernels build each kept row: its kind (0 a translation row, 1 a revolute
        cut's rotation row (R_p d) . ((R_p a_p) x (R_c a_c)), 2 row k - 3 of a fixed cut's
        R_p log3(R_p^T R_c)) and the vectors (d, a_p, a_c) in their frames, shapes (rows,), (rows, 3, 3)."""
        kinds = np.where(self.kept < 3, 0, 1 if self.type == "revolute" else 2)
        vectors = np.zeros((len(self.kept), 3, 3))
        for r, row in enumerate(self.kept):
            if kinds[r] == 1:
                vectors[r] = [self._perpendicular[:, row - 3], self.parent_axis, self.child_axis]
        return kinds.astype(np.int64), vectors

    def _projection(self, rotations: np.ndarray) -> np.ndarray:
        """World directions of the rotation rows, shape (N, 3, rotation rows)."""
        parent = rotations[:, self.parent_slot]
        if self.type == "revolute":
            return parent @ self._perpendicular
        return np.broadcast_to(np.eye(3), parent.shape)

    def residual(self, positions: np.ndarray, rotations: np.ndarray, full: bool = False) -> np.ndarray:
        """Closure error of the kept rows (all if ``full``), shape (N, rows); [m] then [rad], zero when closed.

        Args:
            positions, rotations: Frame positions (N, F, 3) and rotations (N, F, 3, 3).
        """
        rows, rotational = self._rows(full)
        translation = positions[:, self.child_slot] - positions[:, self.parent_slot]
        if not rotational:
            return translation[:, rows]
        parent, child = rotations[:, self.parent_slot], rotations[:, self.child_slot]
        if self.type == "revolute":
            normal = np.cross(parent @ self.parent_axis, child @ self.child_axis)
            rotation = np.einsum("nij,ni->nj", self._projection(rotations), normal)
        else:
            rotation = np.einsum("nij,nj->ni", parent, _log3(np.swapaxes(parent, -1, -2) @ child))
        return np.concatenate([translation, rotation], axis=1)[:, rows]

    def jacobian(self, rotations: np.ndarray, jacobians: np.ndarray, full: bool = False) -> np.ndarray:
        """Jacobian of :meth:`residual` (exact when closed), shape (N, rows, nv).

        Args:
            rotations, jacobians: Frame rotations (N, F, 3, 3) and LWA Jacobians (N, F, 6, nv).
        """
        rows, rotational = self._rows(full)
        difference = jacobians[:, self.child_slot] - jacobians[:, self.parent_slot]
        if not rotational:
            return difference[:, rows]
        rotation = np.swapaxes(self._projection(rotations), -1, -2) @ difference[:, 3:]
        return np.concatenate([difference[:, :3], rotation], axis=1)[:, rows]

    def jacobian_variation(self, rotations: np.ndarray, jacobians: np.ndarray, variations: np.ndarray,
                           velocity: np.ndarray) -> np.ndarray:
        """Derivative of the kept rows of :meth:`jacobian` along tangents, shape (N, D, rows, nv).

        Args:
            rotations, jacobians: As for :meth:`jacobian`.
            variations: Frame Jacobians' variations along ``velocity``, shape (N, D, F, 6, nv).
            velocity: D joint velocities per configuration, shape (N, D, nv).
        """
        rows, rotational = self._rows(False)
        variation = variations[:, :, self.child_slot] - variations[:, :, self.parent_slot]
        if not rotational:
            return variation[:, :, rows]
        projection = self._projection(rotations)[:, None]
        rotation = np.swapaxes(projection, -1, -2) @ variation[:, :, 3:]
        if self.type == "revolute":  # the projection turns with the parent frame
            difference = (jacobians[:, self.child_slot] - jacobians[:, self.parent_slot])[:, None, 3:]
            omega = np.einsum("nij,ndj->ndi", jacobians[:, self.parent_slot, 3:], velocity)
            turned = np.cross(omega[:, :, None, :], np.swapaxes(projection, -1, -2))
            rotation = rotation + turned @ difference
        return np.concatenate([variation[:, :, :3], rotation], axis=2)[:, :, rows]
