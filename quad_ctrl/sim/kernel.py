"""The compiled work of one vehicle around one physics step: before the law, and after it.

:func:`pre_step` and :func:`post_step` are the only code that implements the loop's features
(health checks, sensors with latency, delay, noise and the estimator, the law's observation,
the rate loop, altitude hold, mixers, motor delay, lag and faults, disturbances, metrics and the
log: :mod:`quad_ctrl.sim.record`, settling counted from the event of
:mod:`quad_ctrl.settling`); :func:`quad_ctrl.sim.drivers.advance` calls them with the law
between them, for one vehicle and one physics step. Array layouts are in
:mod:`quad_ctrl.sim.layout`.

``fl`` is the group's flags (:mod:`quad_ctrl.sim.flags`), a compile-time constant in the
drivers' specialised variants: the group's switches are not tested per vehicle per step.

Timing (zero-order hold). Before physics step i (t_i = i h): health of the state step i - 1
produced; on a control step (i % nsub = 0) the measurement, the law and the command; then the
rotor dynamics and the disturbance of step i, held over [t_i, t_i+1].
"""

from __future__ import annotations

import math

import numpy as np

from quad_ctrl.controllers import kernel_api as KA
from quad_ctrl.controllers import rotation_kernels as R
from quad_ctrl.controllers.jit import kernel, stack_empty, stack_empty2, stack_zeros
from quad_ctrl.disturbances.library import gust_drag_force_r
from quad_ctrl.position.control import altitude_control, position_control
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.actuation import _fail, command, rotors
from quad_ctrl.sim.flags import div_sub, free_on, mod_n, mod_sub, rotors_on
from quad_ctrl.sim.record import record
from quad_ctrl.sim.sensors import measure, sample_sensors

# --------------------------------------------------------------------------------------------
# health


@kernel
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
    equal to i h within the running sum's rounding (a reset sends it back to 0), finite
    qpos/qvel, |omega| <= omega_max.
    """
    h = vf[k, L.VF_H]
    # MuJoCo's time is a running sum (time += h): after i steps its rounding error is at most
    # i^2 h 2^-53 (each addition errs by half an ulp of a time <= i h); a reset sends it back by
    # at least h, which exceeds this tolerance for any i < 4e15
    tol = h * (0.5 + 1.2e-16 * float(i) * float(i))
    for w in range(warn.shape[1]):
        if warn[k, w] > 0:
            code = L.DIVERGED if (w == 3 or w == 4 or w == 5) else L.MUJOCO_WARNING
            return _fail(status, k, code, i, w)
    if i > 0 and abs(t_now - i * h) > tol:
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


@kernel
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
        res = stack_empty(11)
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


@kernel
def pre_step(
    fl: int,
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
    va = adr[L.AD_QVEL_ROT]
    free = free_on(fl, adr)
    ctrl_step = mod_sub(fl, i, nsub) == 0
    if i == 0:  # the history starts from the initial state (at rest before it: no transient)
        for j in range(3):
            vs[k, L.VS_VEL_PREV + j] = qvel[k, j] if free else 0.0
            vs[k, L.VS_OMEGA_PREV + j] = qvel[k, va + j]
        sample_sensors(fl, k, qpos, qvel, adr, vf, vs, sring[k, 0])
        for s in range(1, ns):
            for j in range(sring.shape[2]):
                sring[k, s, j] = sring[k, 0, j]
    elif mod_sub(fl, i + sdelay, nsub) == 0:  # this state is read at a later (or this) control step
        sample_sensors(fl, k, qpos, qvel, adr, vf, vs, sring[k, mod_n(i, ns)])
    for j in range(3):  # the velocities of this step, for the next step's accelerometer
        vs[k, L.VS_VEL_PREV + j] = qvel[k, j] if free else 0.0
        vs[k, L.VS_OMEGA_PREV + j] = qvel[k, va + j]
    if not ctrl_step:
        return L.OK
    measure(k, i, vi, vf, vs, meas, sring, rng)
    row = (div_sub(fl, i, nsub) - row0) * vi[k, L.VI_REF_STEP]
    o = obs[k]
    rf = ref[vi[k, L.VI_REF], row]  # row 0 of a constant window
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
    for j in range(KA.OUT_LEN):  # the command's fixed values: zero before each call
        out[k, j] = 0.0
    for j in range(KA.OUT_EXTRA, out.shape[1]):  # the extra signals: NaN until the law writes
        out[k, j] = math.nan
    return L.OK


# --------------------------------------------------------------------------------------------
# after the law


@kernel
def post_step(
    fl: int,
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
    ctrl_step = mod_sub(fl, i, vi[k, L.VI_NSUB]) == 0
    if ctrl_step:
        for j in range(KA.OUT_EXTRA, out.shape[1]):  # the law's extra signals (none: no pass)
            if not math.isfinite(out[k, j]):
                return _fail(status, k, L.CONTROLLER_NONFINITE, i, L.ND_EXTRA + j - KA.OUT_EXTRA)
        code = command(
            fl, k, i, ctrl, adr, vi, vf, vs, meas, out, alloc, alloc_inv, acc, status, observer
        )
        if code != L.OK:
            return code
    qa = adr[L.AD_QPOS_QUAT]
    va = adr[L.AD_QVEL_ROT]
    b = adr[L.AD_BODY]
    r = stack_empty2(3, 3)
    R.quat_to_mat(qpos[k, qa : qa + 4], r)
    if rotors_on(fl, k, vi):
        rotors(fl, k, i, ctrl, adr, vi, vf, vs, rring, faults, qpos, r)
    tr = track[vi[k, L.VI_TRACK], i - i0]
    for j in range(L.TR_FORCE_WORLD + 3):
        if not math.isfinite(tr[j]):
            return _fail(status, k, L.DISTURBANCE_NONFINITE, i, j % 3)
    drag = stack_zeros(3)
    flap = stack_zeros(3)
    if free_on(fl, adr):
        v = qvel[k, 0:3]
        if vi[k, L.VI_DRAG] != 0:
            # the vehicle's linear drag on the air-relative velocity (the gusts' wind - v)
            gust_drag_force_r(
                v, tr[L.TR_WIND : L.TR_WIND + 3], r, vf[k, L.VF_DRAG : L.VF_DRAG + 3], drag
            )
        # flapping k e_z x (w - v): the track holds k e_z x w, the vehicle's motion adds this
        kf = vf[k, L.VF_K_FLAP]
        flap[0], flap[1] = kf * v[1], -kf * v[0]
    for j in range(3):
        vs[k, L.VS_FLAP_WORLD + j] = flap[j]
        qfrc[k, va + j] = tr[L.TR_TORQUE_BODY + j]
        xfrc[k, 6 * b + 3 + j] = tr[L.TR_TORQUE_WORLD + j] + flap[j]
        xfrc[k, 6 * b + j] = (
            tr[L.TR_FORCE_WORLD + j]
            + r[j, 0] * tr[L.TR_FORCE_BODY]
            + r[j, 1] * tr[L.TR_FORCE_BODY + 1]
            + r[j, 2] * tr[L.TR_FORCE_BODY + 2]
            + drag[j]
        )
    if ctrl_step:
        record(
            fl, k, i, qpos, qvel, adr, vi, vf, vs, meas, tr, r, ref, row0, out, obs, alloc, acc, log
        )
    return L.OK
