# SPDX-License-Identifier: BSD-3-Clause
r"""Closed-form kinematics of the test Delta (``tests/data/delta/``), derived here.

An independent reference for the tests: pure NumPy, no redres or Pinocchio import,
vectorised over leading ``...`` axes. The figures repeat those of
``tests/data/delta/delta.urdf.xacro`` on purpose (a typo in either shows).

Geometry (world z up), legs :math:`i = 1, 2, 3` at :math:`\phi_i = 2\pi(i-1)/3`,
:math:`u_i = (\cos\phi_i, \sin\phi_i, 0)`, :math:`\hat z = (0, 0, 1)`:

* motor axis (tangential) through :math:`A_i = (R_b + \zeta_i) u_i` (:math:`\zeta_1` the
  carriage of the PRUU+2RUU, :math:`\zeta_2 = \zeta_3 = 0`);
* elbow :math:`E_i = A_i + L_a(\cos\theta_i\,u_i - \sin\theta_i\,\hat z)`;
* platform joint :math:`P_i = X + r_p u_i`, :math:`X` the platform centre (the task);
* the rod: :math:`\|P_i - E_i\| = L_b`.

*Inverse kinematics.* In leg i's frame (x along :math:`u_i`, y tangential, z up) let
:math:`p = P_i - A_i`. The rod's condition reads
:math:`p_x\cos\theta - p_z\sin\theta = K`, :math:`K = (\|p\|^2 + L_a^2 - L_b^2)/(2L_a)`,
so with :math:`\rho = \sqrt{p_x^2 + p_z^2}`, :math:`\delta = \mathrm{atan2}(p_z, p_x)`:
:math:`\theta = -\delta + s\arccos(K/\rho)`, the elbow outside for :math:`s = -1` (the
working mode of the descriptions' home), inside for :math:`s = +1`.

*Passive joints* (the R-U-U legs of ``delta.urdf.xacro``): the rod's direction
:math:`d = (p - E)/L_b` in the leg's frame is :math:`R_y(\alpha) R_z(e_w) e_x =
(\cos e_w\cos\alpha, \sin e_w, -\cos e_w\sin\alpha)`, so :math:`e_w = \arcsin d_y`,
:math:`\alpha = \mathrm{atan2}(-d_z, d_x)`, :math:`e_u = \alpha - \theta`, and the
platform's joints undo the turn: :math:`p_w = -e_w`, :math:`p_u = -\alpha`.

*Velocities.* With :math:`n_i = P_i - E_i`: :math:`n_i\cdot\dot X = n_i\cdot\dot E_i`,
i.e. :math:`A\dot X = B\dot\Theta`, row i of A :math:`n_i^T`,
:math:`B_{i,\theta_i} = n_i\cdot\partial E_i/\partial\theta_i =
L_a\,n_i\cdot(-\sin\theta_i\,u_i - \cos\theta_i\,\hat z)`,
:math:`B_{1,\zeta_1} = n_1\cdot u_1`; :math:`J = A^{-1}B`, actuators
:math:`(\theta_1, \theta_2, \theta_3[, \zeta_1])`.
"""

from __future__ import annotations

import numpy as np

R_B = 0.20      # motor axes from the centre [m]
R_P = 0.05      # platform joints from its centre [m]
L_A = 0.20      # arm [m]
L_B = 0.45      # rod [m]
Z0 = 0.40       # platform centre below the base at home [m]
PHI = 2 * np.pi * np.arange(3) / 3
U = np.stack([np.cos(PHI), np.sin(PHI), np.zeros(3)], axis=-1)  # (3 legs, 3)
Z = np.array([0.0, 0.0, 1.0])


def _leg_frame(pose: np.ndarray, zeta1: np.ndarray) -> np.ndarray:
    """p = P_i - A_i in leg i's frame (x radial, y tangential, z up), shape (..., 3 legs, 3)."""
    pose = np.asarray(pose, dtype=float)
    radial = np.einsum("...j,ij->...i", pose, U) + R_P - R_B
    radial = radial - np.stack([np.asarray(zeta1, dtype=float), np.zeros_like(zeta1), np.zeros_like(zeta1)], -1)
    tangential = np.einsum("...j,ij->...i", pose, np.stack([-U[:, 1], U[:, 0], np.zeros(3)], axis=-1))
    return np.stack([radial, tangential, np.broadcast_to(pose[..., 2:3], radial.shape)], axis=-1)


def inverse_kinematics(pose: np.ndarray, zeta1: np.ndarray | float = 0.0, elbow: np.ndarray | int = -1) -> dict:
    """Every joint of the R-U-U Delta for platform centres ``pose`` (..., 3) [m] and carriage ``zeta1`` [m].

    Args:
        elbow: Per leg (broadcast over (..., 3)) -1 for the elbow outside (home), +1 inside.

    Returns:
        Arrays (..., 3 legs) [rad]: ``theta``, ``e_u``, ``e_w``, ``p_w``, ``p_u``; NaN out of reach.
    """
    zeta1 = np.asarray(zeta1, dtype=float)
    p = _leg_frame(pose, zeta1)
    k = (np.sum(p**2, axis=-1) + L_A**2 - L_B**2) / (2 * L_A)
    rho = np.hypot(p[..., 0], p[..., 2])
    with np.errstate(invalid="ignore"):
        theta = -np.arctan2(p[..., 2], p[..., 0]) + elbow * np.arccos(k / rho)
    d = (p - L_A * np.stack([np.cos(theta), np.zeros_like(theta), -np.sin(theta)], axis=-1)) / L_B
    alpha = np.arctan2(-d[..., 2], d[..., 0])
    e_w = np.arcsin(np.clip(d[..., 1], -1, 1))
    return {"theta": theta, "e_u": alpha - theta, "e_w": e_w, "p_w": -e_w, "p_u": -alpha}


def jacobian(pose: np.ndarray, theta: np.ndarray, zeta1: np.ndarray | float = 0.0,
             redundant: bool = False) -> np.ndarray:
    """J = dX/dTheta at platform centres ``pose`` (..., 3) and motor angles ``theta`` (..., 3), shape
    (..., 3, 3), or (..., 3, 4) with the carriage's column if ``redundant``."""
    pose, theta = np.asarray(pose, dtype=float), np.asarray(theta, dtype=float)
    zeta = np.stack([np.asarray(zeta1, dtype=float) + 0 * theta[..., 0]] + [0 * theta[..., 0]] * 2, axis=-1)
    elbow = ((R_B + zeta)[..., None] * U + L_A * (np.cos(theta)[..., None] * U
                                                  - np.sin(theta)[..., None] * Z))
    n = pose[..., None, :] + R_P * U - elbow
    a = n
    turn = L_A * (-np.sin(theta)[..., None] * U - np.cos(theta)[..., None] * Z)
    b = np.zeros(pose.shape[:-1] + (3, 4 if redundant else 3))
    for i in range(3):
        b[..., i, i] = np.einsum("...j,...j->...", n[..., i, :], turn[..., i, :])
    if redundant:
        b[..., 0, 3] = n[..., 0, :] @ U[0]
    return np.linalg.solve(a, b)
