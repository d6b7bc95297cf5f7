"""Acceptance criteria of a scenario (``[acceptance]``), evaluated on each controller's run."""

from __future__ import annotations

from typing import Any

import numpy as np

from quad_ctrl.scenario import Scenario
from quad_ctrl.scenario.schema import Acceptance
from quad_ctrl.sim.runner import RunResult

__all__ = ["METRIC_CRITERIA", "evaluate", "evaluate_row"]

#: metrics judged by an ``acceptance.max_<metric>`` criterion of the same name
METRIC_CRITERIA = (
    "overshoot",
    "rise_time",
    "tracking_rms_att",
    "tracking_rms_att_cmd",
    "tracking_rms_pos",
    "position_peak_error",
    "position_settling_time",
    "position_overshoot",
    "position_rise_time",
    "touchdown_speed",
)


def evaluate(scenario: Scenario, result: RunResult) -> dict[str, dict[str, Any]]:
    """Per criterion: ``value``, ``limit`` and ``pass``; a run that did not complete fails all."""
    acc = scenario.file.acceptance
    m = result.metrics
    out: dict[str, dict[str, Any]] = {}

    def add(name: str, value: float | None, limit: float) -> None:
        ok = result.completed and value is not None and bool(np.isfinite(value)) and value <= limit
        out[name] = {"value": value, "limit": limit, "pass": bool(ok)}

    if acc.max_att_err is not None:
        e = result.att_err
        late = e[result.t >= acc.max_att_err_after - 1e-12]
        add("max_att_err", float(np.max(late)) if late.size else None, acc.max_att_err)
    if acc.max_final_error is not None:
        add("max_final_error", m.final_error, acc.max_final_error)
    if acc.max_settling_time is not None:
        add("max_settling_time", m.settling_time, acc.max_settling_time)
    if acc.max_time_saturated is not None:
        add(
            "max_time_saturated",
            m.time_saturated if m.time_saturated is not None else 0.0,
            acc.max_time_saturated,
        )
    if acc.max_altitude_error is not None:
        # the loop's streamed peak |z - z_ref| of the imu site, the point the altitude hold holds
        err = result.altitude_peak_error if len(result.t) else None
        add("max_altitude_error", err, acc.max_altitude_error)
    # metrics criteria: a metric that does not apply (None) fails its criterion
    for key in METRIC_CRITERIA:
        limit = getattr(acc, f"max_{key}")
        if limit is not None:
            add(f"max_{key}", getattr(m, key), limit)
    return out


def evaluate_row(acc: Acceptance, row: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The criteria of :func:`evaluate` judged on a batch row (:func:`quad_ctrl.batch.run_many`).

    The row's streamed figures stand in for the recorded arrays: ``peak_error_after`` (the
    peak attitude error from ``max_att_err_after`` on, which the loop streams with the
    scenario's own ``max_att_err_after``) and ``altitude_peak_error``.
    """
    done = row.get("termination") == "completed"
    out: dict[str, dict[str, Any]] = {}

    def add(name: str, value: float | None, limit: float) -> None:
        ok = done and value is not None and bool(np.isfinite(value)) and value <= limit
        out[name] = {"value": value, "limit": limit, "pass": bool(ok)}

    if acc.max_att_err is not None:
        add("max_att_err", row.get("peak_error_after"), acc.max_att_err)
    if acc.max_final_error is not None:
        add("max_final_error", row.get("final_error"), acc.max_final_error)
    if acc.max_settling_time is not None:
        add("max_settling_time", row.get("settling_time"), acc.max_settling_time)
    if acc.max_time_saturated is not None:
        ts = row.get("time_saturated")
        add("max_time_saturated", 0.0 if ts is None else ts, acc.max_time_saturated)
    if acc.max_altitude_error is not None:
        add("max_altitude_error", row.get("altitude_peak_error"), acc.max_altitude_error)
    for key in METRIC_CRITERIA:
        limit = getattr(acc, f"max_{key}")
        if limit is not None:
            add(f"max_{key}", row.get(key), limit)
    return out
