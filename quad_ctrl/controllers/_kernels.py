"""Compiled (numba) kernels of the loop that are not laws: the mixers and the attitude filter.

The one implementation of the mixers (:func:`mix`, :func:`mix_prioritized`) and of the
complementary filter (:func:`cf_update`); the numpy-facing mixer and the closed loop
(:mod:`quad_ctrl.sim.kernel`) call them. Scalar loops, no allocation per call. The built-in laws
live in :mod:`quad_ctrl.controllers.laws` (one module each); the rotation kernels are public in
:mod:`quad_ctrl.controllers.rotation_kernels` (every module imports them from there).
"""

from __future__ import annotations

import math

import numpy as np

from quad_ctrl.controllers.jit import kernel, stack_empty, stack_empty2

# the complementary filter's rotations (the public rotation kernels)
from quad_ctrl.controllers.rotation_kernels import (
    error_quat,
    quat_mul_into,
    quat_to_mat,
    rotvec_to_quat,
)

#: the largest rotor count of the compiled mixers (their stack scratch)
MAX_ROTORS = 8

_BIG = 1e12  # requests beyond this are saturated anyway; clamping first avoids inf - inf


@kernel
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
    req = stack_empty(4)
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


@kernel
def _fit_scale(base: np.ndarray, extra: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Largest s in [0, 1] with lo <= base + s extra <= hi (base already within limits)."""
    s = 1.0
    for i in range(base.shape[0]):
        if extra[i] > 0.0:
            room = hi[i] - base[i]
            if extra[i] * s > room:
                s = max(0.0, room / extra[i])
        elif extra[i] < 0.0:
            room = lo[i] - base[i]
            if extra[i] * s < room:
                s = max(0.0, room / extra[i])
    return s


@kernel
def mix_prioritized(
    thrust: float,
    tau: np.ndarray,
    alloc_inv: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    out_f: np.ndarray,
) -> bool:
    """Saturation-aware allocation: roll and pitch first, then yaw, then collective thrust.

    1. f_rp = A^+ [0, tau_x, tau_y, 0]; if its spread exceeds the rotor range it is scaled down.
    2. The collective is placed so that T is met if possible, otherwise shifted (within limits)
       so that the roll/pitch part fits: roll/pitch wins over thrust.
    3. Yaw A^+ [0, 0, 0, tau_z] is added with the largest scale that fits: yaw gives way first.
    Output is always finite and within [lo, hi] for any finite request; returns True if any part
    of the request was not met.
    """
    n = out_f.shape[0]
    t = min(max(thrust, -_BIG), _BIG)
    tx = min(max(tau[0], -_BIG), _BIG)
    ty = min(max(tau[1], -_BIG), _BIG)
    tz = min(max(tau[2], -_BIG), _BIG)
    if n > MAX_ROTORS:
        raise ValueError("mix_prioritized: more than MAX_ROTORS rotors")
    f_rp = stack_empty(8)  # MAX_ROTORS
    f_t = stack_empty(8)
    f_y = stack_empty(8)
    for i in range(n):
        f_rp[i] = alloc_inv[i, 1] * tx + alloc_inv[i, 2] * ty
        f_t[i] = alloc_inv[i, 0] * t
        f_y[i] = alloc_inv[i, 3] * tz
    sat = False
    # 1. roll/pitch spread must fit the tightest rotor range
    span = np.inf
    for i in range(n):
        span = min(span, hi[i] - lo[i])
    rp_max, rp_min = -np.inf, np.inf
    for i in range(n):
        rp_max = max(rp_max, f_rp[i])
        rp_min = min(rp_min, f_rp[i])
    spread = rp_max - rp_min
    if spread > span:
        k = span / spread
        for i in range(n):
            f_rp[i] *= k
        sat = True
    # 2. collective: the offset c added to every rotor (f = f_t + f_rp + shift), keep within limits
    shift_lo, shift_hi = -np.inf, np.inf
    for i in range(n):
        base = f_t[i] + f_rp[i]
        shift_lo = max(shift_lo, lo[i] - base)
        shift_hi = min(shift_hi, hi[i] - base)
    shift = 0.0
    if shift_lo > 0.0:
        shift = shift_lo
    elif shift_hi < 0.0:
        shift = shift_hi
    if shift_lo > shift_hi:  # cannot happen after step 1 for equal thrust columns; be safe
        shift = 0.5 * (shift_lo + shift_hi)
    if shift != 0.0:
        sat = True
    for i in range(n):
        out_f[i] = min(max(f_t[i] + f_rp[i] + shift, lo[i]), hi[i])
    # 3. yaw with the largest scale that fits
    s = _fit_scale(out_f, f_y, lo, hi)
    if s < 1.0:
        sat = True
    for i in range(n):
        out_f[i] = min(max(out_f[i] + s * f_y[i], lo[i]), hi[i])
    return sat


@kernel
def cf_update(
    q_est: np.ndarray,
    gyro: np.ndarray,
    accel: np.ndarray,
    q_meas: np.ndarray,
    dt: float,
    k_acc: float,
    k_head: float,
    bias: np.ndarray,
    k_bias: float,
) -> None:
    """Explicit complementary filter on SO(3) (Mahony et al. 2008), in place on ``q_est``.

    omega_c = k_acc (a_m x v_hat) + 2 k_att sgn(w) vec(q_est^-1 q_meas), where v_hat =
    R_est^T e_z is the predicted direction of the specific force when it is gravity (at rest, on
    the test stand), a_m the normalised accelerometer reading, and q_meas the attitude sensor
    (a motion-capture or vision aid); q_est <- q_est * exp((gyro - b_hat + omega_c) dt / 2).
    The gyro-bias estimate ``bias`` (b_hat [rad/s], in place) is Mahony's integral term,
    b_hat' = -k_bias omega_c (explicit Euler over dt): the constant attitude error |b| / k of a
    biased gyro goes to zero. For small errors each axis is s^2 + k s + k k_bias (k the axis's
    aid gain): critically damped at k_bias = k / 4. Gains [1/s]; 0 disables an aid (k_bias = 0:
    no bias estimate). In free flight a multirotor's accelerometer measures thrust, not
    gravity, so its tilt aid misleads: use k_acc = 0 there.
    """
    r = stack_empty2(3, 3)
    quat_to_mat(q_est, r)
    wc0, wc1, wc2 = 0.0, 0.0, 0.0
    an = math.sqrt(accel[0] ** 2 + accel[1] ** 2 + accel[2] ** 2)
    if k_acc > 0.0 and an > 1e-6:
        ax, ay, az = accel[0] / an, accel[1] / an, accel[2] / an
        vx, vy, vz = r[2, 0], r[2, 1], r[2, 2]  # R^T e_z
        wc0 += k_acc * (ay * vz - az * vy)
        wc1 += k_acc * (az * vx - ax * vz)
        wc2 += k_acc * (ax * vy - ay * vx)
    if k_head > 0.0:
        # attitude-sensor aid (motion capture / vision): rotate towards q_meas,
        # omega_c += 2 k sgn(w) vec(q_est^-1 q_meas)
        qe = stack_empty(4)
        error_quat(q_meas, q_est, qe)
        sg = 1.0 if qe[0] >= 0.0 else -1.0
        wc0 += 2.0 * k_head * sg * qe[1]
        wc1 += 2.0 * k_head * sg * qe[2]
        wc2 += 2.0 * k_head * sg * qe[3]
    b0, b1, b2 = bias[0], bias[1], bias[2]
    if k_bias > 0.0:
        bias[0] = b0 - k_bias * wc0 * dt
        bias[1] = b1 - k_bias * wc1 * dt
        bias[2] = b2 - k_bias * wc2 * dt
    dq = stack_empty(4)
    rotvec_to_quat(
        (gyro[0] - b0 + wc0) * dt, (gyro[1] - b1 + wc1) * dt, (gyro[2] - b2 + wc2) * dt, dq
    )
    out = stack_empty(4)
    quat_mul_into(q_est, dq, out)
    n = math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
    for j in range(4):
        q_est[j] = out[j] / n
