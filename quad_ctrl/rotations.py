"""Shared rotation math: quaternions (w, x, y, z), ZYX Euler angles, the paper's Y and SO(3) errors.

Conventions (used everywhere in quad_ctrl):

* ``quat_wxyz`` is MuJoCo's scalar-first unit quaternion; it rotates body coordinates into world
  coordinates (``R_world_body``).
* Euler angles follow the paper: ZYX order, ``R = Rz(yaw) Ry(pitch) Rx(roll)``. Functions that
  take or return angle triples say their order in the name (``euler_zyx`` is ``[yaw, pitch, roll]``
  as in the paper's eta = [psi, theta, phi]; ``rpy`` is ``[roll, pitch, yaw]``).
* Body-axis vectors (omega, torques, inertia diagonals) are ordered x, y, z = roll, pitch, yaw.

All functions accept a leading batch axis: a quaternion is ``(..., 4)``, a vector ``(..., 3)``.
The scalar kernels used by the compiled hot loop live in :mod:`quad_ctrl.controllers._kernels`
and are tested against these.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "euler_rates_to_omega_body",
    "euler_zyx_to_quat",
    "geodesic_angle",
    "quat_conj",
    "quat_mul",
    "quat_to_matrix",
    "quat_to_rpy",
    "vee_y",
    "wxyz_to_xyzw",
]

F64 = NDArray[np.float64]


def _f(x: ArrayLike) -> F64:
    return np.asarray(x, dtype=np.float64)


def quat_mul(q1_wxyz: ArrayLike, q2_wxyz: ArrayLike) -> F64:
    """Hamilton product ``q1 * q2`` of (..., 4) quaternions (w, x, y, z)."""
    a, b = _f(q1_wxyz), _f(q2_wxyz)
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def quat_conj(q_wxyz: ArrayLike) -> F64:
    """Conjugate (the inverse of a unit quaternion), (..., 4)."""
    q = _f(q_wxyz).copy()
    q[..., 1:] *= -1.0
    return q


def quat_to_matrix(q_wxyz: ArrayLike) -> F64:
    """Rotation matrix ``R_world_body`` (..., 3, 3) of a unit quaternion (normalised first)."""
    q = _f(q_wxyz)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    r = np.empty((*q.shape[:-1], 3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - w * z)
    r[..., 0, 2] = 2 * (x * z + w * y)
    r[..., 1, 0] = 2 * (x * y + w * z)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - w * x)
    r[..., 2, 0] = 2 * (x * z - w * y)
    r[..., 2, 1] = 2 * (y * z + w * x)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def euler_zyx_to_quat(euler_zyx: ArrayLike) -> F64:
    """Quaternion (w, x, y, z) of ZYX angles ``[yaw, pitch, roll]`` [rad] (the paper's eta)."""
    e = _f(euler_zyx)
    psi, th, phi = np.moveaxis(e, -1, 0) / 2.0
    cy, sy, cp, sp, cr, sr = (
        np.cos(psi),
        np.sin(psi),
        np.cos(th),
        np.sin(th),
        np.cos(phi),
        np.sin(phi),
    )
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )


def quat_to_rpy(q_wxyz: ArrayLike) -> F64:
    """ZYX Euler angles as ``[roll, pitch, yaw]`` [rad], (..., 3); pitch in [-pi/2, pi/2]."""
    q = _f(q_wxyz)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def euler_rates_to_omega_body(euler_zyx: ArrayLike, euler_rates_zyx: ArrayLike) -> F64:
    """Body rate omega = W(eta) eta_dot [rad/s] from ZYX angles and their rates (paper order).

    ``euler_zyx = [psi, theta, phi]`` and ``euler_rates_zyx = [psi_dot, theta_dot, phi_dot]``;
    returns ``[omega_x, omega_y, omega_z]`` (body axes)::

        omega_x = phi_dot - psi_dot sin(theta)
        omega_y = theta_dot cos(phi) + psi_dot sin(phi) cos(theta)
        omega_z = psi_dot cos(phi) cos(theta) - theta_dot sin(phi)
    """
    e, r = _f(euler_zyx), _f(euler_rates_zyx)
    _, th, phi = np.moveaxis(e, -1, 0)
    dpsi, dth, dphi = np.moveaxis(r, -1, 0)
    return np.stack(
        [
            dphi - dpsi * np.sin(th),
            dth * np.cos(phi) + dpsi * np.sin(phi) * np.cos(th),
            dpsi * np.cos(phi) * np.cos(th) - dth * np.sin(phi),
        ],
        axis=-1,
    )


def vee_y(r_world_body: ArrayLike) -> F64:
    """The paper's Y = vee(R^T - R) = [R23 - R32, R31 - R13, R12 - R21], (..., 3).

    ``|Y| = 2 sin(alpha)`` for rotation angle alpha; for small angles ``Y ~ -2 [roll, pitch, yaw]``.
    """
    r = _f(r_world_body)
    return np.stack(
        [r[..., 1, 2] - r[..., 2, 1], r[..., 2, 0] - r[..., 0, 2], r[..., 0, 1] - r[..., 1, 0]],
        axis=-1,
    )


def geodesic_angle(q_wxyz: ArrayLike, q_ref_wxyz: ArrayLike | None = None) -> F64:
    """Geodesic rotation angle [rad] in [0, pi] from ``q_ref`` (default identity) to ``q``."""
    q = _f(q_wxyz)
    if q_ref_wxyz is not None:
        q = quat_mul(quat_conj(q_ref_wxyz), q)
    vec = np.linalg.norm(q[..., 1:], axis=-1)
    return 2.0 * np.arctan2(vec, np.abs(q[..., 0]))


def wxyz_to_xyzw(q_wxyz: ArrayLike) -> F64:
    """Reorder MuJoCo's (w, x, y, z) to rerun/scipy's (x, y, z, w)."""
    return np.roll(_f(q_wxyz), -1, axis=-1)
