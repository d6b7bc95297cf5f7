"""The loop linearised about hover (law + rigid body) and its H-infinity norm (python-control).

Operating point: the reference attitude, zero body rate, zero disturbance. To first order the
attitude error is the rotation vector theta (Y = -2 theta, e_R = theta), theta' = omega, and
the rigid body is J_plant omega' = u + d (the gyroscopic term is second order). The built-in
laws linearise to (per axis, body frame):

* ``hinf``: u = b Y - a omega = -2 b theta - a omega;
* ``composite``: u = -2 b theta - a omega - dhat with the observer dhat' = -lambda dhat
  - lambda u + lambda J_nom omega' (from dhat = z + lambda J_nom omega and eq. (11));
* ``geometric``: u = -k_R theta - k_Omega omega (e_R = 2 w v = theta to first order);
* ``pid``: u = -(kp theta + ki int theta + kd omega) (the clamp is inactive near hover);
* ``lqr``: u = -K [theta; omega].

Input d (3) [N m], output z = [Y; omega; u] (9), the same signals as the L2-gain search.
The H-infinity norm is the peak over frequency of the largest singular value of the transfer
matrix, computed by ``control.linfnorm`` (SLICOT ab13dd through slycot); for the continuous
model it is the L2 gain of the linearised loop from zero state. ``sampled_system`` is the same
loop as the simulator runs it when the control period equals the physics step h: the plant
integrated exactly over each step with u and d held (zero-order hold), the law fed a
measurement ``latency`` steps old. Rotor lag, mixer, saturation, sensor noise and the
estimator are not in either model.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["continuous_system", "hinf_of", "law_matrices", "sampled_system"]

F64 = NDArray[np.float64]

#: laws with an analytic linearisation here (plugins: none)
LINEARISED_LAWS = ("hinf", "composite", "geometric", "pid", "lqr")


def law_matrices(name: str, params: Any) -> tuple[F64, F64, F64, F64, F64] | None:
    """The linearised law of ``name`` (per the module docstring), or None without one.

    Returns:
        (K (3, 6 + n_c), A_c, B_x, B_u, B_w) with u = -K [theta; omega; x_c] and the law's own
        state x_c (n_c: 3 for ``composite``'s dhat and ``pid``'s integral, else 0) obeying
        x_c' = A_c x_c + B_x [theta; omega] + B_u u + B_w omega'.
    """
    eye = np.eye(3)
    if name in ("hinf", "composite"):
        kx = np.hstack([2.0 * params.b * eye, params.a * eye])
    elif name == "geometric":
        kx = np.hstack([params.k_R * eye, params.k_Omega * eye])
    elif name == "pid":
        kx = np.hstack([np.diag(params.kp), np.diag(params.kd)])
    elif name == "lqr":
        from quad_ctrl.controllers.laws.lqr import lqr_gain

        kx = np.asarray(lqr_gain(params), dtype=np.float64)
    else:
        return None
    z3 = np.zeros((3, 3))
    if name == "composite":  # xc = dhat
        lam = float(params.lambda_)
        jn = np.diag(np.asarray(params.inertia_nominal, dtype=np.float64))
        return (
            np.hstack([kx, eye]),
            -lam * eye,
            np.zeros((3, 6)),
            -lam * eye,
            lam * jn,
        )
    if name == "pid":  # xc = int theta
        return (
            np.hstack([kx, np.diag(params.ki)]),
            z3,
            np.hstack([eye, z3]),
            z3,
            z3,
        )
    return kx, np.zeros((0, 0)), np.zeros((0, 6)), np.zeros((0, 3)), np.zeros((0, 3))


def _open_loop(j_plant: ArrayLike) -> tuple[F64, F64]:
    """Rigid body x = [theta; omega]: x' = A x + B (u + d)."""
    jinv = np.diag(1.0 / np.asarray(j_plant, dtype=np.float64))
    a = np.zeros((6, 6))
    a[:3, 3:] = np.eye(3)
    b = np.vstack([np.zeros((3, 3)), jinv])
    return a, b


def continuous_system(name: str, params: Any, j_plant: ArrayLike) -> Any:
    """The continuous linearised loop d -> z = [Y; omega; u] (a ``control.StateSpace``).

    None for a law without an analytic linearisation (plugins).
    """
    import control

    law = law_matrices(name, params)
    if law is None:
        return None
    k, ac, bx, bu, bw = law
    a0, b0 = _open_loop(j_plant)
    nc = ac.shape[0]
    # u = -k [x; xc]; x' = a0 x + b0 (u + d); xc' = ac xc + bx x + bu u + bw omega'
    kx, kc = k[:, :6], k[:, 6:]
    n = 6 + nc
    a_cl = np.zeros((n, n))
    b_cl = np.zeros((n, 3))
    a_cl[:6, :6] = a0 - b0 @ kx
    a_cl[:6, 6:] = -b0 @ kc
    b_cl[:6] = b0
    if nc:
        w_dot_x = (a0 - b0 @ kx)[3:]  # omega' = rows 3..5 of x'
        w_dot_c = (-b0 @ kc)[3:]
        w_dot_d = b0[3:]
        a_cl[6:, :6] = bx - bu @ kx + bw @ w_dot_x
        a_cl[6:, 6:] = ac - bu @ kc + bw @ w_dot_c
        b_cl[6:] = bw @ w_dot_d
    c_cl = np.zeros((9, n))
    c_cl[0:3, 0:3] = -2.0 * np.eye(3)  # Y = -2 theta
    c_cl[3:6, 3:6] = np.eye(3)
    c_cl[6:9] = -k
    return control.ss(a_cl, b_cl, c_cl, np.zeros((9, 3)))


def sampled_system(name: str, params: Any, j_plant: ArrayLike, h: float, latency: int) -> Any:
    """The loop sampled at ``h`` [s] with ZOH of u and d and a ``latency``-step-old measurement.

    Static laws (``hinf``, ``geometric``, ``lqr``) only; None for the others (their discrete
    state updates are the controller's own and are not modelled here).
    """
    import control
    from scipy.linalg import expm

    if name not in ("hinf", "geometric", "lqr"):
        return None
    law = law_matrices(name, params)
    assert law is not None
    k = law[0]
    a0, b0 = _open_loop(j_plant)
    blk = np.zeros((9, 9))
    blk[:6, :6], blk[:6, 6:] = a0 * h, b0 * h
    e = expm(blk)
    ad, bd = e[:6, :6], e[:6, 6:]
    lat = int(latency)
    n = 6 * (lat + 1)  # [x_k; x_{k-1}; ...; x_{k-lat}]
    a_cl = np.zeros((n, n))
    b_cl = np.zeros((n, 3))
    a_cl[:6, :6] = ad
    a_cl[:6, 6 * lat : 6 * lat + 6] += -bd @ k
    b_cl[:6] = bd
    for i in range(1, lat + 1):
        a_cl[6 * i : 6 * i + 6, 6 * (i - 1) : 6 * i] = np.eye(6)
    c_cl = np.zeros((9, n))
    c_cl[0:3, 0:3] = -2.0 * np.eye(3)
    c_cl[3:6, 3:6] = np.eye(3)
    c_cl[6:9, 6 * lat : 6 * lat + 6] = -k
    return control.ss(a_cl, b_cl, c_cl, np.zeros((9, 3)), h)


def hinf_of(sys: Any) -> tuple[float, float]:
    """(H-infinity norm [-], frequency of the peak [Hz]) of a stable ``control.StateSpace``.

    ``control.linfnorm`` (SLICOT ab13dd) returns the peak and its angular frequency [rad/s];
    an unstable loop has no finite L2 gain: (inf, nan).
    """
    import control

    poles = control.poles(sys)
    stable = np.all(np.abs(poles) < 1.0) if sys.isdtime() else np.all(poles.real < 0.0)
    if not stable:
        return math.inf, math.nan
    gpeak, fpeak = control.linfnorm(sys)
    return float(gpeak), float(fpeak) / (2.0 * math.pi)
