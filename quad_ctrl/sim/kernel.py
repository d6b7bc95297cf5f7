"""The compiled work of one vehicle around one physics step: before the law, and after it.

:func:`pre_step` and :func:`post_step` are the only code that implements the loop's features
(health checks, sensors with latency, delay, noise and the estimator, the law's observation,
the rate loop, altitude hold, mixers, motor delay, lag and faults, disturbances, metrics and the
log); :func:`quad_ctrl.sim.drivers.advance` calls them with the law between them, for one
vehicle and one physics step. Array layouts are in :mod:`quad_ctrl.sim.layout`.

Timing (zero-order hold). Before physics step i (t_i = i h): health of the state step i - 1
produced; on a control step (i % nsub = 0) the measurement, the law and the command; then the
rotor dynamics and the disturbance of step i, held over [t_i, t_i+1].
"""

from __future__ import annotations

import math

import numba
import numpy as np

from quad_ctrl.controllers import _kernels as K
from quad_ctrl.controllers.kernel_api import (
    KIND_RATE,
    OBS_ACCEL,
    OBS_ALPHA_REF,
    OBS_DT,
    OBS_GYRO,
    OBS_OMEGA_REF,
    OBS_QUAT,
    OBS_QUAT_REF,
    OBS_T,
    OBS_TAU_PREV,
    OUT_DHAT,
    OUT_HAS_THRUST,
    OUT_KIND,
    OUT_LEN,
    OUT_RATE,
    OUT_THRUST,
    OUT_TORQUE,
)
from quad_ctrl.sim.layout import (
    AC_ALT_MIN,
    AC_ALT_PEAK,
    AC_D2,
    AC_ENERGY,
    AC_FINAL,
    AC_IAE,
    AC_ISE,
    AC_ITAE,
    AC_LAST_OUT,
    AC_OBS2,
    AC_PEAK,
    AC_PEAK_AFTER,
    AC_PEAK_U2,
    AC_QUAT_FINAL,
    AC_ROWS,
    AC_SAT_COUNT,
    AC_SAT_ROWS,
    AC_Z2,
    AD_BODY,
    AD_FREE,
    AD_QPOS_QUAT,
    AD_QVEL_ROT,
    AD_ROTOR,
    AD_TORQUE,
    COMPLETED,
    CONTROLLER_NONFINITE,
    DISTURBANCE_NONFINITE,
    DIVERGED,
    LG_D,
    LG_DHAT,
    LG_F_ACT,
    LG_F_CMD,
    LG_GYRO,
    LG_OMEGA,
    LG_POS,
    LG_QEST,
    LG_QMEAS,
    LG_QREF,
    LG_QUAT,
    LG_SAT,
    LG_T,
    LG_TAU,
    LG_TAU_CMD,
    LG_THRUST,
    LG_VEL,
    MS_ACCEL,
    MS_GYRO,
    MS_POS,
    MS_QEST,
    MS_QMEAS,
    MS_QUAT,
    MS_VEL,
    MUJOCO_WARNING,
    NONFINITE_STATE,
    OK,
    OUT_OF_ENVELOPE,
    RF_ALPHA,
    RF_OMEGA,
    RF_QUAT,
    SR_ACCEL,
    SR_GYRO,
    SR_POS,
    SR_QUAT,
    SR_VEL,
    ST_CODE,
    ST_DETAIL,
    ST_STEP,
    TR_FORCE_BODY,
    TR_FORCE_WORLD,
    TR_TORQUE_BODY,
    TR_TORQUE_WORLD,
    VF_ACCEL_STD,
    VF_ATT_STD,
    VF_BAND,
    VF_DT,
    VF_G,
    VF_GYRO_BIAS,
    VF_GYRO_STD,
    VF_H,
    VF_J_RATE,
    VF_K_ACC,
    VF_K_ATT,
    VF_K_RATE,
    VF_KD_Z,
    VF_KI_Z,
    VF_KP_Z,
    VF_LAG_E,
    VF_MASS_NOMINAL,
    VF_MASS_PLANT,
    VF_OMEGA_MAX,
    VF_ROTOR_GAIN,
    VF_ROTOR_HI,
    VF_ROTOR_LO,
    VF_SITE_POS,
    VF_SITE_QUAT,
    VF_STAND_POS,
    VF_T_AFTER,
    VF_THRUST,
    VF_TORQUE_LIM,
    VF_Z_REF,
    VI_ALT,
    VI_EST,
    VI_MIXER,
    VI_NFAULT,
    VI_NOISE,
    VI_NSTEPS,
    VI_NSUB,
    VI_RDELAY,
    VI_ROTORS,
    VI_SDELAY,
    VS_EFF,
    VS_F_ACT,
    VS_F_CMD,
    VS_FAULT_NEXT,
    VS_SAT,
    VS_TAU_PREV,
    VS_THRUST,
    VS_Z_INT,
)

_MASK64 = np.uint64(0xFFFFFFFFFFFFFFFF)


# --------------------------------------------------------------------------------------------
# seeded noise: one splitmix64 stream per vehicle (independent of the batch it runs in)


@numba.njit(cache=True)
def _next_u64(rng: np.ndarray, k: int) -> np.uint64:
    z = rng[k] + np.uint64(0x9E3779B97F4A7C15)
    rng[k] = z
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@numba.njit(cache=True)
def uniform01(rng: np.ndarray, k: int) -> float:
    """A uniform draw in (0, 1) from vehicle k's stream (53-bit resolution)."""
    return (float(_next_u64(rng, k) >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@numba.njit(cache=True)
def normal(rng: np.ndarray, k: int) -> float:
    """A standard normal draw from vehicle k's stream (Box-Muller)."""
    u1 = uniform01(rng, k)
    u2 = uniform01(rng, k)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


# --------------------------------------------------------------------------------------------
# health


@numba.njit(cache=True)
def _fail(status: np.ndarray, k: int, code: int, i: int, detail: int) -> int:
    status[k, ST_CODE] = code
    status[k, ST_STEP] = i
    status[k, ST_DETAIL] = detail
    return code


@numba.njit(cache=True)
def check_health(
    k: int,
    i: int,
    t_now: float,
    qpos: np.ndarray,
    qvel: np.ndarray,
    warn: np.ndarray,
    adr: np.ndarray,
    vf: np.ndarray,
    status: np.ndarray,
) -> int:
    """Status of the state step i - 1 produced (OK if healthy; the failure is recorded).

    MuJoCo warning counters (BADQPOS/BADQVEL/BADQACC mean divergence and a silent reset), time
    equal to i h (a reset sends it back to 0), finite qpos/qvel, |omega| <= omega_max.
    """
    h = vf[k, VF_H]
    for w in range(warn.shape[1]):
        if warn[k, w] > 0:
            code = DIVERGED if (w == 3 or w == 4 or w == 5) else MUJOCO_WARNING
            return _fail(status, k, code, i, w)
    if i > 0 and abs(t_now - i * h) > 1e-6 * h:
        return _fail(status, k, DIVERGED, i, -1)
    for j in range(qvel.shape[1]):
        if not math.isfinite(qvel[k, j]):
            return _fail(status, k, NONFINITE_STATE, i, j)
    for j in range(qpos.shape[1]):
        if not math.isfinite(qpos[k, j]):
            return _fail(status, k, NONFINITE_STATE, i, j)
    va = adr[AD_QVEL_ROT]
    wn = math.sqrt(qvel[k, va] ** 2 + qvel[k, va + 1] ** 2 + qvel[k, va + 2] ** 2)
    if wn > vf[k, VF_OMEGA_MAX]:
        return _fail(status, k, OUT_OF_ENVELOPE, i, 0)
    return OK


# --------------------------------------------------------------------------------------------
# sensors


@numba.njit(cache=True)
def sample_sensors(
    k: int,
    qpos: np.ndarray,
    qvel: np.ndarray,
    adr: np.ndarray,
    vf: np.ndarray,
    vs: np.ndarray,
    falloc: np.ndarray,
    xfrc: np.ndarray,
    out: np.ndarray,
) -> None:
    """Raw readings of the imu site for the current state into ``out`` (SR layout).

    gyro = R_sb^T omega_body, attitude q_body q_sb, position p + R r_s, velocity
    v + R (omega x r_s) (free joint; fixed on the stand). The accelerometer is the specific
    force at the centre of mass under the wrench held over the previous step: on the stand
    R^T (0, 0, g) (the pivot holds the centre of mass still); in free flight the rotor forces
    plus the disturbance force over the mass (contacts are not included).
    """
    qa = adr[AD_QPOS_QUAT]
    va = adr[AD_QVEL_ROT]
    r = np.empty((3, 3))
    quat_b = qpos[k, qa : qa + 4]
    K.quat_to_mat(quat_b, r)
    sq = vf[k, VF_SITE_QUAT : VF_SITE_QUAT + 4]
    rs = np.empty((3, 3))
    K.quat_to_mat(sq, rs)
    w = qvel[k, va : va + 3]
    for j in range(3):
        out[SR_GYRO + j] = rs[0, j] * w[0] + rs[1, j] * w[1] + rs[2, j] * w[2]
    qs = np.empty(4)
    K.quat_mul_into(quat_b, sq, qs)
    for j in range(4):
        out[SR_QUAT + j] = qs[j]
    sp = vf[k, VF_SITE_POS : VF_SITE_POS + 3]
    if adr[AD_FREE] != 0:
        c0 = w[1] * sp[2] - w[2] * sp[1]
        c1 = w[2] * sp[0] - w[0] * sp[2]
        c2 = w[0] * sp[1] - w[1] * sp[0]
        for j in range(3):
            out[SR_POS + j] = qpos[k, j] + r[j, 0] * sp[0] + r[j, 1] * sp[1] + r[j, 2] * sp[2]
            out[SR_VEL + j] = qvel[k, j] + r[j, 0] * c0 + r[j, 1] * c1 + r[j, 2] * c2
        fb = np.zeros(3)
        for j in range(3):
            for m in range(4):
                fb[j] += falloc[k, j, m] * vs[k, VS_F_ACT + m] * vs[k, VS_EFF + m]
            for m in range(3):  # the disturbance force held over the previous step
                fb[j] += r[m, j] * xfrc[k, adr[AD_BODY], m]
        mass = vf[k, VF_MASS_PLANT]
        for j in range(3):
            out[SR_ACCEL + j] = fb[j] / mass
    else:
        for j in range(3):
            out[SR_POS + j] = (
                vf[k, VF_STAND_POS + j] + r[j, 0] * sp[0] + r[j, 1] * sp[1] + r[j, 2] * sp[2]
            )
            out[SR_VEL + j] = 0.0
            out[SR_ACCEL + j] = r[2, j] * vf[k, VF_G]
    # the accelerometer reads in the site frame
    a0, a1, a2 = out[SR_ACCEL], out[SR_ACCEL + 1], out[SR_ACCEL + 2]
    for j in range(3):
        out[SR_ACCEL + j] = rs[0, j] * a0 + rs[1, j] * a1 + rs[2, j] * a2


@numba.njit(cache=True)
def measure(
    k: int,
    i: int,
    vi: np.ndarray,
    vf: np.ndarray,
    meas: np.ndarray,
    sring: np.ndarray,
    rng: np.ndarray,
) -> None:
    """What the controller sees at control step i: readings vi[VI_SDELAY] steps old + noise.

    Gyro with white noise and bias, accelerometer with white noise, the attitude sensor rotated
    by a white rotation vector, position and velocity as read; with VI_EST the complementary
    filter (:func:`~quad_ctrl.controllers._kernels.cf_update`) gives the attitude.
    """
    ns = sring.shape[1]
    slot = (i - vi[k, VI_SDELAY]) % ns
    src = sring[k, slot]
    noisy = vi[k, VI_NOISE] != 0
    sg, sa, sq = vf[k, VF_GYRO_STD], vf[k, VF_ACCEL_STD], vf[k, VF_ATT_STD]
    for j in range(3):
        n = normal(rng, k) * sg if (noisy and sg > 0.0) else 0.0
        meas[k, MS_GYRO + j] = src[SR_GYRO + j] + n + vf[k, VF_GYRO_BIAS + j]
    for j in range(3):
        n = normal(rng, k) * sa if (noisy and sa > 0.0) else 0.0
        meas[k, MS_ACCEL + j] = src[SR_ACCEL + j] + n
    v0, v1, v2 = 0.0, 0.0, 0.0
    if noisy and sq > 0.0:
        v0, v1, v2 = normal(rng, k) * sq, normal(rng, k) * sq, normal(rng, k) * sq
    dq = np.empty(4)
    K.rotvec_to_quat(v0, v1, v2, dq)
    qm = np.empty(4)
    K.quat_mul_into(src[SR_QUAT : SR_QUAT + 4], dq, qm)
    for j in range(4):
        meas[k, MS_QMEAS + j] = qm[j]
    for j in range(3):
        meas[k, MS_POS + j] = src[SR_POS + j]
        meas[k, MS_VEL + j] = src[SR_VEL + j]
    if vi[k, VI_EST] != 0:
        if i == 0:
            for j in range(4):
                meas[k, MS_QEST + j] = qm[j]
        else:
            K.cf_update(
                meas[k, MS_QEST : MS_QEST + 4],
                meas[k, MS_GYRO : MS_GYRO + 3],
                meas[k, MS_ACCEL : MS_ACCEL + 3],
                qm,
                vf[k, VF_DT],
                vf[k, VF_K_ACC],
                vf[k, VF_K_ATT],
            )
        for j in range(4):
            meas[k, MS_QUAT + j] = meas[k, MS_QEST + j]
    else:
        for j in range(4):
            meas[k, MS_QEST + j] = qm[j]
            meas[k, MS_QUAT + j] = qm[j]


# --------------------------------------------------------------------------------------------
# before the law


@numba.njit(cache=True)
def pre_step(
    k: int,
    i: int,
    t_now: float,
    qpos: np.ndarray,
    qvel: np.ndarray,
    warn: np.ndarray,
    adr: np.ndarray,
    vi: np.ndarray,
    vf: np.ndarray,
    vs: np.ndarray,
    meas: np.ndarray,
    sring: np.ndarray,
    rng: np.ndarray,
    falloc: np.ndarray,
    xfrc: np.ndarray,
    ref: np.ndarray,
    row0: int,
    obs: np.ndarray,
    out: np.ndarray,
    status: np.ndarray,
) -> int:
    """Health, sensor sampling and, on a control step, the law's observation.

    Returns OK (go on), COMPLETED, or a failure code (recorded in ``status``).
    """
    code = check_health(k, i, t_now, qpos, qvel, warn, adr, vf, status)
    if code != OK:
        return code
    if i >= vi[k, VI_NSTEPS]:
        return _fail(status, k, COMPLETED, i, 0)
    nsub = vi[k, VI_NSUB]
    sdelay = vi[k, VI_SDELAY]
    ns = sring.shape[1]
    if i == 0:  # the history starts from the initial state
        sample_sensors(k, qpos, qvel, adr, vf, vs, falloc, xfrc, sring[k, 0])
        for s in range(1, ns):
            for j in range(sring.shape[2]):
                sring[k, s, j] = sring[k, 0, j]
    elif (i + sdelay) % nsub == 0:  # this state is read at a later (or this) control step
        sample_sensors(k, qpos, qvel, adr, vf, vs, falloc, xfrc, sring[k, i % ns])
    if i % nsub != 0:
        return OK
    measure(k, i, vi, vf, meas, sring, rng)
    row = i // nsub - row0
    o = obs[k]
    for j in range(3):
        o[OBS_GYRO + j] = meas[k, MS_GYRO + j]
        o[OBS_ACCEL + j] = meas[k, MS_ACCEL + j]
        o[OBS_TAU_PREV + j] = vs[k, VS_TAU_PREV + j]
        o[OBS_OMEGA_REF + j] = ref[k, row, RF_OMEGA + j]
        o[OBS_ALPHA_REF + j] = ref[k, row, RF_ALPHA + j]
    for j in range(4):
        o[OBS_QUAT + j] = meas[k, MS_QUAT + j]
        o[OBS_QUAT_REF + j] = ref[k, row, RF_QUAT + j]
    o[OBS_T] = i * vf[k, VF_H]
    o[OBS_DT] = vf[k, VF_DT]
    for j in range(OUT_LEN):
        out[k, j] = 0.0
    return OK


# --------------------------------------------------------------------------------------------
# after the law


@numba.njit(cache=True)
def _command(
    k: int,
    i: int,
    qpos: np.ndarray,
    qvel: np.ndarray,
    ctrl: np.ndarray,
    adr: np.ndarray,
    vi: np.ndarray,
    vf: np.ndarray,
    vs: np.ndarray,
    meas: np.ndarray,
    track: np.ndarray,
    i0: int,
    ref: np.ndarray,
    row0: int,
    out: np.ndarray,
    alloc: np.ndarray,
    alloc_inv: np.ndarray,
    acc: np.ndarray,
    log: np.ndarray,
    status: np.ndarray,
    observer: bool,
) -> int:
    """The law's command to actuators (control steps): checks, rate loop, collective, mixer."""
    o = out[k]
    tau = np.empty(3)
    g = meas[k, MS_GYRO : MS_GYRO + 3]
    if o[OUT_KIND] == KIND_RATE:
        # inner rate loop: tau = J k (rate_cmd - gyro) + gyro x J gyro
        jr = vf[k, VF_J_RATE : VF_J_RATE + 3]
        kr = vf[k, VF_K_RATE : VF_K_RATE + 3]
        h0, h1, h2 = jr[0] * g[0], jr[1] * g[1], jr[2] * g[2]
        cr = (g[1] * h2 - g[2] * h1, g[2] * h0 - g[0] * h2, g[0] * h1 - g[1] * h0)
        for j in range(3):
            tau[j] = jr[j] * kr[j] * (o[OUT_RATE + j] - g[j]) + cr[j]
    else:
        for j in range(3):
            tau[j] = o[OUT_TORQUE + j]
    for j in range(3):
        if not math.isfinite(tau[j]):
            return _fail(status, k, CONTROLLER_NONFINITE, i, j)
    has_thrust = o[OUT_HAS_THRUST] != 0.0
    if has_thrust and not math.isfinite(o[OUT_THRUST]):
        return _fail(status, k, CONTROLLER_NONFINITE, i, 3)
    dhat = np.zeros(3)
    for j in range(3):
        if math.isfinite(o[OUT_DHAT + j]):
            dhat[j] = o[OUT_DHAT + j]
    thrust = vf[k, VF_THRUST]
    if has_thrust:
        thrust = o[OUT_THRUST]
    elif vi[k, VI_ALT] != 0:
        # altitude hold (PID) with tilt compensation from the position/velocity sensors and the
        # attitude the controller sees: T = m (g + kp ez + ki int ez - kd vz) / cos(tilt)
        rm = np.empty((3, 3))
        K.quat_to_mat(meas[k, MS_QUAT : MS_QUAT + 4], rm)
        ez = vf[k, VF_Z_REF] - meas[k, MS_POS + 2]
        vs[k, VS_Z_INT] += ez * vf[k, VF_DT]
        a_z = (
            vf[k, VF_G]
            + vf[k, VF_KP_Z] * ez
            + vf[k, VF_KI_Z] * vs[k, VS_Z_INT]
            - vf[k, VF_KD_Z] * meas[k, MS_VEL + 2]
        )
        thrust = vf[k, VF_MASS_NOMINAL] * max(a_z, 0.0) / max(rm[2, 2], 0.5)
    tau_ctrl = np.empty(3)
    sat = False
    if vi[k, VI_ROTORS] == 0:
        lim = vf[k, VF_TORQUE_LIM]
        for j in range(3):
            u = min(max(tau[j], -lim), lim)
            ctrl[k, adr[AD_TORQUE + j]] = u
            tau_ctrl[j] = u
    else:
        f = np.empty(4)
        lo = vf[k, VF_ROTOR_LO : VF_ROTOR_LO + 4]
        hi = vf[k, VF_ROTOR_HI : VF_ROTOR_HI + 4]
        if vi[k, VI_MIXER] == 1:
            sat = K.mix_prioritized(thrust, tau, alloc_inv[k], lo, hi, f)
        else:
            sat = K.mix(thrust, tau, alloc_inv[k], lo, hi, f)
        for j in range(4):
            vs[k, VS_F_CMD + j] = f[j]
            if f[j] <= lo[j] + 1e-12 or f[j] >= hi[j] - 1e-12:
                acc[k, AC_SAT_COUNT + j] += 1.0
        if sat:
            acc[k, AC_SAT_ROWS] += 1.0
        # the controller is given the post-saturation command (what flight software knows);
        # motor lag, delay and faults act as part of the lumped disturbance
        for j in range(3):
            s = 0.0
            for m in range(4):
                s += alloc[k, j + 1, m] * f[m]
            tau_ctrl[j] = s
    for j in range(3):
        vs[k, VS_TAU_PREV + j] = tau_ctrl[j]
    vs[k, VS_THRUST] = thrust
    vs[k, VS_SAT] = 1.0 if sat else 0.0
    # keep tau (requested) and dhat for the log row written after the rotor update
    for j in range(3):
        o[OUT_TORQUE + j] = tau[j]
        o[OUT_DHAT + j] = dhat[j] if observer else 0.0
    return OK


@numba.njit(cache=True)
def _rotors(
    k: int,
    i: int,
    ctrl: np.ndarray,
    adr: np.ndarray,
    vi: np.ndarray,
    vf: np.ndarray,
    vs: np.ndarray,
    rring: np.ndarray,
    faults: np.ndarray,
) -> None:
    """One physics step of the rotors: transport delay, then the exact first-order lag.

    The force held over step i is f_i = e f_(i-1) + (1 - e) u_(i-d), e = exp(-h / tau), u the
    mixer's command and d the delay in steps (the lag's exact solution under a held input,
    responding within the step, as MuJoCo's ``actearly`` filter); a fault scales it from its
    step on. ctrl = f eff / gain.
    """
    nr = rring.shape[1]
    for j in range(4):
        rring[k, i % nr, j] = vs[k, VS_F_CMD + j]
    src = (i - vi[k, VI_RDELAY]) % nr
    while vs[k, VS_FAULT_NEXT] < vi[k, VI_NFAULT]:
        fi = int(vs[k, VS_FAULT_NEXT])
        if faults[k, fi, 0] > i:
            break
        vs[k, VS_EFF + int(faults[k, fi, 1])] *= faults[k, fi, 2]
        vs[k, VS_FAULT_NEXT] += 1.0
    e = vf[k, VF_LAG_E]
    for j in range(4):
        u = rring[k, src, j]
        f = e * vs[k, VS_F_ACT + j] + (1.0 - e) * u
        vs[k, VS_F_ACT + j] = f
        ctrl[k, adr[AD_ROTOR + j]] = f * vs[k, VS_EFF + j] / vf[k, VF_ROTOR_GAIN + j]


@numba.njit(cache=True)
def post_step(
    k: int,
    i: int,
    qpos: np.ndarray,
    qvel: np.ndarray,
    ctrl: np.ndarray,
    qfrc: np.ndarray,
    xfrc: np.ndarray,
    adr: np.ndarray,
    vi: np.ndarray,
    vf: np.ndarray,
    vs: np.ndarray,
    meas: np.ndarray,
    track: np.ndarray,
    i0: int,
    ref: np.ndarray,
    row0: int,
    out: np.ndarray,
    alloc: np.ndarray,
    alloc_inv: np.ndarray,
    rring: np.ndarray,
    faults: np.ndarray,
    acc: np.ndarray,
    log: np.ndarray,
    status: np.ndarray,
    observer: bool,
) -> int:
    """The command (control steps), the rotors, the disturbance, metrics and the log row."""
    nsub = vi[k, VI_NSUB]
    ctrl_step = i % nsub == 0
    if ctrl_step:
        code = _command(
            k, i, qpos, qvel, ctrl, adr, vi, vf, vs, meas, track, i0, ref, row0, out,
            alloc, alloc_inv, acc, log, status, observer,
        )  # fmt: skip
        if code != OK:
            return code
    if vi[k, VI_ROTORS] != 0:
        _rotors(k, i, ctrl, adr, vi, vf, vs, rring, faults)
    tr = track[k, i - i0]
    for j in range(TR_FORCE_WORLD + 3):
        if not math.isfinite(tr[j]):
            return _fail(status, k, DISTURBANCE_NONFINITE, i, j % 3)
    qa = adr[AD_QPOS_QUAT]
    va = adr[AD_QVEL_ROT]
    b = adr[AD_BODY]
    r = np.empty((3, 3))
    K.quat_to_mat(qpos[k, qa : qa + 4], r)
    for j in range(3):
        qfrc[k, va + j] = tr[TR_TORQUE_BODY + j]
        xfrc[k, b, 3 + j] = tr[TR_TORQUE_WORLD + j]
        xfrc[k, b, j] = (
            tr[TR_FORCE_WORLD + j]
            + r[j, 0] * tr[TR_FORCE_BODY]
            + r[j, 1] * tr[TR_FORCE_BODY + 1]
            + r[j, 2] * tr[TR_FORCE_BODY + 2]
        )
    if ctrl_step:
        _record(k, i, qpos, qvel, adr, vi, vf, vs, meas, tr, r, ref, row0, out, alloc, acc, log)
    return OK


@numba.njit(cache=True)
def _record(
    k: int,
    i: int,
    qpos: np.ndarray,
    qvel: np.ndarray,
    adr: np.ndarray,
    vi: np.ndarray,
    vf: np.ndarray,
    vs: np.ndarray,
    meas: np.ndarray,
    tr: np.ndarray,
    r: np.ndarray,
    ref: np.ndarray,
    row0: int,
    out: np.ndarray,
    alloc: np.ndarray,
    acc: np.ndarray,
    log: np.ndarray,
) -> None:
    """Streamed metrics of the control step from the true state, and its log row."""
    nsub = vi[k, VI_NSUB]
    row = i // nsub
    dt = vf[k, VF_DT]
    t = i * vf[k, VF_H]
    qa = adr[AD_QPOS_QUAT]
    va = adr[AD_QVEL_ROT]
    q = qpos[k, qa : qa + 4]
    qref = ref[k, row - row0, RF_QUAT : RF_QUAT + 4]
    qe = np.empty(4)
    K.error_quat(q, qref, qe)
    e = 2.0 * math.atan2(math.sqrt(qe[1] ** 2 + qe[2] ** 2 + qe[3] ** 2), abs(qe[0]))
    tau_app = np.empty(3)
    if vi[k, VI_ROTORS] != 0:
        for j in range(3):
            s = 0.0
            for m in range(4):
                s += alloc[k, j + 1, m] * vs[k, VS_F_ACT + m] * vs[k, VS_EFF + m]
            tau_app[j] = s
    else:
        for j in range(3):
            tau_app[j] = vs[k, VS_TAU_PREV + j]
    u2 = tau_app[0] ** 2 + tau_app[1] ** 2 + tau_app[2] ** 2
    d = np.empty(3)
    for j in range(3):
        d[j] = (
            tr[TR_TORQUE_BODY + j]
            + r[0, j] * tr[TR_TORQUE_WORLD]
            + r[1, j] * tr[TR_TORQUE_WORLD + 1]
            + r[2, j] * tr[TR_TORQUE_WORLD + 2]
        )
    o = out[k]
    acc[k, AC_IAE] += e * dt
    acc[k, AC_ISE] += e * e * dt
    acc[k, AC_ITAE] += t * e * dt
    acc[k, AC_PEAK] = max(acc[k, AC_PEAK], e)
    if e > vf[k, VF_BAND]:
        acc[k, AC_LAST_OUT] = row
    if t >= vf[k, VF_T_AFTER] - 1e-12:
        acc[k, AC_PEAK_AFTER] = max(acc[k, AC_PEAK_AFTER], e)
    acc[k, AC_PEAK_U2] = max(acc[k, AC_PEAK_U2], u2)
    acc[k, AC_ENERGY] += u2 * dt
    re = np.empty((3, 3))
    K.quat_to_mat(qe, re)
    y0, y1, y2 = re[1, 2] - re[2, 1], re[2, 0] - re[0, 2], re[0, 1] - re[1, 0]
    w2 = qvel[k, va] ** 2 + qvel[k, va + 1] ** 2 + qvel[k, va + 2] ** 2
    acc[k, AC_Z2] += (y0 * y0 + y1 * y1 + y2 * y2 + w2 + u2) * dt
    for j in range(3):
        acc[k, AC_D2] += d[j] * d[j] * dt
        acc[k, AC_OBS2] += (d[j] - o[OUT_DHAT + j]) ** 2
    acc[k, AC_FINAL] = e
    acc[k, AC_ROWS] = row + 1
    for j in range(4):
        acc[k, AC_QUAT_FINAL + j] = q[j]
    if adr[AD_FREE] != 0:
        acc[k, AC_ALT_PEAK] = max(acc[k, AC_ALT_PEAK], abs(qpos[k, 2] - vf[k, VF_Z_REF]))
        acc[k, AC_ALT_MIN] = min(acc[k, AC_ALT_MIN], qpos[k, 2])
    if row >= log.shape[1]:
        return
    lr = log[k, row]
    lr[LG_T] = t
    for j in range(4):
        lr[LG_QUAT + j] = q[j]
        lr[LG_QMEAS + j] = meas[k, MS_QMEAS + j]
        lr[LG_QEST + j] = meas[k, MS_QEST + j]
        lr[LG_QREF + j] = qref[j]
        lr[LG_F_CMD + j] = vs[k, VS_F_CMD + j]
        lr[LG_F_ACT + j] = vs[k, VS_F_ACT + j] * vs[k, VS_EFF + j]
    for j in range(3):
        lr[LG_OMEGA + j] = qvel[k, va + j]
        lr[LG_POS + j] = qpos[k, j] if adr[AD_FREE] != 0 else vf[k, VF_STAND_POS + j]
        lr[LG_VEL + j] = qvel[k, j] if adr[AD_FREE] != 0 else 0.0
        lr[LG_TAU_CMD + j] = o[OUT_TORQUE + j]
        lr[LG_TAU + j] = tau_app[j]
        lr[LG_D + j] = d[j]
        lr[LG_DHAT + j] = o[OUT_DHAT + j]
        lr[LG_GYRO + j] = meas[k, MS_GYRO + j]
    lr[LG_THRUST] = vs[k, VS_THRUST]
    lr[LG_SAT] = vs[k, VS_SAT]
