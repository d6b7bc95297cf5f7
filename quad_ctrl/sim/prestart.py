"""Runs that end on a controller's error before their first step, and guarded construction.

The loop's set-up calls a controller's code (construction, ``reset``) for each run or shard;
what it raises becomes :class:`~quad_ctrl.plugin_guard.PluginCallError` here, and a run whose
controller failed before its first step gets the outcome of :func:`failed_before_start`
(``controller_error`` at t = 0, with the reason).
"""

from __future__ import annotations

from typing import Any

from quad_ctrl.controllers import Controller
from quad_ctrl.plugin_guard import PluginCallError, error_text
from quad_ctrl.sim.outcome import Outcome, ended_before_start
from quad_ctrl.sim.setup import Member

__all__ = ["failed_before_start", "new_controller"]


def failed_before_start(m: Member, error: str | None = None) -> Outcome:
    """The outcome of a run whose controller failed before its first step (a plugin's error).

    ``error``: what failed (default ``m.error``: construction, ``compiled()``, its law's
    contract or state budget); e.g. ``reset()`` when the loop set the run up.
    """
    spec = m.scenario.controller(m.label)
    why = error if error is not None else m.error
    return ended_before_start(
        m, "controller_error", f"controller {m.label!r} ({spec.name}) failed before the run: {why}"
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
