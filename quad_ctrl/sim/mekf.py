"""The multiplicative extended Kalman filter of the attitude with gyro-bias states (Markley).

``sensors.estimator = "mekf"``: the loop's :func:`quad_ctrl.sim.sensors.measure` calls
:func:`mekf_update` once per control period T (as it calls the complementary filter). The
equations (F. L. Markley, "Attitude error representations for Kalman filtering", J. Guid.
Control Dyn. 26(2), 2003; Markley and Crassidis, *Fundamentals of Spacecraft Attitude
Determination and Control*, Springer 2014, sections 6.2.4-6.2.5 and eq. 6.93), in the imu
site's frame:

* state: the attitude q (site to world, (w, x, y, z)) and the gyro bias b [rad/s]; the error
  state dx = (dtheta, db), q_true = q (x) exp(dtheta / 2), b_true = b + db; covariance P (6 x 6).
* propagation with the gyro y: w = y - b, q <- q (x) exp(w T / 2), P <- Phi P Phi^T + Q with
  Phi = [[exp(-[w]x T), -T I], [0, I]] and Q = [[(N^2 T + K^2 T^3 / 3) I, -K^2 T^2 / 2 I],
  [-K^2 T^2 / 2 I, K^2 T I]], N the gyro's white-noise density [rad/s/sqrt(Hz)] and K its bias
  random walk [rad/s^2/sqrt(Hz)] (``[sensors]``).
* accelerometer update (the specific force is gravity: on the stand, at rest): the unit
  reading a / |a| against v = R^T e_z, residual a / |a| - v, H = [[v]x, 0], R = (sigma_a / g)^2
  I (sigma_a the accelerometer's per-sample std).
* attitude-sensor update: residual 2 vec(q^-1 (x) q_meas) (sign of its scalar part), H = [I, 0],
  R = sigma_q^2 I.
* start: q from the first attitude-sensor reading, b = 0, P = diag(sigma_q^2 I, sigma_b0^2 I),
  sigma_b0 the larger of ``gyro_bias_std`` and 1 deg/s (a MEMS turn-on offset).
* each update: S = H P H^T + R, K_g = P H^T S^-1, dx = K_g r, P <- (I - K_g H) P (I - K_g H)^T
  + K_g R K_g^T (Joseph form), then the reset q <- q (x) exp(dx_theta / 2), b <- b + dx_b.

The updates are used where the complementary filter's aid gains are on (``k_acc > 0``,
``k_att > 0``): a multirotor's accelerometer measures thrust in free flight, not gravity.
"""

from __future__ import annotations

import math

import numpy as np

from quad_ctrl.controllers import rotation_kernels as R
from quad_ctrl.controllers.jit import kernel, stack_empty, stack_empty2, stack_zeros

__all__ = [
    "MEKF_BIAS0_STD",
    "MEKF_NV2_FLOOR",
    "MEKF_RA_FLOOR",
    "MEKF_RQ_FLOOR",
    "mekf_init",
    "mekf_update",
]

#: floors of the noise variances the filter assumes (a noiseless sensor would make P singular):
#: gyro white noise [rad^2/s], accelerometer direction [-], attitude sensor [rad^2]
MEKF_NV2_FLOOR = 1e-12
MEKF_RA_FLOOR = 1e-6
MEKF_RQ_FLOOR = 1e-8
#: the initial gyro-bias std the filter assumes unless ``sensors.gyro_bias_std`` is larger:
#: 1 deg/s, a MEMS gyro's turn-on offset (the BMI088's) [rad/s]
MEKF_BIAS0_STD = math.pi / 180.0


@kernel
def mekf_init(p: np.ndarray, var_att: float, var_bias: float) -> None:
    """P0 = diag(var_att I, var_bias I) into ``p`` (36, row-major)."""
    for j in range(36):
        p[j] = 0.0
    for j in range(3):
        p[7 * j] = var_att
        p[7 * (j + 3)] = var_bias


@kernel
def _inv3(a: np.ndarray, out: np.ndarray) -> None:
    """Inverse of the 3 x 3 matrix ``a`` (adjugate over the determinant)."""
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    inv = 1.0 / det
    out[0, 0] = c00 * inv
    out[1, 0] = c01 * inv
    out[2, 0] = c02 * inv
    out[0, 1] = (a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]) * inv
    out[1, 1] = (a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]) * inv
    out[2, 1] = (a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]) * inv
    out[0, 2] = (a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]) * inv
    out[1, 2] = (a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]) * inv
    out[2, 2] = (a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]) * inv


@kernel
def _reset(q: np.ndarray, bias: np.ndarray, dx: np.ndarray) -> None:
    """The reset: q <- q (x) exp(dx[0:3] / 2) (normalised), b <- b + dx[3:6]."""
    dq = stack_empty(4)
    R.rotvec_to_quat(dx[0], dx[1], dx[2], dq)
    out = stack_empty(4)
    R.quat_mul_into(q, dq, out)
    n = math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
    for j in range(4):
        q[j] = out[j] / n
    for j in range(3):
        bias[j] += dx[3 + j]


@kernel
def _update(
    q: np.ndarray, bias: np.ndarray, p: np.ndarray, h: np.ndarray, r: np.ndarray, rvar: float
) -> None:
    """One update with H = [h, 0] (h 3 x 3), residual ``r``, noise rvar I; then the reset."""
    ph = stack_empty2(6, 3)  # P H^T
    for a in range(6):
        for b in range(3):
            s = 0.0
            for c in range(3):
                s += p[6 * a + c] * h[b, c]
            ph[a, b] = s
    sm = stack_empty2(3, 3)  # S = H P H^T + R
    for a in range(3):
        for b in range(3):
            s = rvar if a == b else 0.0
            for c in range(3):
                s += h[a, c] * ph[c, b]
            sm[a, b] = s
    si = stack_empty2(3, 3)
    _inv3(sm, si)
    kg = stack_empty2(6, 3)
    for a in range(6):
        for b in range(3):
            s = 0.0
            for c in range(3):
                s += ph[a, c] * si[c, b]
            kg[a, b] = s
    dx = stack_zeros(6)
    for a in range(6):
        for b in range(3):
            dx[a] += kg[a, b] * r[b]
    m = stack_empty2(6, 6)  # I - K_g H
    for a in range(6):
        for b in range(6):
            m[a, b] = 1.0 if a == b else 0.0
        for b in range(3):
            for c in range(3):
                m[a, b] -= kg[a, c] * h[c, b]
    mp = stack_empty2(6, 6)
    for a in range(6):
        for b in range(6):
            s = 0.0
            for c in range(6):
                s += m[a, c] * p[6 * c + b]
            mp[a, b] = s
    for a in range(6):
        for b in range(a, 6):
            s = 0.0
            for c in range(6):
                s += mp[a, c] * m[b, c]
            for c in range(3):
                s += rvar * kg[a, c] * kg[b, c]
            p[6 * a + b] = s
            p[6 * b + a] = s
    _reset(q, bias, dx)


@kernel
def mekf_update(
    q: np.ndarray,
    bias: np.ndarray,
    p: np.ndarray,
    gyro: np.ndarray,
    accel: np.ndarray,
    q_meas: np.ndarray,
    dt: float,
    nv2: float,
    nu2: float,
    ra: float,
    rq: float,
    use_acc: bool,
    use_att: bool,
) -> None:
    """One control period of the MEKF (module docstring), in place on q, bias and P (36).

    ``nv2`` = N^2 [rad^2/s], ``nu2`` = K^2 [rad^2/s^3], ``ra`` the accelerometer direction's
    variance [-], ``rq`` the attitude sensor's [rad^2], ``dt`` = T [s].
    """
    w0, w1, w2 = gyro[0] - bias[0], gyro[1] - bias[1], gyro[2] - bias[2]
    dq = stack_empty(4)
    R.rotvec_to_quat(w0 * dt, w1 * dt, w2 * dt, dq)
    qn = stack_empty(4)
    R.quat_mul_into(q, dq, qn)
    n = math.sqrt(qn[0] ** 2 + qn[1] ** 2 + qn[2] ** 2 + qn[3] ** 2)
    for j in range(4):
        q[j] = qn[j] / n
    th = stack_empty2(3, 3)  # R(dq): Theta = exp(-[w]x T) = R(dq)^T
    R.quat_to_mat(dq, th)
    fp = stack_empty2(6, 6)  # Phi P
    for a in range(3):
        for b in range(6):
            s = -dt * p[6 * (a + 3) + b]
            for c in range(3):
                s += th[c, a] * p[6 * c + b]
            fp[a, b] = s
            fp[a + 3, b] = p[6 * (a + 3) + b]
    for a in range(6):  # (Phi P) Phi^T + Q
        for b in range(3):
            s = -dt * fp[a, b + 3]
            for c in range(3):
                s += fp[a, c] * th[c, b]
            p[6 * a + b] = s
            p[6 * a + b + 3] = fp[a, b + 3]
    q11 = nv2 * dt + nu2 * dt**3 / 3.0
    q12 = -nu2 * dt * dt / 2.0
    for j in range(3):
        p[7 * j] += q11
        p[6 * j + j + 3] += q12
        p[6 * (j + 3) + j] += q12
        p[7 * (j + 3)] += nu2 * dt
    for a in range(6):  # symmetric to rounding
        for b in range(a + 1, 6):
            s = 0.5 * (p[6 * a + b] + p[6 * b + a])
            p[6 * a + b] = s
            p[6 * b + a] = s
    h = stack_empty2(3, 3)
    r = stack_empty(3)
    an = math.sqrt(accel[0] ** 2 + accel[1] ** 2 + accel[2] ** 2)
    if use_acc and an > 1e-6:
        rm = stack_empty2(3, 3)
        R.quat_to_mat(q, rm)
        vx, vy, vz = rm[2, 0], rm[2, 1], rm[2, 2]  # R^T e_z
        r[0], r[1], r[2] = accel[0] / an - vx, accel[1] / an - vy, accel[2] / an - vz
        h[0, 0], h[0, 1], h[0, 2] = 0.0, -vz, vy
        h[1, 0], h[1, 1], h[1, 2] = vz, 0.0, -vx
        h[2, 0], h[2, 1], h[2, 2] = -vy, vx, 0.0
        _update(q, bias, p, h, r, ra)
    if use_att:
        qe = stack_empty(4)
        R.error_quat(q_meas, q, qe)  # q^-1 (x) q_meas
        sg = 2.0 if qe[0] >= 0.0 else -2.0
        for a in range(3):
            r[a] = sg * qe[1 + a]
            for b in range(3):
                h[a, b] = 1.0 if a == b else 0.0
        _update(q, bias, p, h, r, rq)
