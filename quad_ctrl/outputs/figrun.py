"""What a run's figures depend on besides its series, and the free-flight figures' helpers.

:class:`RunFacts` says which figures a run gets (:func:`applies`): ``position.png`` and
``path.png`` only in free flight, ``disturbance.png`` only with a disturbance or an observer's
estimate, and whether the attitude-error panel carries a moving RMS (sensor noise). The facts
come from the scenario (``quad-ctrl run --plots``, :func:`facts_from_scenario`) or from a run
folder's ``summary.json`` (``quad-ctrl plot``, :func:`facts_from_summary`); without either they
are read off the series (:func:`facts_from_series`).

Positions in the figures are the CSV's ``pos_*`` (the centre of mass, world frame) against the
reference ``pos_ref_*`` (of the imu site, the point the position loop flies; the same point on
every shipped vehicle without a payload, whose CoM and imu site coincide in the body origin).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "RMS_WINDOW_S",
    "RunFacts",
    "applies",
    "facts_from_scenario",
    "facts_from_series",
    "facts_from_summary",
    "moving_rms",
    "position_error",
]

#: width of the centred moving-RMS window drawn over a noisy attitude error [s]
RMS_WINDOW_S = 0.1

_NOISE_SENSORS = ("gyro", "attitude", "accel", "pos", "vel")


@dataclass(frozen=True)
class RunFacts:
    """The scenario facts the figures of a run depend on.

    Attributes:
        free_flight: ``vehicle.mount = "free"`` (position and path figures are drawn).
        position_reference: the reference is flown by the position loop (hover, position_step,
            waypoints, circle, figure_eight); else x and y are not flown.
        altitude_hold: an ``[altitude]`` table holds z (attitude references in free flight).
        disturbed: the scenario has at least one ``[[disturbances]]`` entry.
        noisy: some sensor has white noise (the attitude-error panel gets a moving RMS).
    """

    free_flight: bool
    position_reference: bool = False
    altitude_hold: bool = False
    disturbed: bool = True
    noisy: bool = False


def facts_from_scenario(sc: Any) -> RunFacts:
    """The facts of a loaded :class:`quad_ctrl.scenario.Scenario`."""
    from quad_ctrl.scenario.schema_flight import POSITION_REFERENCES

    sf = sc.file
    s = sf.sensors
    noisy = any(s.noise_std(n, sf.control.period) > 0.0 for n in _NOISE_SENSORS)
    return RunFacts(
        free_flight=sf.vehicle.mount == "free",
        position_reference=sf.reference.type in POSITION_REFERENCES,
        altitude_hold=sf.altitude is not None,
        disturbed=bool(sc.disturbances),
        noisy=noisy,
    )


def _positive(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and v > 0


def facts_from_summary(summary: dict[str, Any]) -> RunFacts | None:
    """The facts recorded in a run folder's ``summary.json`` (None when it does not hold them).

    Reads ``scenario.parsed`` (the validated scenario the run flew); any key missing or of the
    wrong type gives None, and the caller falls back to :func:`facts_from_series`.
    """
    from quad_ctrl.scenario.schema_flight import POSITION_REFERENCES

    try:
        parsed = summary["scenario"]["parsed"]
        mount = parsed["vehicle"]["mount"]
        ref = parsed.get("reference") or {}
        sensors = parsed.get("sensors") or {}
        dist = parsed.get("disturbances") or []
        if not (isinstance(mount, str) and isinstance(ref, dict) and isinstance(sensors, dict)):
            return None
        noisy = any(
            _positive(sensors.get(f"{n}_noise_std")) or _positive(sensors.get(f"{n}_noise_density"))
            for n in _NOISE_SENSORS
        )
        return RunFacts(
            free_flight=mount == "free",
            position_reference=ref.get("type", "attitude_step") in POSITION_REFERENCES,
            altitude_hold=parsed.get("altitude") is not None,
            disturbed=isinstance(dist, list) and len(dist) > 0,
            noisy=noisy,
        )
    except (KeyError, TypeError, AttributeError):
        return None


def facts_from_series(series: dict[str, dict[str, Any]]) -> RunFacts:
    """Facts read off the series alone: free flight if a position moved, disturbed if d != 0."""
    free = disturbed = False
    for s in series.values():
        p, d = s.get("pos"), s.get("d")
        if p is not None and np.size(p) and np.any(np.ptp(np.asarray(p), axis=0) > 0):
            free = True
        if d is not None and np.any(np.asarray(d) != 0):
            disturbed = True
    return RunFacts(free_flight=free, disturbed=disturbed)


def applies(name: str, series: dict[str, dict[str, Any]], facts: RunFacts) -> bool:
    """True when figure ``name`` is drawn for these series and facts."""
    if name in ("position.png", "path.png"):
        return facts.free_flight and any(s.get("pos") is not None for s in series.values())
    if name == "disturbance.png":
        return facts.disturbed or any(s.get("dhat") is not None for s in series.values())
    if name == "rotors.png":
        return any(s.get("f") is not None for s in series.values())
    return True


def position_error(
    pos: NDArray[np.float64], pos_ref: NDArray[np.float64], facts: RunFacts
) -> tuple[NDArray[np.float64], str]:
    """The tracking error [m] the position figure draws, and its definition.

    Position references: |p - p_ref| (Euclidean, world); attitude references with the altitude
    hold: |z - z_ref|; without either nothing is flown, so the drift |p - p_0| from the start.
    """
    diff = np.asarray(pos, dtype=float) - np.asarray(pos_ref, dtype=float)
    if facts.position_reference:
        return np.linalg.norm(diff, axis=1), "|p - p_ref|"
    if facts.altitude_hold:
        return np.abs(diff[:, 2]), "|z - z_ref|"
    return np.linalg.norm(diff, axis=1), "|p - p_0| (drift, nothing flown)"


def moving_rms(
    t: NDArray[np.float64], y: NDArray[np.float64], window_s: float = RMS_WINDOW_S
) -> NDArray[np.float64]:
    """Centred moving RMS sqrt(mean y^2) over ``window_s`` seconds [unit of y].

    Sample k averages the samples within +-window_s / 2 of t_k (fewer at the ends of the run);
    non-finite samples are left out of every mean (a window with none gives NaN).

    Args:
        t: (N,) increasing times [s].
        y: (N,) values.
        window_s: window width [s].
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    sq = np.concatenate([[0.0], np.cumsum(np.where(ok, y * y, 0.0))])
    cnt = np.concatenate([[0], np.cumsum(ok)])
    lo = np.searchsorted(t, t - 0.5 * window_s - 1e-12, side="left")
    hi = np.searchsorted(t, t + 0.5 * window_s + 1e-12, side="right")
    n = cnt[hi] - cnt[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, np.sqrt(np.maximum(sq[hi] - sq[lo], 0.0) / np.maximum(n, 1)), np.nan)


def path_figure(series: dict[str, dict[str, Any]], facts: RunFacts) -> Any:
    """``path.png``: each run's x-y path against the reference path, equal axes.

    The reference is drawn once (every controller of a scenario flies the same one); for an
    attitude reference x and y are not flown, and only the start is marked.
    """
    import matplotlib.pyplot as plt

    from quad_ctrl.outputs import figstyle

    fig, ax = plt.subplots(figsize=(7.5, 6.2), layout="constrained")
    ref_drawn = False
    for k, (label, s) in enumerate(series.items()):
        p, pr = s.get("pos"), s.get("pos_ref")
        if p is None or not np.size(p):
            continue
        p = np.asarray(p, dtype=float)
        if not ref_drawn and pr is not None and np.size(pr):
            pr = np.asarray(pr, dtype=float)
            if facts.position_reference:
                ax.plot(pr[:, 0], pr[:, 1], color="black", lw=3.0, alpha=0.3, zorder=1.5,
                        label="reference path (pos_ref)")  # fmt: skip
            ax.plot(pr[0, 0], pr[0, 1], ls="none", marker="x", ms=9, color="black", zorder=4,
                    label="reference start")  # fmt: skip
            ref_drawn = True
        style = figstyle.controller_style(k)
        ax.plot(p[:, 0], p[:, 1], label=f"{label} (CoM)", **style)
        ax.plot(p[0, 0], p[0, 1], ls="none", marker="o", ms=6, mfc="none",
                color=style["color"], zorder=4)  # fmt: skip
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m] (world)")
    ax.set_ylabel("y [m] (world)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    what = (
        "against the reference path"
        if facts.position_reference
        else ("(attitude reference: x and y are not flown)")
    )
    fig.suptitle(f"Path seen from above, {what}; circles: each run's start")
    figstyle.check_units(fig)
    return fig
