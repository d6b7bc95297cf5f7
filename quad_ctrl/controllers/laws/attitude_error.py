"""The attitude and rate errors of ``pid`` and ``lqr``, in numpy and compiled form side by side.

* the rotation vector [rad] of q_e = q_ref^-1 q (the body attitude relative to the reference),
  the shortest way (|e| <= pi): :func:`error_rotvec` (batched numpy) and
  :func:`error_rotvec_into` (one vehicle, a :func:`~quad_ctrl.controllers.jit.kernel`);
* the reference's body rate seen in the body frame, R_e^T omega_ref with R_e = R_ref^T R:
  :func:`ref_rate_body` and :func:`ref_rate_body_into`.

The tests compare each pair (through the laws' numpy and compiled forms).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from quad_ctrl.controllers.base import Observation
from quad_ctrl.controllers.jit import kernel, stack_empty, stack_empty2
from quad_ctrl.controllers.kernel_api import OBS_OMEGA_REF, OBS_QUAT, OBS_QUAT_REF
from quad_ctrl.controllers.rotation_kernels import error_quat, quat_to_mat
from quad_ctrl.rotations import quat_conj, quat_mul, quat_to_matrix

__all__ = ["error_rotvec", "error_rotvec_into", "ref_rate_body", "ref_rate_body_into"]

F64 = NDArray[np.float64]


def error_rotvec(quat_wxyz: F64, quat_ref_wxyz: F64) -> F64:
    """Rotation vector (B, 3) [rad] of q_ref^-1 q, the shortest way (|e| <= pi)."""
    qe = quat_mul(quat_conj(quat_ref_wxyz), quat_wxyz)
    qe = qe * np.where(qe[:, :1] < 0, -1.0, 1.0)  # same rotation, w >= 0
    v = qe[:, 1:]
    s = np.linalg.norm(v, axis=1, keepdims=True)
    ang = 2.0 * np.arctan2(s[:, 0], qe[:, 0])[:, None]
    scale = np.where(s > 1e-12, ang / np.maximum(s, 1e-300), 2.0)
    return v * scale


def ref_rate_body(obs: Observation) -> F64:
    """The reference's body rate in the body frame, R_e^T omega_ref (B, 3) [rad/s] (zeros: none)."""
    n = obs.gyro_body.shape[0]
    if obs.omega_ref_body is None:
        return np.zeros((n, 3))
    re = quat_to_matrix(quat_mul(quat_conj(obs.quat_ref_wxyz), obs.quat_wxyz))
    return np.einsum("nji,nj->ni", re, obs.omega_ref_body)


@kernel
def error_rotvec_into(q: np.ndarray, qref: np.ndarray, e: np.ndarray) -> None:
    """Rotation vector [rad] of q_ref^-1 q the shortest way (|e| <= pi), into ``e`` (3)."""
    qe = stack_empty(4)
    error_quat(q, qref, qe)
    if qe[0] < 0.0:
        for j in range(4):
            qe[j] = -qe[j]
    s = math.sqrt(qe[1] * qe[1] + qe[2] * qe[2] + qe[3] * qe[3])
    ang = 2.0 * math.atan2(s, qe[0])
    scale = ang / max(s, 1e-300) if s > 1e-12 else 2.0
    for j in range(3):
        e[j] = qe[1 + j] * scale


@kernel
def ref_rate_body_into(obs: np.ndarray, out: np.ndarray) -> None:
    """R_e^T omega_ref [rad/s]: the reference's body rate in the body frame, into ``out`` (3)."""
    qe = stack_empty(4)
    error_quat(obs[OBS_QUAT : OBS_QUAT + 4], obs[OBS_QUAT_REF : OBS_QUAT_REF + 4], qe)
    re = stack_empty2(3, 3)
    quat_to_mat(qe, re)
    for i in range(3):
        out[i] = (
            re[0, i] * obs[OBS_OMEGA_REF]
            + re[1, i] * obs[OBS_OMEGA_REF + 1]
            + re[2, i] * obs[OBS_OMEGA_REF + 2]
        )
