"""The outer position loop: geometric control with the differential-flatness feed-forward.

Free flight around the attitude law under test (Lee, Leok and McClamroch 2010; the
feed-forward of Mellinger and Kumar 2011). Every vector is in the world frame (z up) unless its
name says ``body``. With e_p = p_ref - p and e_v = v_ref - v:

* desired force ``F = m (a_ref + g e3) + Kp e_p + Kd e_v + Ki int(e_p) dt`` [N] (per axis gains:
  x and y share ``*_xy``, z has ``*_z``); the integral is clamped so that
  ``|Ki int(e_p)| <= i_limit`` per axis; ``F_z >= 0.1 m g``; the horizontal part of F is scaled
  down so that the angle between F and e3 is at most ``tilt_max``;
* ``b3_ref = F / |F|``; ``b1c = (cos psi, sin psi, 0)``; ``b2_ref = unit(b3_ref x b1c)``;
  ``b1_ref = b2_ref x b3_ref``; ``R_ref = [b1_ref b2_ref b3_ref]``;
* collective thrust along the body z axis ``T = F . (R e3)`` [N] (R the measured attitude),
  floored at 0;
* ``omega_ref_body = vee(R_ref^T dR_ref/dt)`` and ``alpha_ref_body = d(omega_ref_body)/dt`` from
  the derivatives of the flat map with ``dF/dt = m j_ref`` and ``d2F/dt2 = m s_ref`` (jerk and
  snap of the reference) and the yaw rate and acceleration. The feedback terms' derivatives are
  left out (they would need the measured acceleration), so the rates are exact on the reference
  trajectory (zero tracking error) and a feed-forward elsewhere.

Gains are given as bandwidth omega_n [rad/s], damping zeta [-] and an integral rate k_i [1/s]
per axis group, scaled by the vehicle's nominal mass m: ``Kp = m omega_n^2``,
``Kd = 2 m zeta omega_n``, ``Ki = k_i Kp``. For a point mass with its attitude tracked
perfectly and Ki = 0, each axis error obeys ``e'' + 2 zeta omega_n e' + omega_n^2 e = 0``.

The altitude hold (``[altitude]``) is the z row of the same law with x and y free: the attitude
reference comes from the scenario, and the thrust is tilt-compensated with the measured
attitude, ``T = max(F_z, 0) / max(R_33, 0.5)``.

The kernels are numba ``@njit(cache=True)`` with scalar loops and small scratch arrays only, for
the compiled closed loop.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quad_ctrl.controllers.jit import kernel, stack_empty, stack_empty2

__all__ = [
    "G_LEN",
    "OUT_LEN",
    "altitude_control",
    "altitude_gains",
    "flat_attitude",
    "flat_attitude_track",
    "gains_from_bandwidth",
    "position_control",
    "position_gains",
    "rotmat_to_quat",
]

# --- gains vector layout: [kp_xy, kd_xy, ki_xy, kp_z, kd_z, ki_z, i_limit, tilt_max] -----------
G_KP_XY, G_KD_XY, G_KI_XY, G_KP_Z, G_KD_Z, G_KI_Z, G_ILIM, G_TILT, G_LEN = range(9)
# --- output layout: [thrust, quat_ref_wxyz (4), omega_ref_body (3), alpha_ref_body (3)] -------
O_THRUST, O_QUAT, O_OMEGA, O_ALPHA, OUT_LEN = 0, 1, 5, 8, 11

_FZ_MIN = 0.1  # floor of the vertical desired force, as a fraction of m g


def gains_from_bandwidth(
    mass: float, bandwidth: float, damping: float, integral: float
) -> tuple[float, float, float]:
    """(kp [N/m], kd [N s/m], ki [N/(m s)]) of one axis group from its bandwidth.

    Args:
        mass: nominal vehicle mass [kg].
        bandwidth: natural frequency omega_n [rad/s].
        damping: damping ratio zeta [-].
        integral: integral rate k_i [1/s] (Ki = k_i Kp; 0 disables the integral).
    """
    kp = mass * bandwidth * bandwidth
    return kp, 2.0 * mass * damping * bandwidth, integral * kp


def position_gains(cfg: Any, mass: float) -> np.ndarray:
    """The gains vector (G_LEN,) of :func:`position_control` from a ``[position]`` table.

    Args:
        cfg: an object with ``bandwidth_xy``, ``damping_xy``, ``integral_xy``, ``bandwidth_z``,
            ``damping_z``, ``integral_z``, ``i_limit`` [m/s^2] and ``tilt_max`` [rad]
            (:class:`quad_ctrl.scenario.Position`).
        mass: nominal vehicle mass [kg] (the controller's, not the plant's).

    Returns:
        [kp_xy, kd_xy, ki_xy, kp_z, kd_z, ki_z, i_limit [N], tilt_max [rad]].
    """
    g = np.empty(G_LEN)
    g[G_KP_XY], g[G_KD_XY], g[G_KI_XY] = gains_from_bandwidth(
        mass, cfg.bandwidth_xy, cfg.damping_xy, cfg.integral_xy
    )
    g[G_KP_Z], g[G_KD_Z], g[G_KI_Z] = gains_from_bandwidth(
        mass, cfg.bandwidth_z, cfg.damping_z, cfg.integral_z
    )
    g[G_ILIM] = mass * cfg.i_limit
    g[G_TILT] = cfg.tilt_max
    return g


def altitude_gains(cfg: Any, mass: float) -> np.ndarray:
    """The gains vector (G_LEN,) of :func:`altitude_control` from an ``[altitude]`` table.

    Args:
        cfg: an object with ``bandwidth``, ``damping``, ``integral`` and ``i_limit`` [m/s^2]
            (:class:`quad_ctrl.scenario.Altitude`).
        mass: nominal vehicle mass [kg].

    Returns:
        The z entries set from ``cfg``; x/y gains 0 and tilt_max pi/2 (unused by the hold).
    """
    g = np.zeros(G_LEN)
    g[G_KP_Z], g[G_KD_Z], g[G_KI_Z] = gains_from_bandwidth(
        mass, cfg.bandwidth, cfg.damping, cfg.integral
    )
    g[G_ILIM] = mass * cfg.i_limit
    g[G_TILT] = 0.5 * math.pi
    return g


# --- small vector helpers ---------------------------------------------------------------------


@kernel
def _cross(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """Out = a x b (out must not alias a or b)."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@kernel
def _dot(a: np.ndarray, b: np.ndarray) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def _unit_d2(
    v: np.ndarray, vd: np.ndarray, vdd: np.ndarray, u: np.ndarray, ud: np.ndarray, udd: np.ndarray
) -> None:
    """Unit vector u = v / |v| and its first two time derivatives from those of v.

    With n = |v|: n' = u.v', u' = (v' - u n') / n, n'' = u'.v' + u.v'',
    u'' = (v'' - 2 u' n' - u n'') / n.
    """
    n = math.sqrt(_dot(v, v))
    for k in range(3):
        u[k] = v[k] / n
    nd = _dot(u, vd)
    for k in range(3):
        ud[k] = (vd[k] - u[k] * nd) / n
    ndd = _dot(ud, vd) + _dot(u, vdd)
    for k in range(3):
        udd[k] = (vdd[k] - 2.0 * ud[k] * nd - u[k] * ndd) / n


@kernel
def rotmat_to_quat(r: np.ndarray, out: np.ndarray) -> None:
    """Unit quaternion (w, x, y, z), w >= 0, of rotation matrix ``r`` (Shepperd's method)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        w, x, y, z = (
            0.25 * s,
            (r[2, 1] - r[1, 2]) / s,
            (r[0, 2] - r[2, 0]) / s,
            (r[1, 0] - r[0, 1]) / s,
        )
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        w, x, y, z = (
            (r[2, 1] - r[1, 2]) / s,
            0.25 * s,
            (r[0, 1] + r[1, 0]) / s,
            (r[0, 2] + r[2, 0]) / s,
        )
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        w, x, y, z = (
            (r[0, 2] - r[2, 0]) / s,
            (r[0, 1] + r[1, 0]) / s,
            0.25 * s,
            (r[1, 2] + r[2, 1]) / s,
        )
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        w, x, y, z = (
            (r[1, 0] - r[0, 1]) / s,
            (r[0, 2] + r[2, 0]) / s,
            (r[1, 2] + r[2, 1]) / s,
            0.25 * s,
        )
    sg = 1.0 if w >= 0.0 else -1.0
    n = sg / math.sqrt(w * w + x * x + y * y + z * z)
    out[0], out[1], out[2], out[3] = w * n, x * n, y * n, z * n


@kernel
def flat_attitude(
    f_world: np.ndarray,
    fdot_world: np.ndarray,
    fddot_world: np.ndarray,
    yaw: float,
    yaw_rate: float,
    yaw_acc: float,
    out_quat_wxyz: np.ndarray,
    out_omega_body: np.ndarray,
    out_alpha_body: np.ndarray,
) -> None:
    """Attitude, body rate and body angular acceleration of the flat map (force, yaw).

    b3 = F / |F|, b2 = unit(b3 x b1c) with b1c = (cos psi, sin psi, 0), b1 = b2 x b3;
    omega = (b3 . b2', b1 . b3', b2 . b1') (the vee of R^T R') and alpha = omega', from the
    first and second derivatives of F and psi. Singular only for a horizontal F.

    Args:
        f_world: (3,) desired force (any positive scale) [N].
        fdot_world: (3,) its time derivative [N/s].
        fddot_world: (3,) its second time derivative [N/s^2].
        yaw: heading psi [rad].
        yaw_rate: heading rate [rad/s].
        yaw_acc: heading acceleration [rad/s^2].
        out_quat_wxyz: (4,) R_ref as a quaternion (written).
        out_omega_body: (3,) reference body rate [rad/s] (written).
        out_alpha_body: (3,) reference body angular acceleration [rad/s^2] (written).
    """
    b3 = stack_empty(3)
    b3d = stack_empty(3)
    b3dd = stack_empty(3)
    _unit_d2(f_world, fdot_world, fddot_world, b3, b3d, b3dd)
    c, s = math.cos(yaw), math.sin(yaw)
    c1 = stack_empty(3)
    c1d = stack_empty(3)
    c1dd = stack_empty(3)
    c1[0], c1[1], c1[2] = c, s, 0.0
    c1d[0], c1d[1], c1d[2] = -s * yaw_rate, c * yaw_rate, 0.0
    c1dd[0] = -s * yaw_acc - c * yaw_rate * yaw_rate
    c1dd[1] = c * yaw_acc - s * yaw_rate * yaw_rate
    c1dd[2] = 0.0
    # v2 = b3 x b1c and its derivatives
    v2 = stack_empty(3)
    v2d = stack_empty(3)
    v2dd = stack_empty(3)
    tmp = stack_empty(3)
    _cross(b3, c1, v2)
    _cross(b3d, c1, v2d)
    _cross(b3, c1d, tmp)
    for k in range(3):
        v2d[k] += tmp[k]
    _cross(b3dd, c1, v2dd)
    _cross(b3d, c1d, tmp)
    for k in range(3):
        v2dd[k] += 2.0 * tmp[k]
    _cross(b3, c1dd, tmp)
    for k in range(3):
        v2dd[k] += tmp[k]
    b2 = stack_empty(3)
    b2d = stack_empty(3)
    b2dd = stack_empty(3)
    _unit_d2(v2, v2d, v2dd, b2, b2d, b2dd)
    # b1 = b2 x b3 and its derivatives
    b1 = stack_empty(3)
    b1d = stack_empty(3)
    b1dd = stack_empty(3)
    _cross(b2, b3, b1)
    _cross(b2d, b3, b1d)
    _cross(b2, b3d, tmp)
    for k in range(3):
        b1d[k] += tmp[k]
    _cross(b2dd, b3, b1dd)
    _cross(b2d, b3d, tmp)
    for k in range(3):
        b1dd[k] += 2.0 * tmp[k]
    _cross(b2, b3dd, tmp)
    for k in range(3):
        b1dd[k] += tmp[k]
    r = stack_empty2(3, 3)
    for k in range(3):
        r[k, 0] = b1[k]
        r[k, 1] = b2[k]
        r[k, 2] = b3[k]
    rotmat_to_quat(r, out_quat_wxyz)
    out_omega_body[0] = _dot(b3, b2d)
    out_omega_body[1] = _dot(b1, b3d)
    out_omega_body[2] = _dot(b2, b1d)
    out_alpha_body[0] = _dot(b3d, b2d) + _dot(b3, b2dd)
    out_alpha_body[1] = _dot(b1d, b3d) + _dot(b1, b3dd)
    out_alpha_body[2] = _dot(b2d, b1d) + _dot(b2, b1dd)


@kernel
def _integrate(
    int_state: np.ndarray, k: int, err: float, ki: float, ilim: float, dt: float
) -> None:
    """Integrate: int += err dt, clamped so that |ki int| <= ilim (anti-windup)."""
    v = int_state[k] + err * dt
    if ki > 0.0:
        cap = ilim / ki
        v = min(max(v, -cap), cap)
    int_state[k] = v


@kernel
def position_control(
    pos_world: np.ndarray,
    vel_world: np.ndarray,
    quat_wxyz: np.ndarray,
    pos_ref: np.ndarray,
    vel_ref: np.ndarray,
    acc_ref: np.ndarray,
    jerk_ref: np.ndarray,
    snap_ref: np.ndarray,
    yaw_ref: float,
    yaw_rate_ref: float,
    yaw_acc_ref: float,
    mass: float,
    g: float,
    gains: np.ndarray,
    int_state: np.ndarray,
    dt: float,
    out: np.ndarray,
) -> bool:
    """One update of the geometric position loop (module docstring for the equations).

    Args:
        pos_world: (3,) measured position [m].
        vel_world: (3,) measured velocity [m/s].
        quat_wxyz: (4,) attitude the controller sees (thrust T = F . R e3).
        pos_ref: (3,) reference position [m].
        vel_ref: (3,) reference velocity [m/s].
        acc_ref: (3,) reference acceleration [m/s^2].
        jerk_ref: (3,) reference jerk [m/s^3].
        snap_ref: (3,) reference snap [m/s^4].
        yaw_ref: reference heading [rad].
        yaw_rate_ref: its rate [rad/s].
        yaw_acc_ref: its acceleration [rad/s^2].
        mass: nominal mass [kg].
        g: gravity [m/s^2].
        gains: (G_LEN,) from :func:`position_gains`.
        int_state: (3,) integral of the position error [m s] (updated in place).
        dt: control period [s].
        out: (OUT_LEN,) [thrust [N], quat_ref_wxyz (4), omega_ref_body (3) [rad/s],
            alpha_ref_body (3) [rad/s^2]] (written).

    Returns:
        True if the tilt limit or the vertical-force floor cut the desired force.
    """
    f = stack_empty(3)
    for k in range(3):
        xy = k < 2
        kp = gains[G_KP_XY] if xy else gains[G_KP_Z]
        kd = gains[G_KD_XY] if xy else gains[G_KD_Z]
        ki = gains[G_KI_XY] if xy else gains[G_KI_Z]
        e = pos_ref[k] - pos_world[k]
        _integrate(int_state, k, e, ki, gains[G_ILIM], dt)
        f[k] = mass * acc_ref[k] + kp * e + kd * (vel_ref[k] - vel_world[k]) + ki * int_state[k]
    f[2] += mass * g
    limited = False
    fz_min = _FZ_MIN * mass * g
    if f[2] < fz_min:
        f[2] = fz_min
        limited = True
    h = math.sqrt(f[0] * f[0] + f[1] * f[1])
    h_max = f[2] * math.tan(gains[G_TILT])
    if h > h_max:
        sc = h_max / h
        f[0] *= sc
        f[1] *= sc
        limited = True
    fd = stack_empty(3)
    fdd = stack_empty(3)
    for k in range(3):
        fd[k] = mass * jerk_ref[k]
        fdd[k] = mass * snap_ref[k]
    flat_attitude(
        f,
        fd,
        fdd,
        yaw_ref,
        yaw_rate_ref,
        yaw_acc_ref,
        out[O_QUAT : O_QUAT + 4],
        out[O_OMEGA : O_OMEGA + 3],
        out[O_ALPHA : O_ALPHA + 3],
    )
    # body z axis of the measured attitude: third column of R(q)
    n = math.sqrt(quat_wxyz[0] ** 2 + quat_wxyz[1] ** 2 + quat_wxyz[2] ** 2 + quat_wxyz[3] ** 2)
    w, x, y, z = quat_wxyz[0] / n, quat_wxyz[1] / n, quat_wxyz[2] / n, quat_wxyz[3] / n
    e3x = 2.0 * (x * z + w * y)
    e3y = 2.0 * (y * z - w * x)
    e3z = 1.0 - 2.0 * (x * x + y * y)
    out[O_THRUST] = max(f[0] * e3x + f[1] * e3y + f[2] * e3z, 0.0)
    return limited


@kernel
def altitude_control(
    z_world: float,
    vz_world: float,
    quat_wxyz: np.ndarray,
    z_ref: float,
    vz_ref: float,
    az_ref: float,
    mass: float,
    g: float,
    gains: np.ndarray,
    int_state: np.ndarray,
    dt: float,
) -> float:
    """Collective thrust [N] of the altitude hold: the z row of :func:`position_control`.

    F_z = m (g + az_ref) + Kp_z e_z + Kd_z (vz_ref - vz) + Ki_z int(e_z), e_z = z_ref - z;
    T = max(F_z, 0) / max(R_33, 0.5), R the attitude the controller sees (tilt compensation).
    With az_ref = vz_ref = 0 and no integral clamp this is the hold the loop had before.

    Args:
        z_world: height [m].
        vz_world: vertical velocity [m/s].
        quat_wxyz: (4,) attitude the controller sees.
        z_ref: reference height [m].
        vz_ref: its rate [m/s].
        az_ref: its acceleration [m/s^2].
        mass: nominal mass [kg].
        g: gravity [m/s^2].
        gains: (G_LEN,) from :func:`altitude_gains` (z entries and i_limit used).
        int_state: (1,) or more: entry 0 is the integral of e_z [m s] (updated in place).
        dt: control period [s].
    """
    ez = z_ref - z_world
    _integrate(int_state, 0, ez, gains[G_KI_Z], gains[G_ILIM], dt)
    fz = (
        mass * (g + az_ref)
        + gains[G_KP_Z] * ez
        + gains[G_KD_Z] * (vz_ref - vz_world)
        + gains[G_KI_Z] * int_state[0]
    )
    n2 = quat_wxyz[0] ** 2 + quat_wxyz[1] ** 2 + quat_wxyz[2] ** 2 + quat_wxyz[3] ** 2
    r33 = 1.0 - 2.0 * (quat_wxyz[1] ** 2 + quat_wxyz[2] ** 2) / n2
    return max(fz, 0.0) / max(r33, 0.5)


@kernel
def flat_attitude_track(
    acc_world: np.ndarray,
    jerk_world: np.ndarray,
    snap_world: np.ndarray,
    yaw: np.ndarray,
    yaw_rate: np.ndarray,
    yaw_acc: np.ndarray,
    g: float,
    out_quat_wxyz: np.ndarray,
    out_omega_body: np.ndarray,
    out_alpha_body: np.ndarray,
) -> None:
    """:func:`flat_attitude` of a trajectory (N rows): the attitude a point on it needs.

    F / m = a + g e3 (independent of the mass), dF/dt / m = j, d2F/dt2 / m = s.

    Args:
        acc_world: (N, 3) acceleration [m/s^2].
        jerk_world: (N, 3) jerk [m/s^3].
        snap_world: (N, 3) snap [m/s^4].
        yaw: (N,) heading [rad].
        yaw_rate: (N,) [rad/s].
        yaw_acc: (N,) [rad/s^2].
        g: gravity [m/s^2].
        out_quat_wxyz: (N, 4) attitude (written).
        out_omega_body: (N, 3) body rate [rad/s] (written).
        out_alpha_body: (N, 3) body angular acceleration [rad/s^2] (written).
    """
    f = stack_empty(3)
    for i in range(acc_world.shape[0]):
        f[0] = acc_world[i, 0]
        f[1] = acc_world[i, 1]
        f[2] = acc_world[i, 2] + g
        flat_attitude(
            f,
            jerk_world[i],
            snap_world[i],
            yaw[i],
            yaw_rate[i],
            yaw_acc[i],
            out_quat_wxyz[i],
            out_omega_body[i],
            out_alpha_body[i],
        )
