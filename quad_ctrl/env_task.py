"""The attitude task's definition, shared by the dm_control, Gymnasium and vector environments.

One place for what an episode is and what it earns: the argument checks (ValueError naming the
argument and value), the episode's random draws (:func:`draw_episode`, in the order the
dm_control task makes them, so a vector environment's vehicle seeded with ``s`` draws the
episodes of ``quad_ctrl.env.load(scenario, seed=s)``), the reward (:func:`attitude_reward`),
the time limit in control steps (:func:`step_limit`, dm_control's rule) and the episode time
reported in ``info`` (:func:`episode_time`).
"""

from __future__ import annotations

import dataclasses
import functools
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from dm_control.utils import rewards
from numpy.typing import NDArray

from quad_ctrl.resources import MAX_PHYSICS_STEPS, MJ_MAXVAL, MJ_MINVAL
from quad_ctrl.rotations import geodesic_angle

__all__ = [
    "TASK_KEYS",
    "EpisodeDraw",
    "TaskOptions",
    "attitude_reward",
    "check_number",
    "check_plant_options",
    "check_scenario_argument",
    "check_seed",
    "check_time_limit",
    "draw_episode",
    "episode_scenario",
    "episode_time",
    "step_limit",
    "tolerance_one",
]

F64 = NDArray[np.float64]
#: the task's keywords (:class:`TaskOptions`)
TASK_KEYS = ("inertia_scale_range", "max_initial_angle", "max_initial_rate")


def check_number(
    name: str, value: Any, *, low: float = 0.0, inf: bool = False, unit: str = ""
) -> float:
    """``value`` as a float >= ``low`` (finite unless ``inf``); ValueError naming it."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )
    v = float(value) if ok else float("nan")
    if not ok or np.isnan(v) or v < low or (v == float("inf") and not inf):
        rng = f">= {low:g}{unit}" + (" (inf: none)" if inf else ", finite")
        raise ValueError(f"{name}: must be a number {rng}, got {value!r}")
    return v


@dataclass(frozen=True)
class TaskOptions:
    """The task's randomisation: initial attitude cone [rad], body rate [rad/s], inertia factor."""

    max_initial_angle: float = 0.5
    max_initial_rate: float = 1.0
    inertia_scale_range: tuple[float, float] = (1.0, 1.0)

    @classmethod
    def checked(cls, **kwargs: Any) -> TaskOptions:
        """The options from keywords, each checked (ValueError/TypeError naming it)."""
        unknown = sorted(set(kwargs) - set(TASK_KEYS))
        if unknown:
            raise TypeError(f"unknown argument {unknown[0]!r}; valid: {', '.join(TASK_KEYS)}")
        rng = kwargs.get("inertia_scale_range", (1.0, 1.0))
        try:
            lo, hi = (check_number("inertia_scale_range", v) for v in rng)
        except (TypeError, ValueError):
            lo, hi = 0.0, -1.0
        if not (0 < lo <= hi < float("inf")):  # refused here, not at the first reset
            raise ValueError(
                "inertia_scale_range: must be (low, high) with 0 < low <= high, finite; got "
                f"{rng!r}"
            )
        angle = check_number("max_initial_angle", kwargs.get("max_initial_angle", 0.5), unit=" rad")
        if angle > np.pi:
            raise ValueError(
                f"max_initial_angle: must be at most pi [rad] (a cone about the identity), "
                f"got {angle!r}"
            )
        rate = check_number("max_initial_rate", kwargs.get("max_initial_rate", 1.0), unit=" rad/s")
        return cls(angle, rate, (lo, hi))


def check_plant_options(options: TaskOptions, omega_max: float, inertia_body: Any) -> None:
    """Refuse (ValueError) task options whose draws leave the scenario's envelope or caps.

    * ``max_initial_rate``: each component is uniform in +-rate, so ``|omega0|`` reaches
      ``sqrt(3)`` x rate; above ``omega_max / sqrt(3)`` [rad/s] a draw could start outside the
      envelope ``limits.omega_max`` (an episode over before its first step).
    * ``inertia_scale_range``: the plant's principal inertia ``inertia_body`` (3,) [kg m^2]
      times either end must keep every component within the caps a scenario's plant keys
      have: at least MuJoCo's mjMINVAL and at most its mjMAXVAL [kg m^2].
    """
    bound = omega_max / np.sqrt(3.0)
    if options.max_initial_rate > bound:
        raise ValueError(
            f"max_initial_rate: {options.max_initial_rate!r} rad/s is over omega_max / sqrt(3) "
            f"= {bound:.6g} rad/s (limits.omega_max = {omega_max:g} rad/s): a draw (each "
            "component uniform in +-rate, |omega0| up to sqrt(3) x rate) could start outside "
            "the envelope"
        )
    j = np.asarray(inertia_body, dtype=np.float64)
    lo, hi = options.inertia_scale_range
    with np.errstate(over="ignore"):
        j_lo, j_hi = float(np.min(j)) * lo, float(np.max(j)) * hi
    if j_lo < MJ_MINVAL or j_hi > MJ_MAXVAL:
        raise ValueError(
            f"inertia_scale_range: {options.inertia_scale_range!r} scales the plant inertia "
            f"{np.array2string(j, precision=4)} kg m^2 to components from {j_lo:.4g} to "
            f"{j_hi:.4g} kg m^2, outside the plant's caps [{MJ_MINVAL:g}, {MJ_MAXVAL:g}] kg m^2 "
            "(MuJoCo's mjMINVAL and mjMAXVAL)"
        )


@dataclass(frozen=True)
class EpisodeDraw:
    """One episode's draws.

    Attributes:
        inertia_scale: factor on the plant inertia [-]; quat0_wxyz: initial attitude;
        omega0_body: initial body rate [rad/s]; seed: the episode's disturbances and noise.
    """

    inertia_scale: float
    quat0_wxyz: F64
    omega0_body: F64
    seed: int


def draw_episode(random: np.random.RandomState, options: TaskOptions) -> EpisodeDraw:
    """The episode's draws from the task's random state (the dm_control task's order).

    The inertia factor is uniform in ``inertia_scale_range``; the attitude a rotation by an
    angle uniform in [0, ``max_initial_angle``] about a uniformly distributed axis; each body
    rate component uniform in +-``max_initial_rate``; the seed uniform in [0, 2^31 - 1).
    """
    scale = float(random.uniform(*options.inertia_scale_range))
    axis = random.normal(size=3)
    axis /= np.linalg.norm(axis)
    ang = random.uniform(0.0, options.max_initial_angle)
    quat = np.concatenate([[np.cos(ang / 2)], np.sin(ang / 2) * axis])
    omega = random.uniform(-options.max_initial_rate, options.max_initial_rate, 3)
    seed = int(random.randint(0, 2**31 - 1))
    return EpisodeDraw(scale, quat, omega, seed)


def episode_scenario(scenario: Any, seed: int) -> Any:
    """The scenario of an episode: the task's scenario with the episode's seed."""
    return dataclasses.replace(scenario, file=scenario.file.model_copy(update={"seed": seed}))


def attitude_reward(quat_wxyz: Any, omega_body: Any, error: Any = None) -> F64:
    """Attitude regulation reward in [0, 1] of true attitudes (..., 4) and body rates (..., 3).

    ``rewards.tolerance`` of the geodesic attitude error (1 inside 0.05 rad, a Gaussian tail of
    0.5 rad) times (0.8 + 0.2 x a linear tolerance of the rate norm: 1 inside 0.5 rad/s, 0.5
    at 10 rad/s beyond it). ``error``: the caller's ``geodesic_angle(quat_wxyz)``, if it has
    it (the environments report it too).
    """
    err = geodesic_angle(quat_wxyz) if error is None else error
    w = np.asarray(omega_body, dtype=np.float64)
    rate_norm = np.sqrt(np.add.reduce(w * w, axis=-1))  # np.sum's own reduction
    # one vehicle: tolerance_one, the same numbers without the array machinery (~30 us a step)
    tolerance = tolerance_one if np.ndim(err) == 0 else rewards.tolerance
    att = tolerance(err, bounds=(0.0, 0.05), margin=0.5, sigmoid="gaussian")
    rate = tolerance(
        rate_norm, bounds=(0.0, 0.5), margin=10.0, sigmoid="linear", value_at_margin=0.5
    )
    return np.asarray(att * (0.8 + 0.2 * rate), dtype=np.float64)


@functools.cache
def _gaussian_scale(value_at_1: float) -> Any:
    return np.sqrt(-2 * np.log(value_at_1))  # dm_control's expression (rewards._sigmoids)


def tolerance_one(
    x: Any,
    bounds: tuple[float, float],
    margin: float,
    sigmoid: str,
    value_at_margin: float = 0.1,
) -> float:
    """``dm_control.utils.rewards.tolerance`` of one number (a numpy float64), as a float.

    The same operations on the same types in the same order as dm_control's (only its array
    machinery is left out: ``np.where`` and both branches), so the same bits (tested against
    it); ``gaussian`` and ``linear`` sigmoids with ``margin`` > 0, the ones the reward uses.
    """
    lower, upper = bounds
    if lower <= x <= upper:
        return 1.0
    d = (lower - x if x < lower else x - upper) / margin
    if sigmoid == "gaussian":
        return float(np.exp(-0.5 * (d * _gaussian_scale(value_at_margin)) ** 2))
    if sigmoid == "linear":
        scaled_x = d * (1 - value_at_margin)
        return float(1 - scaled_x) if abs(scaled_x) < 1 else 0.0
    raise ValueError(f"tolerance_one: sigmoid {sigmoid!r} is not 'gaussian' or 'linear'")


def check_seed(seed: Any) -> None:
    """Refuse (ValueError) a seed that is not an int or None."""
    if seed is not None and (
        isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer))
    ):
        raise ValueError(f"seed: must be an int or None, got {seed!r}")


def check_scenario_argument(scenario: Any) -> None:
    """Refuse (ValueError) a scenario argument that is neither a name nor a path."""
    if not isinstance(scenario, (str, os.PathLike)) or not str(scenario):
        raise ValueError(
            f"scenario: must be a shipped scenario name or a scenario file, got {scenario!r}"
        )


def check_actuation(sf: Any, scenario: Any) -> None:
    """ValueError for an actuation the environments' action spaces do not cover.

    Their actions are body torques (``torque``) or rotor thrusts (``rotors``); a ``wrench``
    vehicle (one body thrust and three moments) would be flown as torques without its thrust.
    """
    if sf.vehicle.actuation == "wrench":
        raise ValueError(
            f"scenario {scenario}: vehicle.actuation = 'wrench' is not an RL action space here "
            "(actions are body torques or rotor thrusts); use 'torque' or 'rotors'"
        )


def check_time_limit(sf: Any, time_limit: Any) -> float | None:
    """The episode length [s] (None: the scenario's duration), checked against the file.

    At least one control period, ``inf`` for none, at most the run's cap of physics steps.
    """
    if time_limit is None:
        return None
    time_limit = check_number(
        "time_limit", time_limit, low=sf.control.period, inf=True, unit=" s (a control period)"
    )
    if time_limit != float("inf") and time_limit / sf.physics.timestep > MAX_PHYSICS_STEPS:
        raise ValueError(
            f"time_limit: {time_limit!r} s is over {MAX_PHYSICS_STEPS:.0e} physics steps of "
            f"{sf.physics.timestep} s (the cap of a run)"
        )
    return time_limit


def step_limit(time_limit: float, control_period: float, timestep: float) -> float:
    """Control steps after which an episode is truncated (dm_control's ``Environment`` rule).

    ``time_limit / (h n_sub)`` with ``n_sub`` the physics steps per control step; an episode
    ends at the first step whose count reaches it (``inf``: never).
    """
    from dm_control.rl.control import compute_n_steps

    if time_limit == float("inf"):
        return float("inf")
    return time_limit / (timestep * compute_n_steps(control_period, timestep))


def episode_time(steps: Any, timestep: float) -> Any:
    """Episode time [s] of ``steps`` physics steps of ``timestep`` [s], on the step grid.

    ``steps * timestep`` rounded to 12 decimals (time steps are given in at most that many),
    so 2000 steps of 1 ms read 2.0, never 1.9999999999998905 (MuJoCo's summed ``time``).
    """
    return np.round(np.asarray(steps, dtype=np.float64) * timestep, 12)
