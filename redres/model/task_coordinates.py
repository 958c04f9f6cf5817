r"""Task coordinates: the numbers that say where the end-effector frame is.

A task names a frame (the end-effector) and coordinates among ``x y z rx ry rz``, all
measured relative to a *reference frame* F fixed to the world (default: the world):

* ``x``, ``y``, ``z``: the components, in F's axes, of the frame's origin relative to F's
  origin, :math:`R_F^T (p - p_F)` [m];
* ``rz`` alone (with any position components): the planar angle
  :math:`\alpha = \mathrm{atan2}(R_{rel,10}, R_{rel,00})` of :math:`R_{rel} = R_F^T R` [rad],
  the angle about F's z axis of a mechanism moving in F's x-y plane (any plane: name a frame
  in it); it is continuous through :math:`\pm\pi` (errors are wrapped);
* any other set with ``rx``, ``ry`` or ``rz`` (``rx ry rz`` for a spatial pose): those
  components of the rotation vector :math:`\theta = \log_3(R_F^T R)` [rad], the axis-angle
  of the frame's orientation relative to F (Pinocchio's ``log3``). It is defined for
  rotations of less than :math:`\pi` from F; for a rotation about F's z axis it equals
  (0, 0, alpha), the planar angle.

Their Jacobians come from the frame's LOCAL_WORLD_ALIGNED Jacobian :math:`[J_v; J_\omega]`
(world axes): :math:`R_F^T J_v` for positions; for the planar angle, with
:math:`c = R_{rel} e_x = (b, a, c_2)`, :math:`\dot\alpha = \omega_{F,z} - c_2 (b\,\omega_{F,x} +
a\,\omega_{F,y})/(a^2 + b^2)`, :math:`\omega_F = R_F^T J_\omega \dot q` (exactly
:math:`\omega_{F,z}` for a planar motion); for the rotation vector
:math:`\dot\theta = J_{\log}(\theta)\, R^T J_\omega \dot q` with :math:`J_{\log}` the inverse
of SO(3)'s right Jacobian (Pinocchio's ``Jlog3``):
:math:`J_{\log} = I + \tfrac12[\theta]_\times + c(\phi)[\theta]_\times^2`,
:math:`c(\phi) = 1/\phi^2 - (1 + \cos\phi)/(2\phi\sin\phi)`, :math:`\phi = |\theta|`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

POSITION_COORDINATES = ("x", "y", "z")
ANGULAR_COORDINATES = ("rx", "ry", "rz")
COORDINATES = POSITION_COORDINATES + ANGULAR_COORDINATES
"""Every task coordinate name: positions [m] and orientation [rad]."""

_SERIES = 0.05  # [rad] below this rotation angle, c(phi) and c'(phi)/phi by their Taylor series


def skew(vectors: np.ndarray) -> np.ndarray:
    """Cross-product matrices [v]x of vectors (..., 3), shape (..., 3, 3)."""
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    zero = np.zeros_like(x)
    return np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], -2)


def log3(rotations: np.ndarray) -> np.ndarray:
    """Rotation vectors theta (..., 3) [rad] of rotation matrices (..., 3, 3), |theta| < pi.

    Near pi (cos phi < -0.9) the axis is taken from the symmetric part, whose largest diagonal
    entry is well conditioned; elsewhere from the skew part.
    """
    r = np.asarray(rotations, dtype=float)
    cosine = np.clip((np.trace(r, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cosine)
    vee = 0.5 * np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]], -1)
    sine = np.sin(angle)
    small = angle < 1e-6
    factor = np.where(small, 1.0 + angle**2 / 6.0, angle / np.where(small, 1.0, sine))
    theta = factor[..., None] * vee
    near_pi = cosine < -0.9
    if np.any(near_pi):  # R + R^T = 2 cos I + 2 (1 - cos) n n^T
        s = r[near_pi]
        outer = (0.5 * (s + np.swapaxes(s, -1, -2)) - cosine[near_pi][:, None, None] * np.eye(3)) \
            / (1.0 - cosine[near_pi])[:, None, None]
        column = np.argmax(np.diagonal(outer, axis1=-2, axis2=-1), axis=-1)
        axis = outer[np.arange(len(s)), :, column]
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        axis *= np.where(np.sum(axis * vee[near_pi], -1) < 0, -1.0, 1.0)[:, None]  # sin phi n = vee
        theta[near_pi] = angle[near_pi][:, None] * axis
    return theta


def exp3(vectors: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3) [rad] (Rodrigues' formula)."""
    theta = np.asarray(vectors, dtype=float)
    angle = np.linalg.norm(theta, axis=-1)[..., None, None]
    small = angle < 1e-4
    safe = np.where(small, 1.0, angle)
    first = np.where(small, 1.0 - angle**2 / 6.0, np.sin(safe) / safe)                  # sin(phi)/phi
    second = np.where(small, 0.5 - angle**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)     # (1 - cos(phi))/phi^2
    cross = skew(theta)
    return np.eye(3) + first * cross + second * cross @ cross


def _c_and_derivative(angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """c(phi) = 1/phi^2 - (1 + cos phi)/(2 phi sin phi) and c'(phi)/phi, for phi in [0, pi)."""
    small = angle < _SERIES
    phi = np.where(small, 1.0, angle)
    cot = 1.0 / np.tan(phi / 2.0)
    c = 1.0 / phi**2 - cot / (2.0 * phi)
    dc = (-2.0 / phi**3 + cot / (2.0 * phi**2) + 1.0 / (4.0 * phi * np.sin(phi / 2.0)**2)) / phi
    a2 = angle**2
    c = np.where(small, 1.0 / 12.0 + a2 / 720.0 + a2**2 / 30240.0 + a2**3 / 1209600.0, c)
    dc = np.where(small, 1.0 / 360.0 + a2 / 7560.0 + a2**2 / 201600.0, dc)
    return c, dc


def jlog3(theta: np.ndarray) -> np.ndarray:
    """J_log(theta) (..., 3, 3): d theta / dt = J_log omega_local, omega in the rotated frame."""
    k = skew(theta)
    c = _c_and_derivative(np.linalg.norm(theta, axis=-1))[0]
    return np.eye(3) + 0.5 * k + c[..., None, None] * (k @ k)


def jlog3_variation(theta: np.ndarray, change: np.ndarray) -> np.ndarray:
    """The derivative of J_log at theta (N, 3) along changes of theta (N, D, 3), shape (N, D, 3, 3)."""
    c, dc = _c_and_derivative(np.linalg.norm(theta, axis=-1))
    k, dk = skew(theta)[:, None], skew(change)
    along = np.einsum("ni,ndi->nd", theta, change)  # phi dphi
    return (0.5 * dk + (dc[:, None] * along)[..., None, None] * (k @ k)
            + c[:, None, None, None] * (dk @ k + k @ dk))


@dataclass(frozen=True)
class TaskCoordinates:
    """The coordinates of a task frame relative to a reference frame fixed to the world.

    Attributes:
        names: Coordinate names (among :data:`COORDINATES`), in task order.
        reference: Name of the reference frame (None: the world).
        origin: Its origin in the world [m], shape (3,).
        axes: Its orientation in the world, shape (3, 3).
        characteristic_length: Length [m] by which the angular rows of J are multiplied where
            lengths and angles are weighed together (H1's isotropy); 1 m by default.
        planar_motion: Whether the task frame was found to turn about F's z axis only (at the
            load-time samples): then a planar angle's Jacobian row is the angular velocity's z row.
    """

    names: tuple[str, ...]
    reference: str | None = None
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    axes: np.ndarray = field(default_factory=lambda: np.eye(3))
    characteristic_length: float = 1.0
    planar_motion: bool = False

    @property
    def angular(self) -> np.ndarray:
        """Which coordinates are angles, shape (m,)."""
        return np.array([n in ANGULAR_COORDINATES for n in self.names])

    @property
    def planar(self) -> bool:
        """Whether the only angle is ``rz`` as a planar angle (or there is no angle)."""
        return [n for n in self.names if n in ANGULAR_COORDINATES] in ([], ["rz"])

    @property
    def world_rows(self) -> np.ndarray | None:
        """Rows (0-5) of the LWA frame Jacobian that the coordinates are: when F has the world's axes
        and they are position components, and a planar angle of a frame that turns about z only
        (:attr:`planar_motion`); None otherwise."""
        if not self.planar or not np.array_equal(self.axes, np.eye(3)) or ("rz" in self.names
                                                                           and not self.planar_motion):
            return None
        return np.array([COORDINATES.index(n) for n in self.names])

    @property
    def origin_components(self) -> np.ndarray:
        """F's origin [m] in each position coordinate's world axis (0 for angles), shape (m,)."""
        return np.array([self.origin[COORDINATES.index(n)] if n in POSITION_COORDINATES else 0.0
                         for n in self.names])

    def turns_about_z_only(self, rotations: np.ndarray) -> bool:
        """Whether task frames at ``rotations`` (N, 3, 3) have F's z axis as their own (to 1e-12)."""
        relative = self._in_reference(rotations)
        return bool(np.abs(relative[:, 2, :2]).max(initial=0.0) < 1e-12)

    def unrepresentable(self, poses: np.ndarray) -> tuple[int, str] | None:
        """The index of the first of ``poses`` (N, m) that is no orientation (a rotation vector of pi or
        more [rad]) and why; None if every pose is one."""
        index = self._rows(ANGULAR_COORDINATES)[0]
        if self.planar or not len(index):
            return None
        norms = np.linalg.norm(np.asarray(poses, dtype=float).reshape(-1, len(self.names))[:, index], axis=-1)
        if not np.any(norms >= np.pi):
            return None
        first = int(np.argmax(norms >= np.pi))
        return first, (f"the rotation vector ({' '.join(self.names[i] for i in index)}) has norm "
                       f"{norms[first]:.6g} rad; it must be below pi (a turn of less than 180 deg from the "
                       f"reference frame {self.reference or 'world'})")

    def check_poses(self, poses: np.ndarray) -> None:
        """Raise ValueError for a rotation vector of pi or more [rad] among ``poses`` (..., m)."""
        found = self.unrepresentable(poses)
        if found:
            raise ValueError(f"pose {found[0]}: {found[1]}")

    @property
    def weights(self) -> np.ndarray:
        """Per coordinate: 1 for lengths, the characteristic length [m] for angles, shape (m,)."""
        return np.where(self.angular, self.characteristic_length, 1.0)

    @cached_property
    def _aligned(self) -> bool:
        """Whether F has the world's axes (then nothing needs turning into F's axes)."""
        return bool(np.array_equal(self.axes, np.eye(3)))

    def _in_reference(self, world: np.ndarray) -> np.ndarray:
        """World-axes vectors or matrices (..., 3, k) in F's axes: R_F^T world."""
        return world if self._aligned else np.matmul(self.axes.T, world)

    def _rows(self, kinds: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(task indices, component indices 0-2) of the coordinates among ``kinds``."""
        pairs = [(i, kinds.index(n)) for i, n in enumerate(self.names) if n in kinds]
        return np.array([p[0] for p in pairs], dtype=int), np.array([p[1] for p in pairs], dtype=int)

    def terms(self, positions: np.ndarray, rotations: np.ndarray,
              jacobians: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Coordinates (N, m) [m, rad] and their Jacobian (N, m, nv) of task frames placed at
        ``positions`` (N, 3), ``rotations`` (N, 3, 3) with LWA Jacobians (N, 6, nv)."""
        count, nv = len(positions), jacobians.shape[-1]
        values, matrix = np.empty((count, len(self.names))), np.empty((count, len(self.names), nv))
        index, component = self._rows(POSITION_COORDINATES)
        values[:, index] = ((positions - self.origin) @ self.axes)[:, component]
        matrix[:, index] = self._in_reference(jacobians[:, :3])[:, component]
        index, component = self._rows(ANGULAR_COORDINATES)
        if not len(index):
            return values, matrix
        relative = self._in_reference(rotations)  # R_F^T R
        angular = self._in_reference(jacobians[:, 3:])  # R_F^T J_w
        if self.planar:
            b, a, c2 = relative[:, 0, 0], relative[:, 1, 0], relative[:, 2, 0]
            values[:, index] = np.arctan2(a, b)[:, None]
            scale = c2 / (a * a + b * b)
            matrix[:, index] = (angular[:, 2] - scale[:, None] * (b[:, None] * angular[:, 0]
                                                                  + a[:, None] * angular[:, 1]))[:, None]
            return values, matrix
        theta = log3(relative)
        local = np.swapaxes(relative, 1, 2) @ angular  # R^T J_w = R_rel^T R_F^T J_w
        values[:, index] = theta[:, component]
        matrix[:, index] = (jlog3(theta) @ local)[:, component]
        return values, matrix

    def error(self, values: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Coordinates minus targets (N, m); the planar angle's wrapped to [-pi, pi)."""
        error = values - targets
        if self.planar:
            error[:, self.angular] = (error[:, self.angular] + np.pi) % (2 * np.pi) - np.pi
        return error

    def jacobian_variation(self, rotations: np.ndarray, jacobians: np.ndarray, variations: np.ndarray,
                           velocity: np.ndarray) -> np.ndarray:
        """Derivatives of the Jacobian of :meth:`terms` along velocities (N, D, nv), shape (N, D, m, nv).

        Args:
            rotations: Task frame orientations (N, 3, 3); jacobians: its LWA Jacobians (N, 6, nv).
            variations: Derivatives of those Jacobians along ``velocity``, (N, D, 6, nv).
        """
        count, directions, nv = velocity.shape
        if not variations.any() and not np.einsum("nrv,ndv->ndr", jacobians, velocity).any():
            # the frame stays still along every velocity (a redundant joint of another leg): no variation
            return np.zeros((count, directions, len(self.names), nv))
        result = np.empty((count, directions, len(self.names), nv))
        index, component = self._rows(POSITION_COORDINATES)
        result[:, :, index] = self._in_reference(variations[:, :, :3])[:, :, component]
        index, component = self._rows(ANGULAR_COORDINATES)
        if not len(index):
            return result
        relative = self._in_reference(rotations)
        angular = self._in_reference(jacobians[:, 3:])  # R_F^T J_w
        d_angular = self._in_reference(variations[:, :, 3:])
        omega = (angular[:, None] @ velocity[..., None])[..., 0]  # omega_F along each velocity, (N, D, 3)
        if self.planar:
            column = relative[:, :, 0]  # c = (b, a, c2)
            b, a, c2 = column[:, 0, None], column[:, 1, None], column[:, 2, None]
            dc = np.cross(omega, column[:, None])  # dc/dt = omega_F x c
            db, da, dc2 = dc[..., 0], dc[..., 1], dc[..., 2]
            s = a * a + b * b
            scale, d_scale = c2 / s, dc2 / s - c2 * 2.0 * (a * da + b * db) / s**2
            row = (d_angular[:, :, 2] - scale[..., None] * (b[..., None] * d_angular[:, :, 0]
                                                            + a[..., None] * d_angular[:, :, 1])
                   - d_scale[..., None] * (b[..., None] * angular[:, None, 0] + a[..., None] * angular[:, None, 1])
                   - scale[..., None] * (db[..., None] * angular[:, None, 0] + da[..., None] * angular[:, None, 1]))
            result[:, :, index] = row[:, :, None]
            return result
        theta = log3(relative)
        turned = np.swapaxes(relative, 1, 2)[:, None]  # R_rel^T
        local = turned[:, 0] @ angular  # R^T J_w
        omega_local = (local[:, None] @ velocity[..., None])[..., 0]
        # d(R^T J_w) = -[omega_local]x R^T J_w + R^T dJ_w (world-axes variations rotated in)
        d_local = -skew(omega_local) @ local[:, None] + turned @ d_angular
        j_log = jlog3(theta)
        d_theta = (j_log[:, None] @ omega_local[..., None])[..., 0]
        full = jlog3_variation(theta, d_theta) @ local[:, None] + j_log[:, None] @ d_local
        result[:, :, index] = full[:, :, component]
        return result
