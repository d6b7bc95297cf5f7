"""The report's numbers: one row per cell (``results.parquet``) and ``report.json``.

Every number is read back from the files the report wrote (each group's ``summary.json`` and
``margins.json``, each sweep's ``summary.json``), so the tables equal those files by
construction; ``results.parquet`` names the file of each row.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from quad_ctrl.metrics import Metrics
from quad_ctrl.studies.margins import AXES, MARGIN_KEYS
from quad_ctrl.studies.report.schema import Group, Suite

__all__ = [
    "MARGIN_COLUMNS",
    "METRIC_COLUMNS",
    "cell_rows",
    "gain_margin_sides",
    "headline",
    "sweep_block",
]

#: scalar metrics of a run (summary.json ``runs.<label>.metrics``), one column each
METRIC_COLUMNS = tuple(f.name for f in dataclasses.fields(Metrics) if f.name != "saturation_counts")
#: margin columns: ``<key>_<axis>`` per axis, then the engine H-infinity norm
MARGIN_COLUMNS = (
    *(f"{k}_{ax}" for ax in AXES for k in MARGIN_KEYS),
    *(f"gain_margin_{side}_db_{ax}" for ax in AXES for side in ("down", "up")),
    "engine_hinf_norm",
    "engine_hinf_freq_hz",
)


def _num(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return None
    return float(v) if math.isfinite(v) else None


def gain_margin_sides(margins_db: list[Any]) -> tuple[float | None, float | None]:
    """(down, up) [dB]: the gain change nearest to 0 dB on each side that reaches a crossover.

    Among every phase crossover (-180 deg) python-control found: the largest negative (a
    decrease) and the smallest positive (an increase); None when there is none on that side.
    """
    vals = [v for v in (_num(x) for x in margins_db) if v is not None]
    neg = [v for v in vals if v < 0]
    pos = [v for v in vals if v > 0]
    return (max(neg) if neg else None), (min(pos) if pos else None)


def headline(suite: Suite, scenario: str, acceptance: dict[str, Any], metrics: dict) -> tuple:
    """(name, value) of the number a table shows for a cell (see ``SuiteFile.headline``)."""
    what = suite.file.headline.get(scenario)
    if what is None:
        failed = [k for k, c in acceptance.items() if not c["pass"]]
        what = failed[0] if failed else next(iter(acceptance), "iae")
    if what in acceptance:
        return what, _num(acceptance[what]["value"])
    return what, _num(metrics.get(what))


def cell_rows(suite: Suite, group: Group, rec: dict[str, Any], run_dir: str) -> list[dict]:
    """One row per controller of a finished group (see :data:`ROW_DOC` in the docs)."""
    summary, margins = rec["summary"], rec["margins"]
    acc_all = summary.get("acceptance", {})
    rows = []
    for lab in group.labels:
        run = summary["runs"][lab]
        acc = acc_all.get(lab, {})
        failed = [k for k, c in acc.items() if not c["pass"]]
        name, value = headline(suite, group.scenario.name, acc, run["metrics"])
        row: dict[str, Any] = {
            "group": group.key,
            "scenario": group.scenario.name,
            "scenario_source": summary["scenario"]["source"],
            "vehicle": group.vehicle,
            "controller": lab,
            "law": run["controller"],
            "termination": run["termination"],
            "completed": run["termination"] == "completed",
            "termination_time": _num(run["termination_time"]),
            "criteria": len(acc),
            "acceptance_pass": (not failed) if acc else None,
            "failed_criteria": ",".join(failed),
            "headline": name,
            "headline_value": value,
        }
        for m in METRIC_COLUMNS:
            v = run["metrics"].get(m)
            row[m] = v if isinstance(v, str) or v is None else _num(v)
        mb = margins.get(lab)
        row["linearised"] = bool(mb and mb.get("linearised"))
        for col in MARGIN_COLUMNS:
            row[col] = None
        if row["linearised"]:
            for ax in AXES:
                for k in MARGIN_KEYS:
                    row[f"{k}_{ax}"] = _num(mb["axes"][ax].get(k))
                down, up = gain_margin_sides(mb["axes"][ax].get("gain_margins_db") or [])
                row[f"gain_margin_down_db_{ax}"], row[f"gain_margin_up_db_{ax}"] = down, up
            row["engine_hinf_norm"] = _num(mb.get("engine_hinf_norm"))
            row["engine_hinf_freq_hz"] = _num(mb.get("engine_hinf_freq_hz"))
        row["run_dir"] = run_dir
        row["summary_json"] = f"{run_dir}/summary.json"
        row["csv"] = f"{run_dir}/{run['csv']}"
        row["margins_json"] = f"{run_dir}/margins.json" if mb else None
        rows.append(row)
    return rows


def sweep_block(summary: dict[str, Any], folder: str) -> dict[str, Any]:
    """Per controller: runs, successes and the success rate's 95 % Clopper-Pearson interval."""
    from quad_ctrl.stats import clopper_pearson

    out = {}
    for lab, st in summary["controllers"].items():
        n, rate = st["runs"], st["success_rate"]
        k = round(rate * n) if rate is not None else 0
        lo, hi = clopper_pearson(k, n) if n else (None, None)
        out[lab] = {
            "runs": n,
            "successes": k,
            "success_rate": rate,
            "success_ci95": [lo, hi],
            "success_ci95_kind": "exact two-sided 95 % Clopper-Pearson interval of the success "
            "probability (quad_ctrl.stats.clopper_pearson)",
        }
    return {
        "folder": folder,
        "summary_json": f"{folder}/summary.json",
        "runs_parquet": f"{folder}/runs.parquet",
        "success_rule": summary["success_rule"],
        "controllers": out,
    }
