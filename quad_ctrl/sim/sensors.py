"""The loop's sensors: readings of the imu site from the state, with latency, delay and noise.

MuJoCo's own sensor noise is not applied by the engine (it is storage only), and its readings
after ``mj_step`` describe the state one step old; the loop computes the readings itself from
qpos/qvel, which gives both timings exactly (``sensors.latency``).
"""

from __future__ import annotations

import numpy as np

from quad_ctrl.controllers import _kernels as K
from quad_ctrl.controllers import rotation_kernels as R
from quad_ctrl.controllers.jit import kernel, stack_empty, stack_empty2, stack_zeros
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.flags import free_on, mod_n
from quad_ctrl.sim.mekf import mekf_init, mekf_update
from quad_ctrl.sim.noise import normal

__all__ = ["measure", "sample_sensors"]


@kernel
def sample_sensors(
    fl: int,
    k: int,
    qpos: np.ndarray,
    qvel: np.ndarray,
    adr: np.ndarray,
    vf: np.ndarray,
    vs: np.ndarray,
    out: np.ndarray,
) -> None:
    """Raw readings of the imu site for the current state into ``out`` (SR layout).

    ``fl``: the group's flags (:mod:`quad_ctrl.sim.flags`: free flight or the stand).

    gyro = R_sb^T omega_body, attitude q_body q_sb, position p + R r_s, velocity
    v + R (omega x r_s) (free joint; fixed on the stand).

    The accelerometer is the specific force at the imu site over the previous physics step,
    from the motion the engine produced (so every non-gravitational force is in it: rotors,
    disturbances, drag of either kind, contacts), in body axes:
    f = R^T (a_o + g e_z) + alpha x r + omega x (omega x r), with a_o = (v - v_prev) / h the
    body origin's acceleration (zero on the stand, whose pivot is still), alpha =
    (omega - omega_prev) / h, and r the lever arm from that point to the site (r_s from the
    body origin in free flight, r_s - c from the pivot at the centre of mass c on the stand);
    then rotated into the site frame. At the first step the previous velocities are the
    initial ones (no acceleration before the run).
    """
    qa = adr[L.AD_QPOS_QUAT]
    va = adr[L.AD_QVEL_ROT]
    r = stack_empty2(3, 3)
    quat_b = qpos[k, qa : qa + 4]
    R.quat_to_mat(quat_b, r)
    sq = vf[k, L.VF_SITE_QUAT : L.VF_SITE_QUAT + 4]
    rs = vf[k, L.VF_SITE_R : L.VF_SITE_R + 9].reshape(3, 3)  # constant, from set-up
    w = qvel[k, va : va + 3]
    for j in range(3):
        out[L.SR_GYRO + j] = rs[0, j] * w[0] + rs[1, j] * w[1] + rs[2, j] * w[2]
    qs = stack_empty(4)
    R.quat_mul_into(quat_b, sq, qs)
    for j in range(4):
        out[L.SR_QUAT + j] = qs[j]
    sp = vf[k, L.VF_SITE_POS : L.VF_SITE_POS + 3]
    h = vf[k, L.VF_H]
    lever = stack_empty(3)  # from the point whose acceleration is a_o to the site, body [m]
    a_o = stack_zeros(3)  # that point's acceleration, world [m/s^2]
    if free_on(fl, adr):
        c0 = w[1] * sp[2] - w[2] * sp[1]
        c1 = w[2] * sp[0] - w[0] * sp[2]
        c2 = w[0] * sp[1] - w[1] * sp[0]
        for j in range(3):
            out[L.SR_POS + j] = qpos[k, j] + r[j, 0] * sp[0] + r[j, 1] * sp[1] + r[j, 2] * sp[2]
            out[L.SR_VEL + j] = qvel[k, j] + r[j, 0] * c0 + r[j, 1] * c1 + r[j, 2] * c2
            lever[j] = sp[j]
            a_o[j] = (qvel[k, j] - vs[k, L.VS_VEL_PREV + j]) / h
    else:
        for j in range(3):
            out[L.SR_POS + j] = vf[k, L.VF_STAND_POS + j]
            for m in range(3):  # pivot + R (r_site - c)
                out[L.SR_POS + j] += r[j, m] * (sp[m] - vf[k, L.VF_COM_BODY + m])
            out[L.SR_VEL + j] = 0.0
            lever[j] = sp[j] - vf[k, L.VF_COM_BODY + j]
    a_o[2] += vf[k, L.VF_G]  # specific force: minus gravity (0, 0, -g)
    al = stack_empty(3)
    for j in range(3):
        al[j] = (w[j] - vs[k, L.VS_OMEGA_PREV + j]) / h
    wr0 = w[1] * lever[2] - w[2] * lever[1]  # omega x r
    wr1 = w[2] * lever[0] - w[0] * lever[2]
    wr2 = w[0] * lever[1] - w[1] * lever[0]
    f = stack_empty(3)
    f[0] = al[1] * lever[2] - al[2] * lever[1] + w[1] * wr2 - w[2] * wr1
    f[1] = al[2] * lever[0] - al[0] * lever[2] + w[2] * wr0 - w[0] * wr2
    f[2] = al[0] * lever[1] - al[1] * lever[0] + w[0] * wr1 - w[1] * wr0
    for j in range(3):
        f[j] += r[0, j] * a_o[0] + r[1, j] * a_o[1] + r[2, j] * a_o[2]
    # the accelerometer reads in the site frame
    for j in range(3):
        out[L.SR_ACCEL + j] = rs[0, j] * f[0] + rs[1, j] * f[1] + rs[2, j] * f[2]


@kernel
def _imu_reading(
    x: np.ndarray,
    m: np.ndarray,
    bias: np.ndarray,
    std: float,
    noisy: bool,
    rng: np.ndarray,
    k: int,
    out: np.ndarray,
) -> None:
    """One IMU reading: out = M x + b + std w (3 axes, :mod:`quad_ctrl.vehicle.imus`; M (9))."""
    for j in range(3):
        n = normal(rng, k) * std if (noisy and std > 0.0) else 0.0
        out[j] = m[3 * j] * x[0] + m[3 * j + 1] * x[1] + m[3 * j + 2] * x[2] + bias[j] + n


@kernel
def _bias_walk(bias: np.ndarray, step: float, rng: np.ndarray, k: int) -> None:
    """One bias random-walk step: b <- b + step v, v standard normal (no draw at step 0)."""
    if step > 0.0:
        for j in range(3):
            bias[j] += normal(rng, k) * step


@kernel
def measure(
    k: int,
    i: int,
    vi: np.ndarray,
    vf: np.ndarray,
    vs: np.ndarray,
    meas: np.ndarray,
    sring: np.ndarray,
    rng: np.ndarray,
) -> None:
    """What the controller sees at control step i: readings vi[L.VI_SDELAY] steps old + noise.

    Gyro with white noise and bias, accelerometer with white noise, the attitude sensor rotated
    by a white rotation vector, position and velocity as read, each noise std per sample (drawn
    once per control period); with L.VI_IMU the IMU error model of :mod:`quad_ctrl.vehicle.imus`
    (gyro and accelerometer M x + b + noise, each bias a random walk stepped after the sample,
    its draws after all the white ones); with L.VI_EST = 1 the complementary filter
    (:func:`~quad_ctrl.controllers._kernels.cf_update`, with its gyro-bias estimate in
    ``meas[L.MS_BIAS]``), with 2 the MEKF (:func:`quad_ctrl.sim.mekf.mekf_update`), gives the
    attitude.
    """
    slot = mod_n(i - vi[k, L.VI_SDELAY], sring.shape[1])
    src = sring[k, slot]
    noisy = vi[k, L.VI_NOISE] != 0
    imu = vi[k, L.VI_IMU] != 0
    sg, sa, sq = vf[k, L.VF_GYRO_STD], vf[k, L.VF_ACCEL_STD], vf[k, L.VF_ATT_STD]
    if imu:
        _imu_reading(
            src[L.SR_GYRO : L.SR_GYRO + 3], vf[k, L.VF_GYRO_M : L.VF_GYRO_M + 9],
            vs[k, L.VS_GYRO_BIAS : L.VS_GYRO_BIAS + 3], sg, noisy, rng, k,
            meas[k, L.MS_GYRO : L.MS_GYRO + 3],
        )  # fmt: skip
        _imu_reading(
            src[L.SR_ACCEL : L.SR_ACCEL + 3], vf[k, L.VF_ACCEL_M : L.VF_ACCEL_M + 9],
            vs[k, L.VS_ACCEL_BIAS : L.VS_ACCEL_BIAS + 3], sa, noisy, rng, k,
            meas[k, L.MS_ACCEL : L.MS_ACCEL + 3],
        )  # fmt: skip
    else:
        for j in range(3):
            n = normal(rng, k) * sg if (noisy and sg > 0.0) else 0.0
            meas[k, L.MS_GYRO + j] = src[L.SR_GYRO + j] + n + vf[k, L.VF_GYRO_BIAS + j]
        for j in range(3):
            n = normal(rng, k) * sa if (noisy and sa > 0.0) else 0.0
            meas[k, L.MS_ACCEL + j] = src[L.SR_ACCEL + j] + n
    dq = stack_empty(4)
    if noisy and sq > 0.0:
        v0, v1, v2 = normal(rng, k) * sq, normal(rng, k) * sq, normal(rng, k) * sq
        R.rotvec_to_quat(v0, v1, v2, dq)
    else:  # rotvec_to_quat(0, 0, 0) exactly, without its square roots and divisions
        dq[0], dq[1], dq[2], dq[3] = 1.0, 0.0, 0.0, 0.0
    qm = stack_empty(4)
    R.quat_mul_into(src[L.SR_QUAT : L.SR_QUAT + 4], dq, qm)
    for j in range(4):
        meas[k, L.MS_QMEAS + j] = qm[j]
    sp, sv = vf[k, L.VF_POS_STD], vf[k, L.VF_VEL_STD]
    for j in range(3):
        n = normal(rng, k) * sp if (noisy and sp > 0.0) else 0.0
        meas[k, L.MS_POS + j] = src[L.SR_POS + j] + n
    for j in range(3):
        n = normal(rng, k) * sv if (noisy and sv > 0.0) else 0.0
        meas[k, L.MS_VEL + j] = src[L.SR_VEL + j] + n
    if imu and noisy:
        _bias_walk(vs[k, L.VS_GYRO_BIAS : L.VS_GYRO_BIAS + 3], vf[k, L.VF_GYRO_RW], rng, k)
        _bias_walk(vs[k, L.VS_ACCEL_BIAS : L.VS_ACCEL_BIAS + 3], vf[k, L.VF_ACCEL_RW], rng, k)
    est = vi[k, L.VI_EST]
    if est != 0:
        if i == 0:
            for j in range(4):
                meas[k, L.MS_QEST + j] = qm[j]
            for j in range(3):
                meas[k, L.MS_BIAS + j] = 0.0
            if est == 2:
                mekf_init(
                    vs[k, L.VS_MEKF_P : L.VS_MEKF_P + 36], vf[k, L.VF_MEKF_P0Q],
                    vf[k, L.VF_MEKF_P0B],
                )  # fmt: skip
        elif est == 1:
            K.cf_update(
                meas[k, L.MS_QEST : L.MS_QEST + 4],
                meas[k, L.MS_GYRO : L.MS_GYRO + 3],
                meas[k, L.MS_ACCEL : L.MS_ACCEL + 3],
                qm,
                vf[k, L.VF_DT],
                vf[k, L.VF_K_ACC],
                vf[k, L.VF_K_ATT],
                meas[k, L.MS_BIAS : L.MS_BIAS + 3],
                vf[k, L.VF_K_BIAS],
            )
        else:
            mekf_update(
                meas[k, L.MS_QEST : L.MS_QEST + 4], meas[k, L.MS_BIAS : L.MS_BIAS + 3],
                vs[k, L.VS_MEKF_P : L.VS_MEKF_P + 36], meas[k, L.MS_GYRO : L.MS_GYRO + 3],
                meas[k, L.MS_ACCEL : L.MS_ACCEL + 3], qm, vf[k, L.VF_DT], vf[k, L.VF_MEKF_NV2],
                vf[k, L.VF_MEKF_NU2], vf[k, L.VF_MEKF_RA], vf[k, L.VF_MEKF_RQ],
                vf[k, L.VF_K_ACC] > 0.0, vf[k, L.VF_K_ATT] > 0.0,
            )  # fmt: skip
        for j in range(4):
            meas[k, L.MS_QUAT + j] = meas[k, L.MS_QEST + j]
    else:
        for j in range(4):
            meas[k, L.MS_QEST + j] = qm[j]
            meas[k, L.MS_QUAT + j] = qm[j]
