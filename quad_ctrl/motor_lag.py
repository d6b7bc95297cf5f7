"""Exact discrete first-order motor lag, stepped by the loop at the physics rate.

A rotor force f follows its command u through tau f' = u - f. With u held over a physics step
of length h (zero-order hold), the exact solution over the step is

    f_{k+1} = e f_k + (1 - e) u_k,   e = exp(-h / tau),

whatever integrator MuJoCo uses for the rest of the state (its own activation dynamics under
RK4 give an effective tau of 20.5 ms for 20 ms). A transport delay acts before the lag: u_k is
the command issued ``delay`` earlier. tau = 0 means no lag (e = 0, f = u).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["lag_coefficients", "lag_step", "lag_step_all"]


def lag_coefficients(h: float, tau: float) -> tuple[float, float]:
    """(e, 1 - e) with e = exp(-h / tau) for physics step h [s] and time constant tau [s].

    Raises:
        ValueError: if h <= 0 or tau < 0.
    """
    if not h > 0.0:
        raise ValueError(f"physics step h must be > 0 s (got {h})")
    if not tau >= 0.0:
        raise ValueError(f"time constant tau must be >= 0 s (got {tau})")
    if tau == 0.0:
        return 0.0, 1.0
    e = math.exp(-h / tau)
    return e, -math.expm1(-h / tau)


@numba.njit(cache=True)
def lag_step(f_prev: float, u: float, e: float) -> float:
    """Force after one step: e f_prev + (1 - e) u [N] (u held over the step)."""
    return e * f_prev + (1.0 - e) * u


@numba.njit(cache=True)
def lag_step_all(f: np.ndarray, u: np.ndarray, e: np.ndarray) -> None:
    """:func:`lag_step` for every rotor, in place on ``f`` (per-rotor ``e``)."""
    for i in range(f.shape[0]):
        f[i] = e[i] * f[i] + (1.0 - e[i]) * u[i]
