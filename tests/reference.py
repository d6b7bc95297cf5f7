"""Independent reference: the corrected continuous test-stand equations integrated by scipy.

Nothing from quad_ctrl's simulation code is used: rotations come from scipy, the plant is
J_p omegadot = -omega x (J_p omega) + u + d, qdot = q (x) [0, omega] / 2, and the controllers are
written again from the paper-notes. Two controller timings are offered:

* ``sampled=True``: the testbed's documented timing (command computed every period from the
  state at the sample, or one physics step old with ``latency="one_step"``, held constant;
  observer discretised exactly for its pole);
* ``sampled=False``: the continuous-time laws (no sampling, no delay).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation


def _y(q_wxyz):
    r = Rotation.from_quat(q_wxyz[[1, 2, 3, 0]]).as_matrix()
    return np.array([r[1, 2] - r[2, 1], r[2, 0] - r[0, 2], r[0, 1] - r[1, 0]])


def _qdot(q, w):
    qw, qx, qy, qz = q
    ox, oy, oz = w
    return 0.5 * np.array(
        [
            -qx * ox - qy * oy - qz * oz,
            qw * ox + qy * oz - qz * oy,
            qw * oy - qx * oz + qz * ox,
            qw * oz + qx * oy - qy * ox,
        ]
    )


def initial(euler_zyx, euler_rates_zyx):
    psi, th, phi = euler_zyx
    q = Rotation.from_euler("ZYX", [psi, th, phi]).as_quat()  # xyzw, intrinsic Z-Y-X
    dpsi, dth, dphi = euler_rates_zyx
    w = np.array(
        [
            dphi - dpsi * np.sin(th),
            dth * np.cos(phi) + dpsi * np.sin(phi) * np.cos(th),
            dpsi * np.cos(phi) * np.cos(th) - dth * np.sin(phi),
        ]
    )
    return q[[3, 0, 1, 2]], w


def simulate(
    *,
    a,
    b,
    lam,
    j_nom,
    j_plant,
    d_of_t,
    q0,
    w0,
    duration,
    period,
    h,
    observer,
    sampled,
    latency="none",
):
    """Return times (control steps) and quaternions (w, x, y, z) of the reference run."""
    j_nom, j_plant = np.asarray(j_nom, float), np.asarray(j_plant, float)

    def plant(t, x, u):
        q, w = x[:4], x[4:7]
        wdot = (-np.cross(w, j_plant * w) + u + d_of_t(t)) / j_plant
        return np.concatenate([_qdot(q, w), wdot])

    if not sampled:

        def rhs(t, x):
            q, w, z = x[:4], x[4:7], x[7:10]
            dhat = z + lam * j_nom * w if observer else np.zeros(3)
            u = b * _y(q / np.linalg.norm(q)) - a * w - dhat
            zdot = (
                -lam * z - lam * (lam * j_nom * w - np.cross(w, j_nom * w) + u)
                if observer
                else np.zeros(3)
            )
            return np.concatenate([plant(t, x[:7], u), zdot])

        n = round(duration / period)
        ts = np.arange(n) * period
        z0 = -lam * j_nom * w0
        sol = solve_ivp(
            rhs,
            (0, ts[-1]),
            np.concatenate([q0, w0, z0]),
            t_eval=ts,
            rtol=1e-10,
            atol=1e-12,
            method="DOP853",
        )
        qs = sol.y[:4].T
        return ts, qs / np.linalg.norm(qs, axis=1, keepdims=True)

    nsub = round(period / h)
    n = round(duration / period)
    x = np.concatenate([q0, w0])
    meas = x.copy()  # the state one physics step old (at t = 0: the initial state)
    z = -lam * j_nom * w0
    w_prev, u_prev = None, np.zeros(3)
    ts, qs = [], []
    e = np.exp(-lam * period)
    for k in range(n):
        t = k * period
        if latency == "none":
            meas = x
        q_m, w_m = meas[:4] / np.linalg.norm(meas[:4]), meas[4:7]
        dhat = np.zeros(3)
        if observer:
            if w_prev is not None:
                f = lam * j_nom * w_prev - np.cross(w_prev, j_nom * w_prev) + u_prev
                z = e * z - (1 - e) * f
            dhat = z + lam * j_nom * w_m
            w_prev = w_m
        u = b * _y(q_m) - a * w_m - dhat
        ts.append(t)
        qs.append(x[:4] / np.linalg.norm(x[:4]))
        for s in range(nsub):
            ti = t + s * h
            d_i = d_of_t(ti)  # held over the physics step, as applied by the testbed
            held = u + d_i
            sol = solve_ivp(
                lambda tt, xx, held=held: np.concatenate(
                    [
                        _qdot(xx[:4], xx[4:7]),
                        (-np.cross(xx[4:7], j_plant * xx[4:7]) + held) / j_plant,
                    ]
                ),
                (ti, ti + h),
                x,
                rtol=1e-10,
                atol=1e-12,
                method="DOP853",
            )
            meas = x
            x = sol.y[:, -1]
        u_prev = u
    return np.array(ts), np.array(qs)
