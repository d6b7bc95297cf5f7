"""The built-in laws in the compiled form of :mod:`quad_ctrl.controllers.kernel_api`.

Each ``*_law(obs, params, state, out)`` is the same law as its controller class's numpy
``compute`` (tests compare the two); the parameter layouts are built by the classes'
``compiled()`` methods.
"""

from __future__ import annotations

import math

import numpy as np

from quad_ctrl.controllers import _kernels as K
from quad_ctrl.controllers.jit import kernel, stack_empty, stack_empty2
from quad_ctrl.controllers.kernel_api import (
    OBS_ALPHA_REF,
    OBS_DT,
    OBS_GYRO,
    OBS_OMEGA_REF,
    OBS_QUAT,
    OBS_QUAT_REF,
    OBS_TAU_PREV,
    OUT_DHAT,
    OUT_TORQUE,
)

__all__ = ["error_rotvec_into", "geometric_law", "hinf_law", "lqr_law", "pid_law"]

#: hinf/composite state: observer z (3), previous omega (3), init flag, dhat (3)
HINF_STATE = 10


@kernel
def hinf_law(obs: np.ndarray, params: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """``hinf`` (eq. 10) or ``composite`` (eq. 14); params as :data:`_kernels.P_*`."""
    tau = stack_empty(3)
    # the kernel keeps z, omega_prev, init and dhat in the same offsets as HINF_STATE
    K.hinf_family_update(
        obs[OBS_GYRO : OBS_GYRO + 3],
        obs[OBS_QUAT : OBS_QUAT + 4],
        obs[OBS_QUAT_REF : OBS_QUAT_REF + 4],
        obs[OBS_TAU_PREV : OBS_TAU_PREV + 3],
        params,
        state,
        tau,
    )
    for j in range(3):
        out[OUT_TORQUE + j] = tau[j]
        out[OUT_DHAT + j] = state[K.S_DHAT0 + j]


@kernel
def error_rotvec_into(q: np.ndarray, qref: np.ndarray, e: np.ndarray) -> None:
    """Rotation vector [rad] of q_ref^-1 q the shortest way (|e| <= pi), into ``e`` (3)."""
    qe = stack_empty(4)
    K.error_quat(q, qref, qe)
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
    """R_e^T omega_ref: the reference's body rate in the body frame (3), R_e = R_ref^T R."""
    qe = stack_empty(4)
    K.error_quat(obs[OBS_QUAT : OBS_QUAT + 4], obs[OBS_QUAT_REF : OBS_QUAT_REF + 4], qe)
    re = stack_empty2(3, 3)
    K.quat_to_mat(qe, re)
    for i in range(3):
        out[i] = (
            re[0, i] * obs[OBS_OMEGA_REF]
            + re[1, i] * obs[OBS_OMEGA_REF + 1]
            + re[2, i] * obs[OBS_OMEGA_REF + 2]
        )


#: pid params: kp (3), ki (3), kd (3), i_limit; state: integral (3)
@kernel
def pid_law(obs: np.ndarray, params: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """Tau = -(kp e + ki int(e) + kd omega), integral clamped to |ki int e| <= i_limit."""
    e = stack_empty(3)
    error_rotvec_into(obs[OBS_QUAT : OBS_QUAT + 4], obs[OBS_QUAT_REF : OBS_QUAT_REF + 4], e)
    wr = stack_empty(3)
    ref_rate_body_into(obs, wr)
    dt = obs[OBS_DT]
    for j in range(3):
        kp, ki, kd = params[j], params[3 + j], params[6 + j]
        state[j] += e[j] * dt
        lim = params[9] / ki if ki > 0.0 else 0.0
        state[j] = min(max(state[j], -lim), lim)
        out[OUT_TORQUE + j] = -(kp * e[j] + ki * state[j] + kd * (obs[OBS_GYRO + j] - wr[j]))


#: geometric params: k_R, k_Omega, J (3); stateless
@kernel
def geometric_law(obs: np.ndarray, params: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """Lee et al. 2010 eq. (16) with e_R = 2 w v of q_e and the reference's feed-forward.

    M = -k_R e_R - k_Omega (Omega - R_e^T Omega_d) + Omega x J Omega
        - J (Omega x R_e^T Omega_d - R_e^T Omega_d').
    """
    qe = stack_empty(4)
    K.error_quat(obs[OBS_QUAT : OBS_QUAT + 4], obs[OBS_QUAT_REF : OBS_QUAT_REF + 4], qe)
    re = stack_empty2(3, 3)
    K.quat_to_mat(qe, re)
    wd = stack_empty(3)
    ad = stack_empty(3)
    for i in range(3):
        wd[i] = (
            re[0, i] * obs[OBS_OMEGA_REF]
            + re[1, i] * obs[OBS_OMEGA_REF + 1]
            + re[2, i] * obs[OBS_OMEGA_REF + 2]
        )
        ad[i] = (
            re[0, i] * obs[OBS_ALPHA_REF]
            + re[1, i] * obs[OBS_ALPHA_REF + 1]
            + re[2, i] * obs[OBS_ALPHA_REF + 2]
        )
    kr, kw = params[0], params[1]
    w0, w1, w2 = obs[OBS_GYRO], obs[OBS_GYRO + 1], obs[OBS_GYRO + 2]
    h0, h1, h2 = params[2] * w0, params[3] * w1, params[4] * w2
    g = (w1 * h2 - w2 * h1, w2 * h0 - w0 * h2, w0 * h1 - w1 * h0)
    c = (w1 * wd[2] - w2 * wd[1], w2 * wd[0] - w0 * wd[2], w0 * wd[1] - w1 * wd[0])
    for j in range(3):
        e_r = 2.0 * qe[0] * qe[1 + j]
        e_w = obs[OBS_GYRO + j] - wd[j]
        ff = -params[2 + j] * (c[j] - ad[j])
        out[OUT_TORQUE + j] = -kr * e_r - kw * e_w + g[j] + ff


#: lqr params: K (3 x 6, row-major); stateless
@kernel
def lqr_law(obs: np.ndarray, params: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """U = -K [theta; omega], theta the rotation-vector attitude error."""
    x = stack_empty(6)
    error_rotvec_into(obs[OBS_QUAT : OBS_QUAT + 4], obs[OBS_QUAT_REF : OBS_QUAT_REF + 4], x[:3])
    wr = stack_empty(3)
    ref_rate_body_into(obs, wr)
    for j in range(3):
        x[3 + j] = obs[OBS_GYRO + j] - wr[j]
    for r in range(3):
        s = 0.0
        for c in range(6):
            s += params[6 * r + c] * x[c]
        out[OUT_TORQUE + r] = -s
