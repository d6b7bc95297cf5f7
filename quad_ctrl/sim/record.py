"""The loop's record of a control step: streamed metrics and the optional log row.

Part of the one closed loop (:mod:`quad_ctrl.sim.kernel` calls :func:`record`); the metrics
equal their numpy definitions in :mod:`quad_ctrl.metrics` (tested).
"""

from __future__ import annotations

import math

import numpy as np

from quad_ctrl.controllers import kernel_api as KA
from quad_ctrl.controllers import rotation_kernels as R
from quad_ctrl.controllers.jit import kernel, stack_empty, stack_empty2
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.flags import div_sub, free_on, ground_on, rotors_on
from quad_ctrl.sim.ground import TAKEOFF_CLEARANCE_M, gear_lowest_z

__all__ = ["record"]


@kernel
def _crossing(level: float, p: float, p_prev: float, t: float, t_prev: float) -> float:
    """Time the progress first reaches ``level`` at this row (linear between rows)."""
    if math.isnan(p_prev) or p_prev >= level:
        return t
    return t_prev + (level - p_prev) / (p - p_prev) * (t - t_prev)


@kernel
def _step_progress(
    k: int,
    t: float,
    q: np.ndarray,
    p_site: np.ndarray,
    vi: np.ndarray,
    vf: np.ndarray,
    acc: np.ndarray,
) -> None:
    """Streamed overshoot and 10-90 % rise time of a step (as quad_ctrl.metrics defines them).

    Attitude: the rotation from the pre-step reference to the body, projected on the step axis,
    over the step angle. Position: (p - p0) . d / |d|^2.
    """
    if vi[k, L.VI_STEP] == 1:
        qe = stack_empty(4)
        R.error_quat(q, vf[k, L.VF_STEP_Q_BEFORE : L.VF_STEP_Q_BEFORE + 4], qe)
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
            num += (p_site[j] - vf[k, L.VF_STEP_P0 + j]) * d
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


@kernel
def record(
    fl: int,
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
    """Streamed metrics of the control step from the true state, and its log row.

    ``fl``: the group's flags (:mod:`quad_ctrl.sim.flags`).
    """
    row = div_sub(fl, i, vi[k, L.VI_NSUB])
    free = free_on(fl, adr)
    dt = vf[k, L.VF_DT]
    t = i * vf[k, L.VF_H]
    qa = adr[L.AD_QPOS_QUAT]
    va = adr[L.AD_QVEL_ROT]
    q = qpos[k, qa : qa + 4]
    qref = obs[k, KA.OBS_QUAT_REF : KA.OBS_QUAT_REF + 4]  # what the law was given
    rf = ref[vi[k, L.VI_REF], (row - row0) * vi[k, L.VI_REF_STEP]]
    qe = stack_empty(4)
    R.error_quat(q, qref, qe)
    e = 2.0 * math.atan2(math.sqrt(qe[1] ** 2 + qe[2] ** 2 + qe[3] ** 2), abs(qe[0]))
    tau_app = stack_empty(3)
    if rotors_on(fl, k, vi):
        for j in range(3):
            s = 0.0
            for m in range(4):
                # the applied force: faults, the ground effect and the battery ceiling in
                s += (
                    alloc[k, j + 1, m]
                    * vs[k, L.VS_F_ACT + m]
                    * vs[k, L.VS_EFF + m]
                    * vs[k, L.VS_GE + m]
                )
            tau_app[j] = s
    else:
        for j in range(3):
            tau_app[j] = vs[k, L.VS_TAU_PREV + j]
    u2 = tau_app[0] ** 2 + tau_app[1] ** 2 + tau_app[2] ** 2
    d = stack_empty(3)
    for j in range(3):
        d[j] = (
            tr[L.TR_TORQUE_BODY + j]
            + r[0, j] * (tr[L.TR_TORQUE_WORLD] + vs[k, L.VS_FLAP_WORLD])
            + r[1, j] * (tr[L.TR_TORQUE_WORLD + 1] + vs[k, L.VS_FLAP_WORLD + 1])
            + r[2, j] * (tr[L.TR_TORQUE_WORLD + 2] + vs[k, L.VS_FLAP_WORLD + 2])
        )  # the flapping moment's state part included (quad_ctrl.sim.kernel)
    # the imu site (the point the outer loop and the references describe) and the centre of mass
    origin = stack_empty(3)  # of the body frame; on the stand, pivot - R c
    for j in range(3):
        if free:
            origin[j] = qpos[k, j]
        else:
            origin[j] = vf[k, L.VF_STAND_POS + j]
            for m in range(3):
                origin[j] -= r[j, m] * vf[k, L.VF_COM_BODY + m]
    p_site = stack_empty(3)
    for j in range(3):
        p_site[j] = origin[j]
        for m in range(3):
            p_site[j] += r[j, m] * vf[k, L.VF_SITE_POS + m]
    o = out[k]
    acc[k, L.AC_IAE] += e * dt
    acc[k, L.AC_ISE] += e * e * dt
    acc[k, L.AC_ITAE] += t * e * dt
    acc[k, L.AC_PEAK] = max(acc[k, L.AC_PEAK], e)
    if e > vf[k, L.VF_BAND] and t >= vf[k, L.VF_SETTLE_T0] - 1e-12:
        acc[k, L.AC_LAST_OUT] = row  # settling counts from the event (quad_ctrl.settling)
    if t >= vf[k, L.VF_T_AFTER] - 1e-12:
        acc[k, L.AC_PEAK_AFTER] = max(acc[k, L.AC_PEAK_AFTER], e)
    acc[k, L.AC_PEAK_U2] = max(acc[k, L.AC_PEAK_U2], u2)
    acc[k, L.AC_ENERGY] += u2 * dt
    re = stack_empty2(3, 3)
    R.quat_to_mat(qe, re)
    y0, y1, y2 = re[1, 2] - re[2, 1], re[2, 0] - re[0, 2], re[0, 1] - re[1, 0]
    w2 = qvel[k, va] ** 2 + qvel[k, va + 1] ** 2 + qvel[k, va + 2] ** 2
    acc[k, L.AC_Z2] += (y0 * y0 + y1 * y1 + y2 * y2 + w2 + u2) * dt
    for j in range(3):
        acc[k, L.AC_D2] += d[j] * d[j] * dt
        acc[k, L.AC_OBS2] += (d[j] - o[KA.OUT_DHAT + j]) ** 2
    # the reference's nominal attitude (position references: the flat attitude of the
    # trajectory; attitude references: the reference the law was given, the same quaternion)
    e_nom = e
    if vi[k, L.VI_POSREF] != 0:
        R.error_quat(q, rf[L.RF_QUAT : L.RF_QUAT + 4], qe)
        e_nom = 2.0 * math.atan2(math.sqrt(qe[1] ** 2 + qe[2] ** 2 + qe[3] ** 2), abs(qe[0]))
    acc[k, L.AC_ISE_NOM] += e_nom * e_nom * dt
    acc[k, L.AC_FINAL] = e
    acc[k, L.AC_ROWS] = row + 1
    for j in range(4):
        acc[k, L.AC_QUAT_FINAL + j] = q[j]
    if vi[k, L.VI_POSREF] != 0:
        ep2 = 0.0
        for j in range(3):
            ep2 += (p_site[j] - rf[L.RF_POS + j]) ** 2
        acc[k, L.AC_POS2] += ep2
        acc[k, L.AC_POS_PEAK] = max(acc[k, L.AC_POS_PEAK], math.sqrt(ep2))
        if (
            vi[k, L.VI_STEP] == 2
            and t >= vf[k, L.VF_STEP_T] - 1e-12
            and math.sqrt(ep2) > vf[k, L.VF_POS_BAND]
        ):
            acc[k, L.AC_POS_LAST_OUT] = row
    if vi[k, L.VI_STEP] != 0 and t >= vf[k, L.VF_STEP_T] - 1e-12:
        _step_progress(k, t, q, p_site, vi, vf, acc)
    if free:
        acc[k, L.AC_ALT_PEAK] = max(acc[k, L.AC_ALT_PEAK], abs(p_site[2] - vf[k, L.VF_Z_REF]))
        acc[k, L.AC_ALT_MIN] = min(acc[k, L.AC_ALT_MIN], p_site[2])
    if ground_on(fl, k, vi):  # take-off, then the first floor contact (quad_ctrl.sim.ground)
        low = gear_lowest_z(k, qpos, r, vf)
        if acc[k, L.AC_AIRBORNE] == 0.0:
            if low > TAKEOFF_CLEARANCE_M:
                acc[k, L.AC_AIRBORNE] = 1.0
        elif math.isnan(acc[k, L.AC_TOUCHDOWN]) and low <= 0.0:
            acc[k, L.AC_TOUCHDOWN] = max(0.0, -qvel[k, 2])
    if row >= log.shape[1]:
        return
    p_com = stack_empty(3)  # the log's position: the centre of mass
    for j in range(3):
        p_com[j] = origin[j]
        for m in range(3):
            p_com[j] += r[j, m] * vf[k, L.VF_COM_BODY + m]
    lr = log[k, row]
    lr[L.LG_T] = t
    for j in range(4):
        lr[L.LG_QUAT + j] = q[j]
        lr[L.LG_QMEAS + j] = meas[k, L.MS_QMEAS + j]
        lr[L.LG_QEST + j] = meas[k, L.MS_QEST + j]
        lr[L.LG_QREF + j] = qref[j]
        lr[L.LG_QNOM + j] = rf[L.RF_QUAT + j]
        lr[L.LG_F_CMD + j] = vs[k, L.VS_F_CMD + j]
        lr[L.LG_F_ACT + j] = vs[k, L.VS_F_ACT + j] * vs[k, L.VS_EFF + j] * vs[k, L.VS_GE + j]
    lr[L.LG_BATT_V] = vs[k, L.VS_BATT_V]
    lr[L.LG_BATT_Q] = vs[k, L.VS_BATT_SOC]
    for j in range(3):
        lr[L.LG_OMEGA + j] = qvel[k, va + j]
        lr[L.LG_POS + j] = p_com[j]
        lr[L.LG_VEL + j] = qvel[k, j] if free else 0.0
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
    for j in range(KA.OUT_EXTRA, out.shape[1]):  # the law's extra signals, as it gave them
        lr[L.LG_EXTRA + j - KA.OUT_EXTRA] = o[j]
