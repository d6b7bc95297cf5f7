"""The JSON result of an L2-gain search: the worst case, the bounds it lies on, the grid."""

from __future__ import annotations

import math
import time
from dataclasses import asdict
from typing import Any

import numpy as np

from quad_ctrl.studies.analysis.directions import normalise

__all__ = ["result"]


def _settings(s: Any) -> dict[str, Any]:
    d = asdict(s.cfg)
    d.update(
        frequency_range_hz=[float(s.freqs[0]), float(s.freqs[-1])],
        control_rate_hz=1.0 / s.period,
        amplitude_range_nm=[s.amps[0], s.amps[-1]],
        amplitudes_nm=s.amps,
        amplitude_rule=s.amp_rule,
        noise_and_bias_removed=True,
        from_rest=True,
    )
    return d


def _grid(s: Any) -> dict[str, Any]:
    g = s.grid

    def clean(x: float) -> float | None:
        return None if np.isnan(x) else float(x)

    return {
        "frequencies_hz": [float(f) for f in s.freqs],
        "durations_s": [s.timing(float(f))[1] for f in s.freqs],
        "amplitudes_nm": s.coarse_amps,
        "gain": [
            [
                clean(np.max(np.where(np.isnan(r), -np.inf, r)))
                if not np.all(np.isnan(r))
                else None
                for r in per_f
            ]
            for per_f in g
        ],
        "gain_per_direction": [[[clean(x) for x in r] for r in per_f] for per_f in g],
        "directions": "x, y, z"
        + (", then axis pairs in phase and 90 deg apart" if g.shape[2] > 3 else ""),
    }


def _bounds(s: Any) -> list[str]:
    """Which bounds of the search the worst case lies on."""
    b = s.best
    assert b is not None
    hits = []
    tol = max(0.02, math.log(s.bracket[1] / s.bracket[0]))
    if abs(math.log(b["frequency_hz"] / s.freqs[0])) <= tol:
        hits.append("frequency_min")
    if abs(math.log(b["frequency_hz"] / s.freqs[-1])) <= tol:
        hits.append("frequency_max")
    if len(s.amps) > 1 and s.amp_gains:  # at an end and still rising towards it
        ag = [-math.inf if x is None else x for x in s.amp_gains]
        if b["amplitude"] == s.amps[0] and ag[0] > ag[1] * 1.001:
            hits.append("amplitude_min")
        if b["amplitude"] == s.amps[-1] and ag[-1] > ag[-2] * 1.001:
            hits.append("amplitude_max")
    return hits


def result(s: Any) -> dict[str, Any]:
    """JSON-ready result of a finished search ``s`` (``None`` plus a reason where nothing ran)."""
    out: dict[str, Any] = {}
    b = s.best
    if b is None:
        why = f"no test run completed ({', '.join(f'{k}: {n}' for k, n in s.fails.items())})"
        for key in (
            "worst_gain",
            "worst_frequency_hz",
            "worst_axis",
            "worst_direction",
            "worst_phase_rad",
            "worst_amplitude",
            "on_search_bound",
        ):
            out[key] = None
            out[f"{key}_reason"] = why
        out["search_bounds_hit"] = []
    else:
        v = normalise(b["direction"])
        hits = _bounds(s)
        out.update(
            worst_gain=b["gain"],
            worst_frequency_hz=b["frequency_hz"],
            worst_axis="xyz"[int(np.argmax(np.abs(v)))],
            worst_direction=[float(x) for x in np.abs(v)],
            worst_phase_rad=[float(x) for x in np.angle(v)],
            worst_amplitude=b["amplitude"],
            worst_duration_s=b["duration_s"],
            on_search_bound=bool(hits),
            search_bounds_hit=hits,
            found_in_stage=b["stage"],
        )
    out["search"] = _settings(s)
    out["grid"] = _grid(s)
    out["amplitude_sweep"] = {
        "frequency_hz": s.amp_freq,
        "amplitudes_nm": s.amps,
        "gain": s.amp_gains,
    }
    if s.fails:
        out["failed_note"] = (
            f"{sum(s.fails.values())} test run(s) did not complete; the loop's gain for those "
            "inputs is not bounded by worst_gain"
        )
    out.update(
        runs=len(s.evals),
        failed_runs=int(sum(s.fails.values())),
        failed_terminations=dict(s.fails),
        simulated_time_s=s.sim_time,
        wall_time_s=time.perf_counter() - s.t0,
        evaluations=s.evals,
    )
    return out
