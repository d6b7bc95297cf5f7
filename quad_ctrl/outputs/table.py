"""The comparison table of a run's controllers printed on the terminal (and recorded)."""

from __future__ import annotations

from typing import Any

from quad_ctrl.metrics import Metrics
from quad_ctrl.sim.runner import RunResult

__all__ = ["format_table", "settling_note"]


def settling_note(m: Metrics | Any) -> str:
    """One line stating what the ``settle`` column measures: the event and the band used.

    ``m``: a run's :class:`~quad_ctrl.metrics.Metrics`, or any object with its ``settling_*``
    and ``position_settling_band`` attributes (a summary's metrics read back).
    """
    if m.settling_band is None:
        return "settle: band not recorded"
    t0 = 0.0 if m.settling_event_time is None else m.settling_event_time
    event = m.settling_event or "start"
    if m.settling_band_kind == "fraction_of_step" and m.settling_band_fraction is not None:
        band = f"{m.settling_band:.4g} rad ({100 * m.settling_band_fraction:.4g} % of the step)"
    else:
        band = f"{m.settling_band:.4g} rad (absolute band)"
    note = f"settle: time from t = {t0:.4g} s ({event}) until e stays within {band}"
    if m.position_settling_band is not None:
        note += f"; position band {m.position_settling_band:.4g} m"
    return note


def format_table(results: dict[str, RunResult]) -> str:
    """A short comparison table of the runs (text), headed by the settling choice."""
    head = (
        f"{'controller':<14}{'termination':<22}{'IAE':>10}{'peak':>10}{'settle':>9}"
        f"{'final':>10}{'peak_u':>9}"
    )
    rows = [
        head,
        f"{'':<14}{'':<22}{'[rad s]':>10}{'[rad]':>10}{'[s]':>9}{'[rad]':>10}{'[N m]':>9}",
    ]
    notes: list[str] = []
    for label, r in results.items():
        m = r.metrics
        st = "-" if m.settling_time is None else f"{m.settling_time:.3f}"
        rows.append(
            f"{label:<14}{r.termination:<22}{m.iae:>10.4g}{m.peak_error:>10.4g}{st:>9}"
            f"{m.final_error:>10.2e}{m.peak_torque:>9.3f}"
        )
        note = settling_note(m)
        if note not in notes:
            notes.append(note)
    return "\n".join(notes + rows)
