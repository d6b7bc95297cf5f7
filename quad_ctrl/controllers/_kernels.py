"""Compiled (numba) kernels: the H-infinity family law, the observer, the mixer, the step loop.

These are the one implementation of the paper's equations; the numpy-facing controller classes
and the runner's compiled hot loop both call them. Scalar loops, no allocation per call.

Status codes returned by :func:`step_kernel` are mapped to termination names in
:mod:`quad_ctrl.runner`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# --- status codes -------------------------------------------------------------------------------
OK = 0
COMPLETED = 1
DIVERGED = 2  # MuJoCo auto-reset (BADQACC/QPOS/QVEL) or time not advancing by one step
MUJOCO_WARNING = 3  # any other MuJoCo warning counter > 0
NONFINITE_STATE = 4
OUT_OF_ENVELOPE = 5
CONTROLLER_NONFINITE = 6
DISTURBANCE_NONFINITE = 7
CONTROLLER_ERROR = 8  # a Python controller raised (set by the runner, not the kernel)

# --- integer config layout (iadr) ----------------------------------------------------------------
I_GYRO, I_ACCEL, I_QUAT, I_QPOS_QUAT, I_QVEL_ROT, I_BODY = 0, 1, 2, 3, 4, 5
I_NSUB, I_NSTEPS, I_MODE, I_ACTUATION, I_ROTOR0, I_TORQUE0 = 6, 7, 8, 9, 10, 14
I_LEN = 17
MODE_INTERNAL, MODE_EXTERNAL = 0, 1
ACT_TORQUE, ACT_ROTORS = 0, 1

# --- float config layout (fcfg) ------------------------------------------------------------------
F_H, F_OMEGA_MAX, F_THRUST, F_LEN = 0, 1, 2, 3

# --- controller params (cparams) for the H-infinity family ---------------------------------------
P_A, P_B, P_LAM, P_J0, P_OBS, P_QREF0, P_DT, P_LEN = 0, 1, 2, 3, 6, 7, 11, 12
# --- controller state (cstate) -------------------------------------------------------------------
S_Z0, S_WPREV0, S_INIT, S_DHAT0, S_TAUPREV0, S_LEN = 0, 3, 6, 7, 10, 13

# --- log columns ---------------------------------------------------------------------------------
L_T, L_QUAT, L_OMEGA, L_TAUCMD, L_TAU, L_D, L_DHAT, L_F, L_POS, L_LEN = (
    0,
    1,
    5,
    8,
    11,
    14,
    17,
    20,
    24,
    27,
)

# --- phases of step_kernel -----------------------------------------------------------------------
PH_FULL, PH_CHECK, PH_APPLY = 0, 1, 2

_BIG = 1e12  # requests beyond this are saturated anyway; clamping first avoids inf - inf


@numba.njit(cache=True, fastmath=False)
def quat_to_mat(q: np.ndarray, r: np.ndarray) -> None:
    """R_world_body (3x3, written into ``r``) of quaternion q = (w, x, y, z), normalised."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    r[0, 0] = 1 - 2 * (y * y + z * z)
    r[0, 1] = 2 * (x * y - w * z)
    r[0, 2] = 2 * (x * z + w * y)
    r[1, 0] = 2 * (x * y + w * z)
    r[1, 1] = 1 - 2 * (x * x + z * z)
    r[1, 2] = 2 * (y * z - w * x)
    r[2, 0] = 2 * (x * z - w * y)
    r[2, 1] = 2 * (y * z + w * x)
    r[2, 2] = 1 - 2 * (x * x + y * y)


@numba.njit(cache=True)
def error_quat(q: np.ndarray, qref: np.ndarray, out: np.ndarray) -> None:
    """Out = conj(qref) * q: the body attitude relative to the reference (w, x, y, z)."""
    w1, x1, y1, z1 = qref[0], -qref[1], -qref[2], -qref[3]
    w2, x2, y2, z2 = q[0], q[1], q[2], q[3]
    out[0] = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    out[1] = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
    out[2] = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
    out[3] = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2


@numba.njit(cache=True)
def hinf_family_update(
    gyro: np.ndarray,
    quat: np.ndarray,
    tau_prev: np.ndarray,
    params: np.ndarray,
    state: np.ndarray,
    out_tau: np.ndarray,
) -> None:
    """One control update of ``hinf`` (eq. 10) or ``composite`` (eq. 14 + observer 11-12).

    u_r = b Y - a omega with Y = vee(Re^T - Re), Re = R_ref^T R. With the observer
    (params[P_OBS] = 1): p = lambda J omega, dhat = z + lambda J omega and
    zdot = -lambda z - lambda (lambda J omega - omega x (J omega) + u_applied), discretised
    exactly over the control period for the linear pole; z(0) = -lambda J omega(0) so dhat(0) = 0.
    u = u_r - dhat. ``tau_prev`` is the torque actually applied over the previous period.

    Args:
        gyro: (3,) body rate [rad/s].
        quat: (4,) attitude (w, x, y, z).
        tau_prev: (3,) applied body torque of the previous period [N m].
        params: (P_LEN,) a, b, lambda, J (3), observer flag, q_ref (4), dt.
        state: (S_LEN,) observer state z, previous omega, init flag, dhat, tau_prev (written).
        out_tau: (3,) commanded body torque [N m] (written).
    """
    a, b, lam = params[P_A], params[P_B], params[P_LAM]
    qe = np.empty(4)
    error_quat(quat, params[P_QREF0 : P_QREF0 + 4], qe)
    r = np.empty((3, 3))
    quat_to_mat(qe, r)
    y0 = r[1, 2] - r[2, 1]
    y1 = r[2, 0] - r[0, 2]
    y2 = r[0, 1] - r[1, 0]
    dh0 = 0.0
    dh1 = 0.0
    dh2 = 0.0
    if params[P_OBS] != 0.0:
        j0, j1, j2 = params[P_J0], params[P_J0 + 1], params[P_J0 + 2]
        if state[S_INIT] == 0.0:
            state[S_Z0] = -lam * j0 * gyro[0]
            state[S_Z0 + 1] = -lam * j1 * gyro[1]
            state[S_Z0 + 2] = -lam * j2 * gyro[2]
            state[S_INIT] = 1.0
        else:
            w0, w1, w2 = state[S_WPREV0], state[S_WPREV0 + 1], state[S_WPREV0 + 2]
            hw0, hw1, hw2 = j0 * w0, j1 * w1, j2 * w2  # J omega
            # omega x (J omega)
            c0 = w1 * hw2 - w2 * hw1
            c1 = w2 * hw0 - w0 * hw2
            c2 = w0 * hw1 - w1 * hw0
            e = math.exp(-lam * params[P_DT])
            g = 1.0 - e
            # zdot = -lam (z + f), f = lam J w - w x Jw + u  =>  z+ = e z - (1 - e) f
            state[S_Z0] = e * state[S_Z0] - g * (lam * hw0 - c0 + tau_prev[0])
            state[S_Z0 + 1] = e * state[S_Z0 + 1] - g * (lam * hw1 - c1 + tau_prev[1])
            state[S_Z0 + 2] = e * state[S_Z0 + 2] - g * (lam * hw2 - c2 + tau_prev[2])
        dh0 = state[S_Z0] + lam * j0 * gyro[0]
        dh1 = state[S_Z0 + 1] + lam * j1 * gyro[1]
        dh2 = state[S_Z0 + 2] + lam * j2 * gyro[2]
        state[S_WPREV0] = gyro[0]
        state[S_WPREV0 + 1] = gyro[1]
        state[S_WPREV0 + 2] = gyro[2]
    state[S_DHAT0] = dh0
    state[S_DHAT0 + 1] = dh1
    state[S_DHAT0 + 2] = dh2
    out_tau[0] = b * y0 - a * gyro[0] - dh0
    out_tau[1] = b * y1 - a * gyro[1] - dh1
    out_tau[2] = b * y2 - a * gyro[2] - dh2


@numba.njit(cache=True)
def hinf_family_batch(
    gyro: np.ndarray,
    quat: np.ndarray,
    tau_prev: np.ndarray,
    params: np.ndarray,
    state: np.ndarray,
    out_tau: np.ndarray,
) -> None:
    """:func:`hinf_family_update` over a leading batch axis (arrays (B, ...))."""
    for k in range(gyro.shape[0]):
        hinf_family_update(gyro[k], quat[k], tau_prev[k], params, state[k], out_tau[k])


@numba.njit(cache=True)
def mix(
    thrust: float,
    tau: np.ndarray,
    alloc_inv: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    out_f: np.ndarray,
) -> bool:
    """Pseudo-inverse allocation with clipping; returns True if any rotor saturated.

    f = clip(A^+ [T, tau], lo, hi). Requests are clamped to +-1e12 first so the product never
    overflows (inf - inf = NaN); the caller rejects non-finite requests before calling.
    """
    req = np.empty(4)
    req[0] = min(max(thrust, -_BIG), _BIG)
    for j in range(3):
        req[j + 1] = min(max(tau[j], -_BIG), _BIG)
    sat = False
    for i in range(out_f.shape[0]):
        s = 0.0
        for j in range(4):
            s += alloc_inv[i, j] * req[j]
        if s < lo[i]:
            s = lo[i]
            sat = True
        elif s > hi[i]:
            s = hi[i]
            sat = True
        out_f[i] = s
    return sat


@numba.njit(cache=True)
def step_kernel(
    i: int,
    phase: int,
    t_now: float,
    sd: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    ctrl: np.ndarray,
    qfrc: np.ndarray,
    xfrc: np.ndarray,
    warn: np.ndarray,
    iadr: np.ndarray,
    fcfg: np.ndarray,
    cparams: np.ndarray,
    cstate: np.ndarray,
    cmd_ext: np.ndarray,
    dist_body: np.ndarray,
    dist_world: np.ndarray,
    alloc: np.ndarray,
    alloc_inv: np.ndarray,
    lims: np.ndarray,
    log: np.ndarray,
    info: np.ndarray,
) -> int:
    """Everything the runner does around one ``mj_step``, compiled.

    Called before physics step ``i`` (0 <= i <= n; i = n only checks the final state):

    1. health of the state the previous step produced: MuJoCo warning counters, time equal to
       i h (MuJoCo resets a diverged state to t = 0 silently), finite state, |omega| envelope;
    2. on control steps (i % nsub == 0): the controller update (internal H-infinity family, or
       the command a Python controller put in ``cmd_ext``), finiteness of the command, mapping
       to actuators (ideal torque or mixer), and one log row of the true state;
    3. the disturbance of step i: finiteness, then body part into the rotational dofs of
       qfrc_applied (body frame for ball and free joints) and world part into xfrc_applied.

    ``info`` receives [status, step, detail]. Returns the status code.
    """
    h = fcfg[F_H]
    nsub = iadr[I_NSUB]
    if phase != PH_APPLY:
        # -- 1. health of the last step ----------------------------------------------------------
        for w in range(warn.shape[0]):
            if warn[w] > 0:
                info[0] = DIVERGED if (w == 3 or w == 4 or w == 5) else MUJOCO_WARNING
                info[1] = i
                info[2] = w
                return info[0]
        if i > 0 and abs(t_now - i * h) > 1e-6 * h:
            info[0] = DIVERGED
            info[1] = i
            info[2] = -1
            return DIVERGED
        wn = 0.0
        for k in range(qvel.shape[0]):
            if not math.isfinite(qvel[k]):
                info[0] = NONFINITE_STATE
                info[1] = i
                info[2] = k
                return NONFINITE_STATE
        for k in range(qpos.shape[0]):
            if not math.isfinite(qpos[k]):
                info[0] = NONFINITE_STATE
                info[1] = i
                info[2] = k
                return NONFINITE_STATE
        va = iadr[I_QVEL_ROT]
        wn = math.sqrt(qvel[va] ** 2 + qvel[va + 1] ** 2 + qvel[va + 2] ** 2)
        if wn > fcfg[F_OMEGA_MAX]:
            info[0] = OUT_OF_ENVELOPE
            info[1] = i
            info[2] = 0
            return OUT_OF_ENVELOPE
        if i >= iadr[I_NSTEPS]:
            info[0] = COMPLETED
            info[1] = i
            return COMPLETED
        if phase == PH_CHECK:
            return OK
    # -- 2. control update ------------------------------------------------------------------------
    if i % nsub == 0:
        row = i // nsub
        r = np.empty((3, 3))
        qa = iadr[I_QPOS_QUAT]
        quat_to_mat(qpos[qa : qa + 4], r)
        tau_cmd = np.empty(3)
        if iadr[I_MODE] == MODE_INTERNAL:
            g0 = iadr[I_GYRO]
            q0 = iadr[I_QUAT]
            hinf_family_update(
                sd[g0 : g0 + 3],
                sd[q0 : q0 + 4],
                cstate[S_TAUPREV0 : S_TAUPREV0 + 3],
                cparams,
                cstate,
                tau_cmd,
            )
        else:
            for j in range(3):
                tau_cmd[j] = cmd_ext[j]
                cstate[S_DHAT0 + j] = cmd_ext[3 + j]
        for j in range(3):
            if not math.isfinite(tau_cmd[j]):
                info[0] = CONTROLLER_NONFINITE
                info[1] = i
                info[2] = j
                return CONTROLLER_NONFINITE
        tau_app = np.empty(3)
        f = np.zeros(4)
        if iadr[I_ACTUATION] == ACT_TORQUE:
            for j in range(3):
                u = min(max(tau_cmd[j], lims[4 + j, 0]), lims[4 + j, 1])
                ctrl[iadr[I_TORQUE0 + j]] = u
                tau_app[j] = u
        else:
            mix(fcfg[F_THRUST], tau_cmd, alloc_inv, lims[0:4, 0], lims[0:4, 1], f)
            for j in range(4):
                ctrl[iadr[I_ROTOR0 + j]] = f[j]
            for j in range(3):
                s = 0.0
                for k in range(4):
                    s += alloc[j + 1, k] * f[k]
                tau_app[j] = s
        for j in range(3):
            cstate[S_TAUPREV0 + j] = tau_app[j]
        if row < log.shape[0]:
            lr = log[row]
            lr[L_T] = i * h
            for j in range(4):
                lr[L_QUAT + j] = qpos[qa + j]
                lr[L_F + j] = f[j]
            if qa >= 3:  # free joint: world position precedes the quaternion
                for j in range(3):
                    lr[L_POS + j] = qpos[qa - 3 + j]
            va = iadr[I_QVEL_ROT]
            for j in range(3):
                lr[L_OMEGA + j] = qvel[va + j]
                lr[L_TAUCMD + j] = tau_cmd[j]
                lr[L_TAU + j] = tau_app[j]
                lr[L_DHAT + j] = cstate[S_DHAT0 + j]
                # true disturbance in the body frame: body part + R^T world part
                lr[L_D + j] = dist_body[i, j] + (
                    r[0, j] * dist_world[i, 0]
                    + r[1, j] * dist_world[i, 1]
                    + r[2, j] * dist_world[i, 2]
                )
    # -- 3. disturbance of this step --------------------------------------------------------------
    for j in range(3):
        if not (math.isfinite(dist_body[i, j]) and math.isfinite(dist_world[i, j])):
            info[0] = DISTURBANCE_NONFINITE
            info[1] = i
            info[2] = j
            return DISTURBANCE_NONFINITE
    va = iadr[I_QVEL_ROT]
    b = iadr[I_BODY]
    for j in range(3):
        qfrc[va + j] = dist_body[i, j]
        xfrc[b, 3 + j] = dist_world[i, j]
    return OK
