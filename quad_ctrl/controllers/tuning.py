"""Vehicle-relative statements of a scenario, resolved into numbers when it is loaded.

A scenario knows its vehicle, a controller's parameter class does not; so everything stated
relative to the vehicle is turned into plain numbers here, before the controller and
disturbance parameter classes validate them (the classes receive final raw gains):

* **Gains as closed-loop behaviour.** A ``[controllers.<label>]`` table of ``hinf``,
  ``composite``, ``pid``, ``geometric`` or ``lqr`` may give ``bandwidth`` wn [rad/s] and
  ``damping`` zeta [-] instead of raw gains. With the small-angle attitude dynamics
  J theta'' = -k theta - c theta' of every one of these laws, k = J wn^2 and c = 2 zeta wn J:

  - ``hinf``/``composite`` (u = b Y - a omega, Y ~ -2 theta): b = J wn^2 / 2, a = 2 zeta wn J;
    a and b are scalars, so J is the largest nominal inertia and the other axes get the
    natural frequency and damping recorded per axis (wn_j = sqrt(2 b / J_j),
    zeta_j = a / (2 sqrt(2 b J_j))). ``composite``: lambda = ``observer_fraction`` x wn
    (default :data:`OBSERVER_FRACTION` = 0.5).
  - ``geometric`` (scalar k_R, k_Omega): k_R = J_max wn^2, k_Omega = 2 zeta wn J_max.
  - ``pid`` (per axis): kp_j = J_j wn^2, kd_j = 2 zeta wn J_j, ki_j = ``integral_ratio`` x wn
    x kp_j (default :data:`INTEGRAL_RATIO` = 0.2: the integral zero at a fifth of wn), and
    i_limit (if not given) the torque kp_max makes at :data:`I_LIMIT_ANGLE` = 0.2 rad.
  - ``lqr`` (per axis): q_att = r J^2 wn^4, q_rate = r J^2 wn^2 (4 zeta^2 - 2) give exactly
    K = [J wn^2, 2 zeta wn J] (refused for zeta < 1/sqrt(2), where q_rate < 0); r defaults
    to 1 / (J wn^2)^2 per axis (any r gives the same K; this one keeps the Riccati equation
    well scaled).

* **Nominal inertia.** ``inertia_nominal = "vehicle"`` is the compiled vehicle's diagonal
  inertia; on a vehicle other than the shipped ``quadrotor`` it is the default (and so is the
  rate loop's ``[rate_loop] inertia``).

* **The ZOH bound.** A rate gain c on an axis of plant inertia J held over a control period T
  is stable only for T < 2 J / c (the discrete pole 1 - c T / J). Gains beyond it on the
  chosen vehicle are refused naming both numbers.

* **Relative disturbances and payloads** (:mod:`quad_ctrl.disturbances.relative`).
  ``scale_to = "authority"`` on a ``[[disturbances]]`` entry makes its amplitudes fractions of
  the vehicle's per-axis torque authority at hover; a gust without ``k_flap`` takes the
  vehicle's (its drag is the vehicle's own); ``plant.payload_mass_fraction`` is a fraction of
  the vehicle's mass.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from quad_ctrl.controllers.gain_checks import (
    _check_zoh,
    _jsonable,
    achieved,
    rate_gains,
    zoh_bound,
)
from quad_ctrl.errors import ConfigError

if TYPE_CHECKING:
    from quad_ctrl.vehicle import VehicleInfo

__all__ = [
    "INTEGRAL_RATIO",
    "I_LIMIT_ANGLE",
    "OBSERVER_FRACTION",
    "QUADROTOR_RATE_INERTIA",
    "achieved",
    "resolve_controller",
    "zoh_bound",
]

#: composite: observer gain lambda = OBSERVER_FRACTION x bandwidth by default
OBSERVER_FRACTION = 0.5
#: pid: ki = INTEGRAL_RATIO x bandwidth x kp by default
INTEGRAL_RATIO = 0.2
#: pid: i_limit = kp_max x I_LIMIT_ANGLE [rad] by default when tuned
I_LIMIT_ANGLE = 0.2
#: the rate loop's inertia on the shipped quadrotor (its MJCF) [kg m^2]
QUADROTOR_RATE_INERTIA = (0.0042, 0.0042, 0.0084)
_PAPER_INERTIA = (0.004, 0.004, 0.0084)

TUNABLE = ("hinf", "composite", "pid", "geometric", "lqr")
_RAW = {
    "hinf": ("a", "b"),
    "composite": ("a", "b"),
    "pid": ("kp", "kd"),
    "geometric": ("k_R", "k_Omega"),
    "lqr": ("q_att", "q_rate"),
}
_DEFAULT_J = {
    "hinf": _PAPER_INERTIA,
    "composite": _PAPER_INERTIA,
    "pid": QUADROTOR_RATE_INERTIA,
    "geometric": QUADROTOR_RATE_INERTIA,
    "lqr": QUADROTOR_RATE_INERTIA,
}
Where = Callable[[str], str]


def _vec3(v: Any, key: str, where: Where) -> tuple[float, float, float]:
    if (
        isinstance(v, tuple | list)
        and len(v) == 3
        and all(
            isinstance(x, int | float) and not isinstance(x, bool) and x > 0 and math.isfinite(x)
            for x in v
        )
    ):
        return (float(v[0]), float(v[1]), float(v[2]))
    raise ConfigError(
        f'{where(key)}: must be "vehicle" or three positive numbers [kg m^2] (got {v!r})'
    )


def _numeric(v: Any) -> bool:
    """A real number, or a list/tuple of them (bool excluded)."""
    items = v if isinstance(v, tuple | list) else (v,)
    return all(isinstance(x, int | float) and not isinstance(x, bool) for x in items)


def _finite(v: Any) -> bool:
    """A real number or sequence of them, all finite (a float of them does not overflow)."""
    if not _numeric(v):
        return True  # not a number: the parameter class reports it
    items = v if isinstance(v, tuple | list) else (v,)
    try:
        return all(math.isfinite(float(x)) for x in items)
    except OverflowError:  # an int too large for a float
        return False


def _has_zero(v: Any) -> bool:
    """A number (or element) that is exactly zero: a tuned gain that underflowed."""
    items = v if isinstance(v, tuple | list) else (v,)
    return any(isinstance(x, int | float) and not isinstance(x, bool) and x == 0 for x in items)


def _positive(body: dict[str, Any], key: str, where: Where, *, lo: float = 0.0) -> float:
    v = body[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= lo:
        raise ConfigError(f"{where(key)}: must be a number > {lo:g} (got {v!r})")
    return float(v)


def resolve_controller(
    name: str,
    table: dict[str, Any],
    vehicle: VehicleInfo | None,
    plant_inertia: tuple[float, float, float] | None,
    period: float,
    where: Where,
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """A controller table with ``bandwidth``/``damping`` and ``"vehicle"`` made raw numbers.

    Args:
        name: the registered controller name.
        table: the table's keys without ``controller``.
        vehicle: the scenario's vehicle (None if it failed to load: only the syntax is used).
        plant_inertia: the simulated plant's diagonal inertia [kg m^2] (for the ZOH bound).
        period: the control period [s].
        where: maps a key of the table to "file:line: controllers.<label>.<key>".

    Returns:
        (table of raw parameters, record for summary.json or None for other controllers).

    Raises:
        ConfigError: bad tuning keys, damping below 1/sqrt(2) for lqr, or gains beyond the
            ZOH bound.
    """
    if name not in TUNABLE:
        return table, None
    body, record, tuned, rate = _resolved_gains(name, table, vehicle, where)
    if plant_inertia is not None:
        _check_zoh(
            rate,
            np.asarray(plant_inertia, dtype=float),
            period,
            where,
            tuned,
            vehicle.model if vehicle is not None else "quadrotor",
        )
    return body, record


#: resolved gains by their exact inputs (:func:`_resolved_gains`), at most _GAINS_MAX
_GAINS: dict[tuple[Any, ...], tuple[Any, dict[str, Any], dict[str, Any], bool, Any]] = {}
_GAINS_MAX = 1024


def _resolved_gains(
    name: str, table: dict[str, Any], vehicle: VehicleInfo | None, where: Where
) -> tuple[dict[str, Any], dict[str, Any], bool, tuple[np.ndarray, str] | None]:
    """(raw table, record, tuned, rate gains) of a table, solved once per distinct input.

    :func:`resolve_controller` up to the plant's ZOH bound (checked by the caller, per plant,
    against the rate gains of :func:`~quad_ctrl.controllers.gain_checks.rate_gains`). A
    function of the controller name, the table's exact items and the vehicle (the one loaded
    object, kept with the answer so that its ``id`` stays its own); refusals are not kept
    (their messages name the file).
    """
    try:
        key: tuple[Any, ...] | None = (name, repr(sorted(table.items())), id(vehicle))
    except TypeError:  # keys that do not sort: not kept
        key = None
    hit = _GAINS.get(key) if key is not None else None
    if hit is not None:
        return dict(hit[1]), hit[2], hit[3], hit[4]
    body, record, tuned = _resolve_gains(name, table, vehicle, where)
    rate = rate_gains(name, body)
    if key is not None:
        if len(_GAINS) >= _GAINS_MAX:
            _GAINS.clear()
        _GAINS[key] = (vehicle, dict(body), record, tuned, rate)
    return body, record, tuned, rate


def _resolve_gains(
    name: str, table: dict[str, Any], vehicle: VehicleInfo | None, where: Where
) -> tuple[dict[str, Any], dict[str, Any], bool]:
    """:func:`resolve_controller` up to the ZOH bound: (raw table, record, whether tuned)."""
    body = dict(table)
    tuned = "bandwidth" in body or "damping" in body
    for k in ("observer_fraction", "integral_ratio"):
        if k in body and not tuned:
            raise ConfigError(f"{where(k)}: applies only with bandwidth and damping")
    if "observer_fraction" in body and name != "composite":
        raise ConfigError(f"{where('observer_fraction')}: only the composite law has an observer")
    if "integral_ratio" in body and name != "pid":
        raise ConfigError(f"{where('integral_ratio')}: only pid has an integral term")
    # the nominal inertia: given, "vehicle", or the default (the vehicle's off the quadrotor)
    shipped_quad = vehicle is None or vehicle.model == "quadrotor"
    j_src = "default"
    if "inertia_nominal" in body:
        v = body["inertia_nominal"]
        if v == "vehicle":
            if vehicle is None:  # it did not load (its error is reported): check the rest
                j_nom, j_src = _DEFAULT_J[name], "vehicle (not loaded)"
            else:
                j_nom, j_src = vehicle.inertia, "vehicle"
        else:
            j_nom, j_src = _vec3(v, "inertia_nominal", where), "given"
    elif not shipped_quad:
        assert vehicle is not None
        j_nom, j_src = vehicle.inertia, "vehicle"
    else:
        j_nom = _DEFAULT_J[name]
    if name == "pid":
        if "inertia_nominal" in body and not tuned:
            raise ConfigError(
                f"{where('inertia_nominal')}: pid uses a nominal inertia only to turn "
                "bandwidth and damping into gains"
            )
        body.pop("inertia_nominal", None)
    elif j_src != "default":
        body["inertia_nominal"] = tuple(float(x) for x in j_nom)
    record: dict[str, Any] = {"inertia_nominal": list(j_nom), "inertia_source": j_src}
    if tuned:
        for k in ("bandwidth", "damping"):
            if k not in body:
                raise ConfigError(f"{where(k)}: bandwidth and damping are given together")
        raw_given = [k for k in _RAW[name] if k in body]
        if raw_given:
            raise ConfigError(
                f"{where(raw_given[0])}: give raw gains ({', '.join(_RAW[name])}) or bandwidth "
                "and damping, not both"
            )
        wn = _positive(body, "bandwidth", where)
        zeta = _positive(body, "damping", where)
        body.pop("bandwidth")
        body.pop("damping")
        record.update({"bandwidth": wn, "damping": zeta})
        given = {k for k in _gain_keys(name) if k in body}  # e.g. ki = 0 stays the user's
        try:  # the run uses these very numbers: an overflow is refused here, never later
            with np.errstate(all="raise"):
                _tune(name, body, np.asarray(j_nom, dtype=float), wn, zeta, where, record)
            gains = [body[k] for k in _gain_keys(name) if k in body and k not in given]
            bad = "overflow" if not all(_finite(g) for g in gains) else None
            if bad is None and any(_has_zero(g) for g in gains):
                bad = "underflow to 0"
        except FloatingPointError as exc:  # numpy: "overflow" or "underflow encountered ..."
            bad = "underflow to 0" if "underflow" in str(exc) else "overflow"
        except (OverflowError, ZeroDivisionError):
            bad = "overflow"
        if bad is not None:
            raise ConfigError(
                f"{where('bandwidth')}: bandwidth = {wn!r} rad/s with damping = {zeta!r} and "
                f"the nominal inertia {list(j_nom)} kg m^2 gives gains beyond floating point "
                f"({bad}); {'lower' if bad == 'overflow' else 'raise'} the bandwidth"
            )
    # raw gains that are not numbers are reported by the parameter class, not recorded here
    record["gains"] = {
        k: _jsonable(body[k]) for k in _gain_keys(name) if k in body and _numeric(body[k])
    }
    ach = achieved(name, body, np.asarray(j_nom, dtype=float))
    if ach is not None:
        record["achieved"] = ach
    return body, record, tuned


def _gain_keys(name: str) -> tuple[str, ...]:
    return {
        "hinf": ("a", "b"),
        "composite": ("a", "b", "lambda"),
        "pid": ("kp", "ki", "kd", "i_limit"),
        "geometric": ("k_R", "k_Omega"),
        "lqr": ("q_att", "q_rate", "r"),
    }[name]


def _tune(
    name: str,
    body: dict[str, Any],
    j: np.ndarray,
    wn: float,
    zeta: float,
    where: Where,
    record: dict[str, Any],
) -> None:
    jmax = float(np.max(j))
    if name in ("hinf", "composite"):
        body["b"] = jmax * wn**2 / 2.0
        body["a"] = 2.0 * zeta * wn * jmax
        if name == "composite":
            if "lambda" in body and "observer_fraction" in body:
                raise ConfigError(f"{where('observer_fraction')}: give lambda or observer_fraction")
            if "lambda" not in body:
                frac = (
                    _positive(body, "observer_fraction", where)
                    if "observer_fraction" in body
                    else OBSERVER_FRACTION
                )
                body.pop("observer_fraction", None)
                body["lambda"] = frac * wn
                record["observer_fraction"] = frac
        record["design_axis_inertia"] = jmax
    elif name == "geometric":
        body["k_R"] = jmax * wn**2
        body["k_Omega"] = 2.0 * zeta * wn * jmax
        record["design_axis_inertia"] = jmax
    elif name == "pid":
        kp = j * wn**2
        ratio = (
            _positive(body, "integral_ratio", where) if "integral_ratio" in body else INTEGRAL_RATIO
        )
        body.pop("integral_ratio", None)
        body["kp"] = tuple(float(x) for x in kp)
        body["kd"] = tuple(float(x) for x in 2.0 * zeta * wn * j)
        if "ki" not in body:
            body["ki"] = tuple(float(x) for x in ratio * wn * kp)
            record["integral_ratio"] = ratio
        if "i_limit" not in body:
            body["i_limit"] = float(np.max(kp)) * I_LIMIT_ANGLE
    elif name == "lqr":
        if zeta < 1.0 / math.sqrt(2.0) - 1e-12:
            raise ConfigError(
                f"{where('damping')}: lqr needs damping >= 1/sqrt(2) = 0.7071 (q_rate = r J^2 "
                f"wn^2 (4 zeta^2 - 2) is negative below it; got {zeta})"
            )
        if "r" in body:
            r = np.asarray(body["r"], dtype=float)
            if r.shape != (3,) or not np.all(r > 0):
                raise ConfigError(f"{where('r')}: three positive numbers (got {body['r']!r})")
        else:
            r = 1.0 / (j * wn**2) ** 2
            body["r"] = tuple(float(x) for x in r)
        body["q_att"] = tuple(float(x) for x in r * j**2 * wn**4)
        # at exactly zeta = 1/sqrt(2) q_rate is 0; the schema needs > 0: a hair above
        q_rate = np.maximum(r * j**2 * wn**2 * (4 * zeta**2 - 2), 1e-12 * r * j**2 * wn**2)
        body["q_rate"] = tuple(float(x) for x in q_rate)
