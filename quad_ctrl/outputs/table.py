"""The comparison table of a run's controllers printed on the terminal (and recorded)."""

from __future__ import annotations

from quad_ctrl.runner import RunResult

__all__ = ["format_table"]


def format_table(results: dict[str, RunResult]) -> str:
    """A short comparison table of the runs (text)."""
    head = (
        f"{'controller':<14}{'termination':<22}{'IAE':>9}{'peak':>9}{'settle':>9}"
        f"{'final':>10}{'peak_u':>9}"
    )
    rows = [head, f"{'':<14}{'':<22}{'[rad s]':>9}{'[rad]':>9}{'[s]':>9}{'[rad]':>10}{'[N m]':>9}"]
    for label, r in results.items():
        m = r.metrics
        st = "-" if m.settling_time is None else f"{m.settling_time:.3f}"
        rows.append(
            f"{label:<14}{r.termination:<22}{m.iae:>9.4f}{m.peak_error:>9.4f}{st:>9}"
            f"{m.final_error:>10.2e}{m.peak_torque:>9.3f}"
        )
    return "\n".join(rows)
