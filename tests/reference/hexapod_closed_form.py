# SPDX-License-Identifier: BSD-3-Clause
r"""Closed-form kinematics of the bundled hexapod (6-UPS and 6-PUPS), derived here.

An independent reference for the tests: pure NumPy, no redres or Pinocchio import,
vectorised over leading ``...`` axes. The figures repeat those of
``redres/robots/hexapod/hexapod.urdf.xacro`` on purpose (a typo in either shows).

Geometry, with :math:`u(\phi) = (\cos\phi, \sin\phi, 0)`, legs :math:`i = 1..6`,
pair :math:`k = \lfloor (i-1)/2 \rfloor`, :math:`s = -1` for odd and :math:`+1` for even i:

* base angle :math:`b_i = 2\pi k/3 + s\beta`, platform angle
  :math:`p_i = 2\pi k/3 + s(\pi/3 - \alpha)`;
* U-joint centre :math:`B_i = r_b u(b_i) + \zeta_i t_i`, :math:`t_i = u(b_i + \pi/2)`
  (the carriage rail, tangent to the base circle; :math:`\zeta = 0` in the 6-UPS);
* S-joint centre :math:`P_i = X + R\,r_p u(p_i)`;
* leg length :math:`l_i = \|P_i - B_i\|` (inverse kinematics: one line, no branch,
  since :math:`l_i > 0`).

Task coordinates (docs/spatial.md): the position of the platform frame and the
rotation vector :math:`\theta` of its orientation, both relative to the reference
frame ``platform_home`` at :math:`(0, 0, h_0)` with the world's axes:
:math:`X = (0, 0, h_0) + (x, y, z)`, :math:`R = \exp(\theta)` (Rodrigues).

*Velocities.* :math:`\dot l_i = n_i\cdot(\dot X + \omega\times R p_i) - (n_i\cdot t_i)\dot\zeta_i`
with :math:`n_i` the unit leg direction and :math:`\omega` the platform's angular velocity
(world axes), i.e. :math:`A\,[\dot X; \omega] = B\,\dot\Theta` with row i of A the
Plücker coordinates :math:`(n_i, R p_i \times n_i)` of leg i's line and
:math:`B = [I_6, \mathrm{diag}(n_i\cdot t_i)]` (actuators :math:`l_1..l_6, \zeta_1..\zeta_6`).
:math:`\det A = 0` is the type-II singularity (Fichter 1986: the symmetric design is
singular at a rotation of :math:`\pm 90°` about the vertical axis, at any height).

*U-joint angles.* The U frame of leg i is :math:`R_{U,i} = R_z(\psi_i) R_x(\tau_i)`, with
:math:`R_{U,i} e_z` the home leg direction; the joints turn it by :math:`R_x(u_1) R_y(u_2)`,
whose z axis is :math:`(\sin u_2, -\sin u_1\cos u_2, \cos u_1\cos u_2)`. So with
:math:`d = R_{U,i}^T n_i`: :math:`u_2 = \arcsin d_x`, :math:`u_1 = \mathrm{atan2}(-d_y, d_z)`.
"""

from __future__ import annotations

import numpy as np

R_B = 0.25          # base joint circle radius [m]
R_P = 0.15          # platform joint circle radius [m]
BETA = np.radians(10.0)   # base pair half-angle [rad]
ALPHA = np.radians(10.0)  # platform pair half-angle [rad]
H0 = 0.40           # home height [m]
L_LIMITS = (0.38, 0.62)   # leg length limits [m]
U_MAX = np.radians(50.0)  # U-joint angle limit [rad]
ZETA_MAX = 0.10     # carriage half-stroke [m]

_PAIR = np.arange(6) // 2
_SIDE = np.where(np.arange(6) % 2 == 0, -1.0, 1.0)
BASE_ANGLES = 2 * np.pi * _PAIR / 3 + _SIDE * BETA
PLATFORM_ANGLES = 2 * np.pi * _PAIR / 3 + _SIDE * (np.pi / 3 - ALPHA)


def _u(angle: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(angle), np.sin(angle), np.zeros_like(angle)], axis=-1)


BASE_POINTS = R_B * _u(BASE_ANGLES)            # B_i at zeta = 0, (6, 3)
RAILS = _u(BASE_ANGLES + np.pi / 2)            # t_i, (6, 3)
PLATFORM_POINTS = R_P * _u(PLATFORM_ANGLES)    # p_i in the platform frame, (6, 3)


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices of vectors (..., 3), shape (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    zero = np.zeros(v.shape[:-1])
    return np.stack([np.stack([zero, -v[..., 2], v[..., 1]], -1),
                     np.stack([v[..., 2], zero, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], zero], -1)], -2)


def rotation(theta: np.ndarray) -> np.ndarray:
    """Rodrigues: the rotation exp(theta) of rotation vectors (..., 3) [rad], shape (..., 3, 3)."""
    theta = np.asarray(theta, dtype=float)
    angle = np.linalg.norm(theta, axis=-1)[..., None, None]
    k = skew(theta)
    small = angle < 1e-8
    safe = np.where(small, 1.0, angle)
    a = np.where(small, 1.0 - angle**2 / 6, np.sin(safe) / safe)
    b = np.where(small, 0.5 - angle**2 / 24, (1 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * k + b * (k @ k)


def platform(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Platform origin X (..., 3) [m] and rotation R (..., 3, 3) of task coordinates
    (..., 6) = (x, y, z, rx, ry, rz) relative to the home frame [m, rad]."""
    pose = np.asarray(pose, dtype=float)
    return pose[..., :3] + np.array([0.0, 0.0, H0]), rotation(pose[..., 3:])


def joints(pose: np.ndarray, zeta: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """U centres B, S centres P (..., 6, 3) [m], leg directions n (..., 6, 3) and lengths l (..., 6) [m]."""
    x, r = platform(pose)
    zeta = np.zeros(np.shape(pose)[:-1] + (6,)) if zeta is None else np.asarray(zeta, dtype=float)
    base = BASE_POINTS + zeta[..., None] * RAILS
    arms = np.einsum("...ij,kj->...ki", r, PLATFORM_POINTS)   # R p_i
    tips = x[..., None, :] + arms
    legs = tips - base
    lengths = np.linalg.norm(legs, axis=-1)
    return {"B": base, "P": tips, "arms": arms, "n": legs / lengths[..., None], "l": lengths}


def leg_lengths(pose: np.ndarray, zeta: np.ndarray | None = None) -> np.ndarray:
    """Inverse kinematics: the six leg lengths (..., 6) [m]."""
    return joints(pose, zeta)["l"]


def singularity_matrices(pose: np.ndarray, zeta: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A (..., 6, 6) (rows: Plücker coordinates of the legs) and B (..., 6, 12), with
    A [Xdot; omega] = B [ldot; zetadot] (omega: world axes)."""
    j = joints(pose, zeta)
    a = np.concatenate([j["n"], np.cross(j["arms"], j["n"])], axis=-1)
    b = np.zeros(a.shape[:-1] + (12,))
    b[..., :, :6] = np.eye(6)
    along = np.einsum("...ij,ij->...i", j["n"], RAILS)
    b[..., np.arange(6), 6 + np.arange(6)] = along
    return a, b


def u_frames() -> np.ndarray:
    """The U frames R_z(psi_i) R_x(tau_i) of the six legs, shape (6, 3, 3): z along the home leg."""
    home = joints(np.zeros(6))["n"]
    tilt = np.arccos(home[:, 2])
    psi = np.arctan2(home[:, 0], -home[:, 1])
    c, s, ct, st = np.cos(psi), np.sin(psi), np.cos(tilt), np.sin(tilt)
    zero, one = np.zeros(6), np.ones(6)
    rz = np.stack([np.stack([c, -s, zero], -1), np.stack([s, c, zero], -1), np.stack([zero, zero, one], -1)], -2)
    rx = np.stack([np.stack([one, zero, zero], -1), np.stack([zero, ct, -st], -1), np.stack([zero, st, ct], -1)], -2)
    return rz @ rx


def u_angles(pose: np.ndarray, zeta: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """U-joint angles (u1, u2), each (..., 6) [rad]."""
    local = np.einsum("kji,...kj->...ki", u_frames(), joints(pose, zeta)["n"])  # R_U^T n
    return np.arctan2(-local[..., 1], local[..., 2]), np.arcsin(local[..., 0])
