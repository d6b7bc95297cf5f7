"""Which band and which event a run's settling time uses (the choice, stated in every output).

Settling time by the book: the time from the *event* that excites the response until the error
enters the band and stays inside it to the end of the run (null if it is outside at the last
control step). The rule, from the scenario alone (no run needed):

* **Event** (``settling_event_time`` [s], ``settling_event``):

  1. an ``attitude_step`` or ``position_step`` reference with a non-zero step: its ``t_step``
     (``"attitude_step"`` / ``"position_step"``);
  2. else, a run that starts away from rest (``initial.euler_zyx``, ``initial.euler_rates_zyx``
     or ``initial.omega_body`` not zero): t = 0, an initial-condition recovery
     (``"initial_condition"``);
  3. else, the earliest onset among the disturbances (their ``t_start``; 0 for a model that
     has none) and the rotor faults (their ``t``) (``"disturbance"`` / ``"fault"``);
  4. else t = 0 (``"start"``).

* **Band** (``settling_band`` [rad], ``settling_band_kind``): for an attitude step,
  ``metrics.settling_band_fraction`` (default 0.02, the textbook 2 %) times the step angle
  (``"fraction_of_step"``); otherwise the absolute ``metrics.settling_band`` [rad]
  (``"absolute"``). A position step's ``position_settling_time`` uses the fraction times the
  step distance [m] on |p - p_ref| (``position_settling_band``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from quad_ctrl.metrics import AttitudeStepSpec, PositionStepSpec

__all__ = ["SettlingRule", "settling_rule"]


@dataclass(frozen=True, slots=True)
class SettlingRule:
    """The settling choice of one run.

    Attributes:
        band: attitude-error band of ``settling_time`` [rad].
        band_kind: ``"fraction_of_step"`` or ``"absolute"``.
        band_fraction: the fraction of the step (None for an absolute band) [-].
        event_time: time settling_time is counted from [s].
        event: what happens then (see the module docstring).
        position_band: band of ``position_settling_time`` on |p - p_ref| [m] (None without a
            position step).
    """

    band: float
    band_kind: str
    band_fraction: float | None
    event_time: float
    event: str
    position_band: float | None = None


def _off_rest(initial: Any) -> bool:
    vals = [initial.euler_zyx, initial.euler_rates_zyx, initial.omega_body]
    return any(v is not None and any(float(x) != 0.0 for x in v) for v in vals)


def settling_rule(scenario: Any, step: AttitudeStepSpec | PositionStepSpec | None) -> SettlingRule:
    """The :class:`SettlingRule` of a scenario whose step (if any) is ``step``.

    Args:
        scenario: a :class:`quad_ctrl.scenario.Scenario`.
        step: its :func:`quad_ctrl.references.step_spec` (None: no step).
    """
    sf = scenario.file
    frac = float(sf.metrics.settling_band_fraction)
    absolute = float(sf.metrics.settling_band)
    if isinstance(step, AttitudeStepSpec):
        band = frac * step.angle
        return SettlingRule(band, "fraction_of_step", frac, step.t_step, "attitude_step")
    if isinstance(step, PositionStepSpec):
        dist = float(np.linalg.norm(np.asarray(step.target_world) - step.start_world))
        return SettlingRule(
            absolute, "absolute", None, step.t_step, "position_step", position_band=frac * dist
        )
    if _off_rest(sf.initial):
        return SettlingRule(absolute, "absolute", None, 0.0, "initial_condition")
    onsets = [
        (float(getattr(d.params, "t_start", 0.0)), "disturbance") for d in scenario.disturbances
    ]
    onsets += [(float(f.t), "fault") for f in sf.faults]
    if onsets:
        t0, what = min(onsets)
        return SettlingRule(absolute, "absolute", None, t0, what)
    return SettlingRule(absolute, "absolute", None, 0.0, "start")
