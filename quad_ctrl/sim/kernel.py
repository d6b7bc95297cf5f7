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
from quad_ctrl.controllers import kernel_api as KA
from quad_ctrl.disturbances.library import gust_drag_force
from quad_ctrl.position import altitude_control, position_control
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.sensors import measure, sample_sensors

# --------------------------------------------------------------------------------------------
# health


@numba.njit(cache=True)
def _fail(status: np.ndarray, k: int, code: int, i: int, detail: int) -> int:
    status[k, L.ST_CODE] = code
    status[k, L.ST_STEP] = i
    status[k, L.ST_DETAIL] = detail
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
    """Status of the state step i - 1 produced (L.OK if healthy; the failure is recorded).

    MuJoCo warning counters (BADQPOS/BADQVEL/BADQACC mean divergence and a silent reset), time
    equal to i h (a reset sends it back to 0), finite qpos/qvel, |omega| <= omega_max.
    """
    h = vf[k, L.VF_H]
    for w in range(warn.shape[1]):
        if warn[k, w] > 0:
            code = L.DIVERGED if (w == 3 or w == 4 or w == 5) else L.MUJOCO_WARNING
            return _fail(status, k, code, i, w)
    if i > 0 and abs(t_now - i * h) > 1e-6 * h:
        return _fail(status, k, L.DIVERGED, i, -1)
    for j in range(qvel.shape[1]):
        if not math.isfinite(qvel[k, j]):
            return _fail(status, k, L.NONFINITE_STATE, i, j)
    for j in range(qpos.shape[1]):
        if not math.isfinite(qpos[k, j]):
            return _fail(status, k, L.NONFINITE_STATE, i, j)
    va = adr[L.AD_QVEL_ROT]
    wn = math.sqrt(qvel[k, va] ** 2 + qvel[k, va + 1] ** 2 + qvel[k, va + 2] ** 2)
    if wn > vf[k, L.VF_OMEGA_MAX]:
        return _fail(status, k, L.OUT_OF_ENVELOPE, i, 0)
    return L.OK


# --------------------------------------------------------------------------------------------
# before the law


@numba.njit(cache=True)
def _outer(
    k: int,
    vi: np.ndarray,
    vf: np.ndarray,
    vs: np.ndarray,
    meas: np.ndarray,
    rf: np.ndarray,
    o: np.ndarray,
) -> None:
    """The outer loop of a control step, before the law: collective and attitude reference.

    A position reference goes through the geometric position loop (its attitude reference,
    omega_ref and alpha_ref replace the reference row's in the law's observation); the altitude
    hold gives the collective only; otherwise the collective is the fixed one.
    """
    mass, g, dt = vf[k, L.VF_MASS_NOMINAL], vf[k, L.VF_G], vf[k, L.VF_DT]
    gains = vf[k, L.VF_OUTER_GAINS : L.VF_OUTER_GAINS + 8]
    integ = vs[k, L.VS_OUTER_INT : L.VS_OUTER_INT + 3]
    q_seen = meas[k, L.MS_QUAT : L.MS_QUAT + 4]
    if vi[k, L.VI_POSREF] != 0:
        res = np.empty(11)
        position_control(
            meas[k, L.MS_POS : L.MS_POS + 3], meas[k, L.MS_VEL : L.MS_VEL + 3], q_seen,
            rf[L.RF_POS : L.RF_POS + 3], rf[L.RF_VEL : L.RF_VEL + 3], rf[L.RF_ACC : L.RF_ACC + 3],
            rf[L.RF_JERK : L.RF_JERK + 3], rf[L.RF_SNAP : L.RF_SNAP + 3], rf[L.RF_YAW],
            rf[L.RF_YAW_RATE], rf[L.RF_YAW_ACC], mass, g, gains, integ, dt, res,
        )  # fmt: skip
        vs[k, L.VS_OUTER_THRUST] = res[0]
        for j in range(4):
            o[KA.OBS_QUAT_REF + j] = res[1 + j]
        for j in range(3):
            o[KA.OBS_OMEGA_REF + j] = res[5 + j]
            o[KA.OBS_ALPHA_REF + j] = res[8 + j]
    elif vi[k, L.VI_ALT] != 0:
        vs[k, L.VS_OUTER_THRUST] = altitude_control(
            meas[k, L.MS_POS + 2], meas[k, L.MS_VEL + 2], q_seen, vf[k, L.VF_Z_REF], 0.0, 0.0,
            mass, g, gains, integ, dt,
        )  # fmt: skip
    else:
        vs[k, L.VS_OUTER_THRUST] = vf[k, L.VF_THRUST]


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

    Returns L.OK (go on), L.COMPLETED, or a failure code (recorded in ``status``).
    """
    code = check_health(k, i, t_now, qpos, qvel, warn, adr, vf, status)
    if code != L.OK:
        return code
    if i >= vi[k, L.VI_NSTEPS]:
        return _fail(status, k, L.COMPLETED, i, 0)
    nsub = vi[k, L.VI_NSUB]
    sdelay = vi[k, L.VI_SDELAY]
    ns = sring.shape[1]
    if i == 0:  # the history starts from the initial state
        sample_sensors(k, qpos, qvel, adr, vf, vs, falloc, xfrc, sring[k, 0])
        for s in range(1, ns):
            for j in range(sring.shape[2]):
                sring[k, s, j] = sring[k, 0, j]
    elif (i + sdelay) % nsub == 0:  # this state is read at a later (or this) control step
        sample_sensors(k, qpos, qvel, adr, vf, vs, falloc, xfrc, sring[k, i % ns])
    if i % nsub != 0:
        return L.OK
    measure(k, i, vi, vf, meas, sring, rng)
    row = i // nsub - row0
    o = obs[k]
    rf = ref[k, row]
    for j in range(3):
        o[KA.OBS_GYRO + j] = meas[k, L.MS_GYRO + j]
        o[KA.OBS_ACCEL + j] = meas[k, L.MS_ACCEL + j]
        o[KA.OBS_TAU_PREV + j] = vs[k, L.VS_TAU_PREV + j]
        o[KA.OBS_OMEGA_REF + j] = rf[L.RF_OMEGA + j]
        o[KA.OBS_ALPHA_REF + j] = rf[L.RF_ALPHA + j]
    for j in range(4):
        o[KA.OBS_QUAT + j] = meas[k, L.MS_QUAT + j]
        o[KA.OBS_QUAT_REF + j] = rf[L.RF_QUAT + j]
    _outer(k, vi, vf, vs, meas, rf, o)
    o[KA.OBS_T] = i * vf[k, L.VF_H]
    o[KA.OBS_DT] = vf[k, L.VF_DT]
    for j in range(KA.OUT_LEN):
        out[k, j] = 0.0
    return L.OK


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
    g = meas[k, L.MS_GYRO : L.MS_GYRO + 3]
    if o[KA.OUT_KIND] == KA.KIND_RATE:
        # inner rate loop: tau = J k (rate_cmd - gyro) + gyro x J gyro
        jr = vf[k, L.VF_J_RATE : L.VF_J_RATE + 3]
        kr = vf[k, L.VF_K_RATE : L.VF_K_RATE + 3]
        h0, h1, h2 = jr[0] * g[0], jr[1] * g[1], jr[2] * g[2]
        cr = (g[1] * h2 - g[2] * h1, g[2] * h0 - g[0] * h2, g[0] * h1 - g[1] * h0)
        for j in range(3):
            tau[j] = jr[j] * kr[j] * (o[KA.OUT_RATE + j] - g[j]) + cr[j]
    else:
        for j in range(3):
            tau[j] = o[KA.OUT_TORQUE + j]
    for j in range(3):
        if not math.isfinite(tau[j]):
            return _fail(status, k, L.CONTROLLER_NONFINITE, i, j)
    has_thrust = o[KA.OUT_HAS_THRUST] != 0.0
    if has_thrust and not math.isfinite(o[KA.OUT_THRUST]):
        return _fail(status, k, L.CONTROLLER_NONFINITE, i, 3)
    dhat = np.zeros(3)
    for j in range(3):
        if math.isfinite(o[KA.OUT_DHAT + j]):
            dhat[j] = o[KA.OUT_DHAT + j]
    thrust = o[KA.OUT_THRUST] if has_thrust else vs[k, L.VS_OUTER_THRUST]
    tau_ctrl = np.empty(3)
    sat = False
    if vi[k, L.VI_ROTORS] == 0:
        lim = vf[k, L.VF_TORQUE_LIM]
        for j in range(3):
            u = min(max(tau[j], -lim), lim)
            ctrl[k, adr[L.AD_TORQUE + j]] = u
            tau_ctrl[j] = u
    else:
        f = np.empty(4)
        lo = vf[k, L.VF_ROTOR_LO : L.VF_ROTOR_LO + 4]
        hi = vf[k, L.VF_ROTOR_HI : L.VF_ROTOR_HI + 4]
        if vi[k, L.VI_MIXER] == 1:
            sat = K.mix_prioritized(thrust, tau, alloc_inv[k], lo, hi, f)
        else:
            sat = K.mix(thrust, tau, alloc_inv[k], lo, hi, f)
        for j in range(4):
            vs[k, L.VS_F_CMD + j] = f[j]
            if f[j] <= lo[j] + 1e-12 or f[j] >= hi[j] - 1e-12:
                acc[k, L.AC_SAT_COUNT + j] += 1.0
        if sat:
            acc[k, L.AC_SAT_ROWS] += 1.0
        # the controller is given the post-saturation command (what flight software knows);
        # motor lag, delay and faults act as part of the lumped disturbance
        for j in range(3):
            s = 0.0
            for m in range(4):
                s += alloc[k, j + 1, m] * f[m]
            tau_ctrl[j] = s
    for j in range(3):
        vs[k, L.VS_TAU_PREV + j] = tau_ctrl[j]
    vs[k, L.VS_THRUST] = thrust
    vs[k, L.VS_SAT] = 1.0 if sat else 0.0
    # keep tau (requested) and dhat for the log row written after the rotor update
    for j in range(3):
        o[KA.OUT_TORQUE + j] = tau[j]
        o[KA.OUT_DHAT + j] = dhat[j] if observer else 0.0
    return L.OK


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
        rring[k, i % nr, j] = vs[k, L.VS_F_CMD + j]
    src = (i - vi[k, L.VI_RDELAY]) % nr
    while vs[k, L.VS_FAULT_NEXT] < vi[k, L.VI_NFAULT]:
        fi = int(vs[k, L.VS_FAULT_NEXT])
        if faults[k, fi, 0] > i:
            break
        vs[k, L.VS_EFF + int(faults[k, fi, 1])] *= faults[k, fi, 2]
        vs[k, L.VS_FAULT_NEXT] += 1.0
    e = vf[k, L.VF_LAG_E]
    for j in range(4):
        u = rring[k, src, j]
        f = e * vs[k, L.VS_F_ACT + j] + (1.0 - e) * u
        vs[k, L.VS_F_ACT + j] = f
        ctrl[k, adr[L.AD_ROTOR + j]] = f * vs[k, L.VS_EFF + j] / vf[k, L.VF_ROTOR_GAIN + j]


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
    obs: np.ndarray,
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
    nsub = vi[k, L.VI_NSUB]
    ctrl_step = i % nsub == 0
    if ctrl_step:
        code = _command(
            k, i, qpos, qvel, ctrl, adr, vi, vf, vs, meas, track, i0, ref, row0, out,
            alloc, alloc_inv, acc, log, status, observer,
        )  # fmt: skip
        if code != L.OK:
            return code
    if vi[k, L.VI_ROTORS] != 0:
        _rotors(k, i, ctrl, adr, vi, vf, vs, rring, faults)
    tr = track[k, i - i0]
    for j in range(L.TR_FORCE_WORLD + 3):
        if not math.isfinite(tr[j]):
            return _fail(status, k, L.DISTURBANCE_NONFINITE, i, j % 3)
    qa = adr[L.AD_QPOS_QUAT]
    va = adr[L.AD_QVEL_ROT]
    b = adr[L.AD_BODY]
    r = np.empty((3, 3))
    K.quat_to_mat(qpos[k, qa : qa + 4], r)
    drag = np.zeros(3)
    if vi[k, L.VI_DRAG] != 0 and adr[L.AD_FREE] != 0:
        # state-dependent: the gust's linear rotor drag from the air-relative velocity
        gust_drag_force(
            qvel[k, 0:3], tr[L.TR_WIND : L.TR_WIND + 3], qpos[k, qa : qa + 4],
            vf[k, L.VF_DRAG : L.VF_DRAG + 3], drag,
        )  # fmt: skip
    for j in range(3):
        qfrc[k, va + j] = tr[L.TR_TORQUE_BODY + j]
        xfrc[k, b, 3 + j] = tr[L.TR_TORQUE_WORLD + j]
        xfrc[k, b, j] = (
            tr[L.TR_FORCE_WORLD + j]
            + r[j, 0] * tr[L.TR_FORCE_BODY]
            + r[j, 1] * tr[L.TR_FORCE_BODY + 1]
            + r[j, 2] * tr[L.TR_FORCE_BODY + 2]
            + drag[j]
        )
    if ctrl_step:
        _record(
            k, i, qpos, qvel, adr, vi, vf, vs, meas, tr, r, ref, row0, out, obs, alloc, acc, log
        )
    return L.OK


@numba.njit(cache=True)
def _crossing(level: float, p: float, p_prev: float, t: float, t_prev: float) -> float:
    """Time the progress first reaches ``level`` at this row (linear between rows)."""
    if math.isnan(p_prev) or p_prev >= level:
        return t
    return t_prev + (level - p_prev) / (p - p_prev) * (t - t_prev)


@numba.njit(cache=True)
def _step_progress(
    k: int,
    t: float,
    q: np.ndarray,
    qpos: np.ndarray,
    vi: np.ndarray,
    vf: np.ndarray,
    acc: np.ndarray,
) -> None:
    """Streamed overshoot and 10-90 % rise time of a step (as quad_ctrl.metrics defines them).

    Attitude: the rotation from the pre-step reference to the body, projected on the step axis,
    over the step angle. Position: (p - p0) . d / |d|^2.
    """
    if vi[k, L.VI_STEP] == 1:
        qe = np.empty(4)
        K.error_quat(q, vf[k, L.VF_STEP_Q_BEFORE : L.VF_STEP_Q_BEFORE + 4], qe)
        if qe[0] < 0.0:
            for j in range(4):
                qe[j] = -qe[j]
        sn = math.sqrt(qe[1] ** 2 + qe[2] ** 2 + qe[3] ** 2)
        scale = 2.0 * math.atan2(sn, qe[0]) / sn if sn > 1e-12 else 2.0
        p = 0.0
        for j in range(3):
            p += qe[1 + j] * scale * vf[k, L.VF_STEP_AXIS + j]
        p /= vf[k, L.VF_STEP_ANGLE]
    else:
        num, den = 0.0, 0.0
        for j in range(3):
            d = vf[k, L.VF_STEP_P1 + j] - vf[k, L.VF_STEP_P0 + j]
            num += (qpos[k, j] - vf[k, L.VF_STEP_P0 + j]) * d
            den += d * d
        p = num / den
    acc[k, L.AC_PROG_MAX] = max(acc[k, L.AC_PROG_MAX], p)
    p_prev, t_prev = acc[k, L.AC_PROG_PREV], acc[k, L.AC_T_PREV]
    if math.isnan(acc[k, L.AC_T10]) and p >= 0.1:
        acc[k, L.AC_T10] = _crossing(0.1, p, p_prev, t, t_prev)
    if not math.isnan(acc[k, L.AC_T10]) and math.isnan(acc[k, L.AC_T90]) and p >= 0.9:
        acc[k, L.AC_T90] = _crossing(0.9, p, p_prev, t, t_prev)
    acc[k, L.AC_PROG_PREV] = p
    acc[k, L.AC_T_PREV] = t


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
    obs: np.ndarray,
    alloc: np.ndarray,
    acc: np.ndarray,
    log: np.ndarray,
) -> None:
    """Streamed metrics of the control step from the true state, and its log row."""
    nsub = vi[k, L.VI_NSUB]
    row = i // nsub
    dt = vf[k, L.VF_DT]
    t = i * vf[k, L.VF_H]
    qa = adr[L.AD_QPOS_QUAT]
    va = adr[L.AD_QVEL_ROT]
    q = qpos[k, qa : qa + 4]
    qref = obs[k, KA.OBS_QUAT_REF : KA.OBS_QUAT_REF + 4]  # what the law was given
    rf = ref[k, row - row0]
    qe = np.empty(4)
    K.error_quat(q, qref, qe)
    e = 2.0 * math.atan2(math.sqrt(qe[1] ** 2 + qe[2] ** 2 + qe[3] ** 2), abs(qe[0]))
    tau_app = np.empty(3)
    if vi[k, L.VI_ROTORS] != 0:
        for j in range(3):
            s = 0.0
            for m in range(4):
                s += alloc[k, j + 1, m] * vs[k, L.VS_F_ACT + m] * vs[k, L.VS_EFF + m]
            tau_app[j] = s
    else:
        for j in range(3):
            tau_app[j] = vs[k, L.VS_TAU_PREV + j]
    u2 = tau_app[0] ** 2 + tau_app[1] ** 2 + tau_app[2] ** 2
    d = np.empty(3)
    for j in range(3):
        d[j] = (
            tr[L.TR_TORQUE_BODY + j]
            + r[0, j] * tr[L.TR_TORQUE_WORLD]
            + r[1, j] * tr[L.TR_TORQUE_WORLD + 1]
            + r[2, j] * tr[L.TR_TORQUE_WORLD + 2]
        )
    o = out[k]
    acc[k, L.AC_IAE] += e * dt
    acc[k, L.AC_ISE] += e * e * dt
    acc[k, L.AC_ITAE] += t * e * dt
    acc[k, L.AC_PEAK] = max(acc[k, L.AC_PEAK], e)
    if e > vf[k, L.VF_BAND]:
        acc[k, L.AC_LAST_OUT] = row
    if t >= vf[k, L.VF_T_AFTER] - 1e-12:
        acc[k, L.AC_PEAK_AFTER] = max(acc[k, L.AC_PEAK_AFTER], e)
    acc[k, L.AC_PEAK_U2] = max(acc[k, L.AC_PEAK_U2], u2)
    acc[k, L.AC_ENERGY] += u2 * dt
    re = np.empty((3, 3))
    K.quat_to_mat(qe, re)
    y0, y1, y2 = re[1, 2] - re[2, 1], re[2, 0] - re[0, 2], re[0, 1] - re[1, 0]
    w2 = qvel[k, va] ** 2 + qvel[k, va + 1] ** 2 + qvel[k, va + 2] ** 2
    acc[k, L.AC_Z2] += (y0 * y0 + y1 * y1 + y2 * y2 + w2 + u2) * dt
    for j in range(3):
        acc[k, L.AC_D2] += d[j] * d[j] * dt
        acc[k, L.AC_OBS2] += (d[j] - o[KA.OUT_DHAT + j]) ** 2
    acc[k, L.AC_FINAL] = e
    acc[k, L.AC_ROWS] = row + 1
    for j in range(4):
        acc[k, L.AC_QUAT_FINAL + j] = q[j]
    if vi[k, L.VI_POSREF] != 0:
        ep2 = 0.0
        for j in range(3):
            ep2 += (qpos[k, j] - rf[L.RF_POS + j]) ** 2
        acc[k, L.AC_POS2] += ep2
        acc[k, L.AC_POS_PEAK] = max(acc[k, L.AC_POS_PEAK], math.sqrt(ep2))
    if vi[k, L.VI_STEP] != 0 and t >= vf[k, L.VF_STEP_T] - 1e-12:
        _step_progress(k, t, q, qpos, vi, vf, acc)
    if adr[L.AD_FREE] != 0:
        acc[k, L.AC_ALT_PEAK] = max(acc[k, L.AC_ALT_PEAK], abs(qpos[k, 2] - vf[k, L.VF_Z_REF]))
        acc[k, L.AC_ALT_MIN] = min(acc[k, L.AC_ALT_MIN], qpos[k, 2])
    if row >= log.shape[1]:
        return
    lr = log[k, row]
    lr[L.LG_T] = t
    for j in range(4):
        lr[L.LG_QUAT + j] = q[j]
        lr[L.LG_QMEAS + j] = meas[k, L.MS_QMEAS + j]
        lr[L.LG_QEST + j] = meas[k, L.MS_QEST + j]
        lr[L.LG_QREF + j] = qref[j]
        lr[L.LG_F_CMD + j] = vs[k, L.VS_F_CMD + j]
        lr[L.LG_F_ACT + j] = vs[k, L.VS_F_ACT + j] * vs[k, L.VS_EFF + j]
    for j in range(3):
        lr[L.LG_OMEGA + j] = qvel[k, va + j]
        lr[L.LG_POS + j] = qpos[k, j] if adr[L.AD_FREE] != 0 else vf[k, L.VF_STAND_POS + j]
        lr[L.LG_VEL + j] = qvel[k, j] if adr[L.AD_FREE] != 0 else 0.0
        lr[L.LG_TAU_CMD + j] = o[KA.OUT_TORQUE + j]
        lr[L.LG_TAU + j] = tau_app[j]
        lr[L.LG_D + j] = d[j]
        lr[L.LG_DHAT + j] = o[KA.OUT_DHAT + j]
        lr[L.LG_GYRO + j] = meas[k, L.MS_GYRO + j]
    for j in range(3):
        lr[L.LG_POS_REF + j] = rf[L.RF_POS + j]
        lr[L.LG_VEL_REF + j] = rf[L.RF_VEL + j]
    lr[L.LG_THRUST] = vs[k, L.VS_THRUST]
    lr[L.LG_SAT] = vs[k, L.VS_SAT]
