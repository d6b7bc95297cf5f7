"""What tuned or raw gains achieve: per-axis frequency and damping, the LQR gain, the ZOH bound.

Split from :mod:`quad_ctrl.controllers.tuning` (which re-exports :func:`achieved` and
:func:`zoh_bound`); every computation here tolerates extreme gains (None, or a LinAlgError the
callers catch, instead of a RuntimeWarning).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from quad_ctrl.errors import ConfigError
from quad_ctrl.solve_cache import ExactCache, solve_clean

__all__ = ["achieved", "care_gain", "rate_gains", "zoh_bound"]


def _jsonable(v: Any) -> Any:
    """A number, or a tuple/list of numbers, as JSON floats (for the records of resolved terms)."""
    return [float(x) for x in v] if isinstance(v, tuple | list) else float(v)


Where = Callable[[str], str]


def achieved(name: str, body: dict[str, Any], j: np.ndarray) -> dict[str, Any] | None:
    """Natural frequency [rad/s] and damping [-] per axis of the small-angle loop on ``j``."""
    try:
        if name in ("hinf", "composite"):
            k = np.full(3, 2.0 * float(body["b"]))
            c = np.full(3, float(body["a"]))
        elif name == "geometric":
            k = np.full(3, float(body["k_R"]))
            c = np.full(3, float(body["k_Omega"]))
        elif name == "pid":
            k = np.asarray(body["kp"], dtype=float)
            c = np.asarray(body["kd"], dtype=float)
        elif name == "lqr":
            gain = _lqr_gain(body, j)
            k, c = np.diag(gain[:, :3]), np.diag(gain[:, 3:])
        else:
            return None
    except (KeyError, TypeError, ValueError, np.linalg.LinAlgError):
        return None  # the parameter class reports the bad gains
    if k.shape != (3,) or c.shape != (3,) or not (np.all(k > 0) and np.all(c > 0)):
        return None
    with np.errstate(all="ignore"):  # extreme gains: not reported rather than inf
        wn = np.sqrt(k / j)
        zeta = c / (2.0 * np.sqrt(k * j))
    if not (np.all(np.isfinite(wn)) and np.all(np.isfinite(zeta))):
        return None
    return {
        ax: {"bandwidth": float(wn[i]), "damping": float(zeta[i])} for i, ax in enumerate("xyz")
    }


def _lqr_gain(body: dict[str, Any], j: np.ndarray) -> np.ndarray:
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)  # extreme weights: checked below
        gain = care_gain(j, body["q_att"], body["q_rate"], body["r"])
    if not np.all(np.isfinite(gain)):
        raise np.linalg.LinAlgError("the Riccati solution is not finite")
    return gain


#: solved Riccati problems by their exact input bits (:func:`care_gain`), in memory only
_CARE = ExactCache("care_gain", b"")


def care_gain(j: Any, q_att: Any, q_rate: Any, r: Any) -> np.ndarray:
    """The hover LQR gain K (3 x 6) = R^-1 B^T P, P from scipy's CARE, solved once per input.

    The linearisation theta' = omega, J omega' = u (A = [[0, I], [0, 0]], B = [0; J^-1]),
    Q = diag(q_att, q_rate), R = diag(r); ``j`` the diagonal inertia [kg m^2]. Each distinct
    problem (keyed on the exact bits of its 12 numbers) is solved once per process: a solve
    that raised no warning, no floating-point event and no error is kept and a copy of it
    returned later; any other is solved again on every call under the caller's own warning
    and ``np.errstate`` settings, so a cached answer is exactly what a fresh solve gives
    (:mod:`quad_ctrl.solve_cache`).
    """
    vals = np.asarray([*j, *q_att, *q_rate, *r], dtype=float)
    if vals.shape != (12,):
        raise ValueError(f"care_gain: 3 inertias and 9 weights, got {vals.size} numbers")
    key = _CARE.key(vals)
    hit = _CARE.get(key)
    if hit is not None:
        return hit
    gain = solve_clean(lambda: _solve_care(vals))
    if gain is None:
        return _solve_care(vals)  # as a fresh solve: its warnings, errors and errstate
    _CARE.put(key, gain)
    return gain.copy()


def _solve_care(vals: np.ndarray) -> np.ndarray:
    import scipy.linalg

    j, q_att, q_rate, r = vals[0:3], vals[3:6], vals[6:9], vals[9:12]
    a = np.zeros((6, 6))
    a[0:3, 3:6] = np.eye(3)
    b = np.zeros((6, 3))
    b[3:6, :] = np.diag(1.0 / j)
    q = np.diag([*q_att, *q_rate])
    rm = np.diag(r)
    pm = scipy.linalg.solve_continuous_are(a, b, q, rm)
    return np.linalg.solve(rm, b.T @ pm)


def rate_gains(name: str, body: dict[str, Any]) -> tuple[np.ndarray, str] | None:
    """The rate gains c_j per axis [N m s/rad] of a law's raw table and the key that sets them.

    None for a law without one, or gains the parameter class will refuse.
    """
    from quad_ctrl.controllers.tuning import _DEFAULT_J

    j_nom = np.asarray(body.get("inertia_nominal", _DEFAULT_J.get(name, (1, 1, 1))), dtype=float)
    try:
        if name in ("hinf", "composite"):
            c, key = np.full(3, float(body["a"])), "a"
        elif name == "geometric":
            c, key = np.full(3, float(body["k_Omega"])), "k_Omega"
        elif name == "pid":
            c, key = np.asarray(body["kd"], dtype=float), "kd"
        elif name == "lqr":
            c, key = np.diag(_lqr_gain(body, j_nom)[:, 3:]), "q_rate"
        else:
            return None
    except (KeyError, TypeError, ValueError, np.linalg.LinAlgError):
        return None
    if c.shape != (3,) or not np.all(c > 0) or not np.all(np.isfinite(c)):
        return None
    return c, key


def zoh_bound(
    name: str, body: dict[str, Any], j_plant: np.ndarray
) -> tuple[np.ndarray, np.ndarray, str] | None:
    """Largest stable control period per axis 2 J_j / c_j [s], the rate gains c_j, the key."""
    return _bound(rate_gains(name, body), j_plant)


def _bound(
    rate: tuple[np.ndarray, str] | None, j_plant: np.ndarray
) -> tuple[np.ndarray, np.ndarray, str] | None:
    if rate is None:
        return None
    c, key = rate
    with np.errstate(over="ignore"):  # a tiny rate gain: an unbounded (inf) period is right
        return 2.0 * j_plant / c, c, key


#: the rate gain's symbol in the refusal, per key of :func:`rate_gains` (lqr's is K's rate entry)
_RATE_SYMBOL = {"q_rate": "K_rate"}


def _check_zoh(
    rate: tuple[np.ndarray, str] | None,
    j_plant: np.ndarray,
    period: float,
    where: Where,
    tuned: bool,
    vehicle: str,
) -> None:
    """Refuse rate gains (:func:`rate_gains`) beyond the ZOH bound on the plant ``j_plant``."""
    if rate is None:
        return
    # the bound 2 J / c per axis in Python floats (the same IEEE operations as numpy's): a
    # period within it passes here, one beyond it is reported from numpy's arrays below
    if period <= min(2.0 * float(j) / float(c) for j, c in zip(j_plant, rate[0], strict=True)):
        return
    res = _bound(rate, j_plant)
    if res is None:
        return
    bound, gains, key = res
    i = int(np.argmin(bound))
    if period > bound[i]:
        c = gains[i]
        how = (
            "lower the bandwidth"
            if tuned
            else f"lower {key}, or give bandwidth and damping instead of raw gains (they "
            "follow the vehicle's inertia)"
        )
        raise ConfigError(
            f"{where('bandwidth' if tuned else key)}: rate gain {c:.4g} N m s/rad about {'xyz'[i]} "
            f"cannot be stable at control.period = {period:g} s on vehicle {vehicle}: the "
            f"zero-order-hold bound 2 J / {_RATE_SYMBOL.get(key, key)} = {bound[i]:.4g} s "
            f"(J = {j_plant[i]:.4g} kg m^2, the plant's) is shorter; {how}"
        )
