"""Closed-form gains of the linearised ``hinf`` loop on one axis: the known answers.

Small angles (Y = -2 theta), one body axis with inertia J, the law u = b Y - a omega, output
z = [Y; omega; u] and disturbance d (both torques) [N m]:

* continuous time: J theta'' = -2 b theta - a theta' + d;
* sampled (what the simulator runs when the control period equals the physics step): the
  plant integrated exactly over each step h with u and d held (zero-order hold), the law fed
  a measurement ``latency_steps`` steps old.

The H-infinity norm (the L2 gain from zero state) of each is the peak over frequency of
|z / d|; the empirical worst-case search must approach it from below.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar

__all__ = ["discrete_axis_gain", "hinf_norm", "linear_axis_gain"]

F64 = NDArray[np.float64]


def linear_axis_gain(a: float, b: float, j: float, omega: ArrayLike) -> F64:
    """|z/d|(j omega) of one axis of the continuous linearised loop.

    Args:
        a: rate gain [N m s/rad].
        b: attitude gain [N m].
        j: axis inertia [kg m^2].
        omega: angular frequencies [rad/s].
    """
    w = np.asarray(omega, dtype=np.float64)
    s = 1j * w
    return np.sqrt(4.0 + w**2 + np.abs(2 * b + a * s) ** 2) / np.abs(j * s**2 + a * s + 2 * b)


def discrete_axis_gain(
    a: float, b: float, j: float, h: float, latency_steps: int, freq_hz: ArrayLike
) -> F64:
    """|z/d|(e^{i 2 pi f h}) of one axis of the sampled loop (ZOH, measurement latency).

    x_{k+1} = A x_k + B (u_k + d_k) with x = [theta, theta'], A = [[1, h], [0, 1]],
    B = [h^2 / (2 J), h / J] (exact for a double integrator under a held input),
    u_k = -[2 b, a] x_{k - latency}, z_k = [-2 theta_k, theta'_k, u_k].

    Args:
        a: rate gain [N m s/rad].
        b: attitude gain [N m].
        j: axis inertia [kg m^2].
        h: sample period (control period = physics step) [s].
        latency_steps: age of the measurement the law uses [steps] (0: none).
        freq_hz: frequencies [Hz] (below the Nyquist frequency 1 / (2 h)).
    """
    f = np.atleast_1d(np.asarray(freq_hz, dtype=np.float64))
    a_d = np.array([[1.0, h], [0.0, 1.0]])
    b_d = np.array([h * h / (2.0 * j), h / j])
    k = np.array([2.0 * b, a])
    out = np.empty(f.shape)
    for i, ff in enumerate(f):
        zz = np.exp(2j * np.pi * ff * h)
        delay = zz ** (-float(latency_steps))
        x = np.linalg.solve(zz * np.eye(2) - a_d + np.outer(b_d, k) * delay, b_d)
        u = -(k @ x) * delay
        out[i] = np.sqrt(4.0 * abs(x[0]) ** 2 + abs(x[1]) ** 2 + abs(u) ** 2)
    return out


def hinf_norm(
    gain: Callable[[F64], F64], f_lo: float, f_hi: float, n: int = 4000
) -> tuple[float, float]:
    """Peak of ``gain(f)`` over [f_lo, f_hi] [Hz]: a dense log grid, then a bounded refinement.

    Returns:
        (peak gain [-], frequency of the peak [Hz]).
    """
    f = np.logspace(np.log10(f_lo), np.log10(f_hi), n)
    g = np.asarray(gain(f))
    k = int(np.argmax(g))
    lo, hi = f[max(k - 1, 0)], f[min(k + 1, n - 1)]
    if hi > lo:
        res = minimize_scalar(
            lambda x: -float(np.asarray(gain(np.array([x])))[0]),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-9 * hi},
        )
        if -res.fun > g[k]:
            return float(-res.fun), float(res.x)
    return float(g[k]), float(f[k])
