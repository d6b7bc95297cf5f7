"""Runs that end on a controller's error before their first step, and guarded construction.

The loop's set-up calls a controller's code (construction, ``reset``) for each run or shard;
what it raises becomes :class:`~quad_ctrl.plugin_guard.PluginCallError` here, and a run whose
controller failed before its first step gets the outcome of :func:`failed_before_start`
(``controller_error`` at t = 0, with the reason).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quad_ctrl.controllers import Controller
from quad_ctrl.plugin_guard import PluginCallError, error_text
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.outcome import Outcome, metrics_from_acc
from quad_ctrl.sim.setup import Member

__all__ = ["failed_before_start", "new_controller"]


def failed_before_start(m: Member, error: str | None = None) -> Outcome:
    """The outcome of a run whose controller failed before its first step (a plugin's error).

    ``error``: what failed (default ``m.error``: construction, ``compiled()``, its law's
    contract or state budget); e.g. ``reset()`` when the loop set the run up.
    """
    acc = np.zeros(L.AC_LEN)
    sf = m.scenario.file
    spec = m.scenario.controller(m.label)
    return Outcome(
        label=m.label,
        controller=spec.name,
        termination="controller_error",
        termination_time=0.0,
        message=f"controller {m.label!r} ({spec.name}) failed before the run: "
        f"{error if error is not None else m.error}",
        metrics=metrics_from_acc(acc, sf.control.period, sf.metrics.settling_band, False, False),
        peak_error_after=float("nan"),
        altitude_peak_error=float("nan"),
        altitude_min=None,
        quat_final_wxyz=np.full(4, np.nan),
        log=None,
        plant_inertia=np.full(3, np.nan),
        controller_inertia=None,
        has_observer=bool(spec.cls.has_observer),
        rotors=sf.vehicle.actuation == "rotors",
    )


def new_controller(spec: Any, period: float, n: int) -> Controller:
    """A controller instance for n vehicles, reset (PluginCallError if its code raises)."""
    try:
        ctrl = spec.cls(spec.params, dt=period, batch_size=n)
    except (Exception, SystemExit) as exc:
        raise PluginCallError(f"when built for {n} vehicle(s): {error_text(exc)}") from exc
    try:
        ctrl.reset()
    except (Exception, SystemExit) as exc:
        raise PluginCallError(f"in reset(): {error_text(exc)}") from exc
    return ctrl
