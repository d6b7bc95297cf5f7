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
    "run_row",
    "settling_definition",
    "sweep_block",
]

#: scalar metrics of a run (summary.json ``runs.<label>.metrics``), one column each
METRIC_COLUMNS = tuple(f.name for f in dataclasses.fields(Metrics) if f.name != "saturation_counts")
#: margin columns: ``<key>_<axis>`` per axis, then the engine H-infinity norm
MARGIN_COLUMNS = (
    *(f"{k}_{ax}" for ax in AXES for k in MARGIN_KEYS),
    *(f"gain_margin_{side}_db_{ax}" for ax in AXES for side in ("down", "up")),
    "disk_margin_alpha",
    "disk_gain_margin_db",
    "disk_phase_margin_deg",
    "engine_hinf_norm",
    "engine_hinf_freq_hz",
)


#: metrics whose value is a word (the settling definition), not a number
WORD_METRICS = ("settling_band_kind", "settling_event")


def _metric(v: Any, source: str, lab: str, name: str) -> float | str | None:
    """A metric read back from ``source`` (a summary.json): a number (NaN kept), a word, None.

    Raises:
        ConfigError: any other value (an edited file), naming the file, key and value.
    """
    if v is None:
        return None
    if name in WORD_METRICS and isinstance(v, str):
        return v
    if isinstance(v, int | float) and not isinstance(v, bool):
        return float(v)
    from quad_ctrl.errors import ConfigError, escape_text

    what = "a word or null" if name in WORD_METRICS else "a number or null"
    raise ConfigError(
        f"{escape_text(source)}: runs.{escape_text(lab)}.metrics.{name} = "
        f"{escape_text(repr(v))[:80]} is not {what} (the file was edited?); not read"
    )


def settling_definition(metrics: dict[str, Any]) -> str:
    """What a run's settling time measures (event and band), as ``run`` prints it.

    ``metrics``: the run's metrics (its summary's ``metrics`` or a row of them).
    """
    import types

    from quad_ctrl.outputs.table import settling_note

    keys = ("settling_band", "settling_band_kind", "settling_band_fraction",
            "settling_event", "settling_event_time", "position_settling_band")  # fmt: skip
    ns = types.SimpleNamespace(**{k: metrics.get(k) for k in keys})
    return settling_note(ns).removeprefix("settle: ")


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


def headline(
    chosen: str | None, acceptance: dict[str, Any], metrics: dict[str, Any]
) -> tuple[str, float | None]:
    """(name, value) of the number a table shows for a run.

    ``chosen`` (the suite's ``[headline]`` for the scenario) if given, else the first failed
    criterion, else the first criterion, else ``iae``; a criterion gives its measured value.
    """
    what = chosen
    if what is None:
        failed = [k for k, c in acceptance.items() if not c["pass"]]
        what = failed[0] if failed else next(iter(acceptance), "iae")
    if what in acceptance:
        return what, _num(acceptance[what]["value"])
    return what, _num(metrics.get(what))


def run_row(
    summary: dict[str, Any],
    lab: str,
    margins: dict[str, Any] | None,
    chosen: str | None,
    *,
    source: str = "summary.json",
) -> dict[str, Any]:
    """The row of run ``lab`` of a run folder's ``summary.json`` (and its margins block).

    ``source``: that file's path, for messages. A metric that is not a number (NaN kept: it
    prints ``nan``) or null, or a termination quad-ctrl does not have, is refused (ConfigError
    naming the file, key and value).
    """
    from quad_ctrl.errors import ConfigError, escape_text
    from quad_ctrl.sim.outcome import TERMINATIONS

    run = summary["runs"][lab]
    if run["termination"] not in TERMINATIONS.values():
        raise ConfigError(
            f"{escape_text(source)}: runs.{escape_text(lab)}.termination = "
            f"{escape_text(repr(run['termination']))[:80]} is not a termination quad-ctrl "
            f"has ({', '.join(sorted(TERMINATIONS.values()))}); not read"
        )
    acc = summary.get("acceptance", {}).get(lab, {})
    failed = [k for k, c in acc.items() if not c["pass"]]
    name, value = headline(chosen, acc, run["metrics"])
    row: dict[str, Any] = {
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
        row[m] = _metric(run["metrics"].get(m), source, lab, m)
    row["settling_definition"] = settling_definition(row)
    mb = margins
    row["linearised"] = bool(mb and mb.get("linearised"))
    for col in MARGIN_COLUMNS:
        row[col] = None
    if mb and row["linearised"]:
        for ax in AXES:
            for k in MARGIN_KEYS:
                row[f"{k}_{ax}"] = _num(mb["axes"][ax].get(k))
            down, up = gain_margin_sides(mb["axes"][ax].get("gain_margins_db") or [])
            row[f"gain_margin_down_db_{ax}"], row[f"gain_margin_up_db_{ax}"] = down, up
        disk = mb.get("disk_margin") or {}
        row["disk_margin_alpha"] = _num(disk.get("alpha"))
        row["disk_gain_margin_db"] = _num(disk.get("gain_margin_db"))
        row["disk_phase_margin_deg"] = _num(disk.get("phase_margin_deg"))
        row["engine_hinf_norm"] = _num(mb.get("engine_hinf_norm"))
        row["engine_hinf_freq_hz"] = _num(mb.get("engine_hinf_freq_hz"))
    return row


def cell_rows(
    suite: Suite, group: Group, rec: dict[str, Any], run_dir: str, *, root: str = ""
) -> list[dict]:
    """One row per controller of a finished group (the columns: README "report").

    ``root``: the report folder, for messages (``run_dir`` is relative to it).
    """
    summary, margins = rec["summary"], rec["margins"]
    rows = []
    for lab in group.labels:
        mb = margins.get(lab)
        row: dict[str, Any] = {
            "group": group.key,
            "scenario": group.scenario.name,
            "scenario_source": summary["scenario"]["source"],
            "vehicle": group.vehicle,
        }
        chosen = suite.file.headline.get(group.scenario.name)
        source = f"{root}/{run_dir}/summary.json" if root else f"{run_dir}/summary.json"
        row.update(run_row(summary, lab, mb, chosen, source=source))
        row["run_dir"] = run_dir
        row["summary_json"] = f"{run_dir}/summary.json"
        row["csv"] = f"{run_dir}/{summary['runs'][lab]['csv']}"
        row["margins_json"] = f"{run_dir}/margins.json" if mb else None
        rows.append(row)
    return rows


def sweep_block(summary: dict[str, Any], folder: str) -> dict[str, Any]:
    """Per controller: runs, successes and the success rate's 95 % Clopper-Pearson interval."""
    from quad_ctrl.stats import CI95_KIND, clopper_pearson

    out = {}
    for lab, st in summary["controllers"].items():
        n, rate = st["runs"], st["success_rate"]
        k = st.get("successes", round(rate * n) if rate is not None else 0)  # older summaries
        lo, hi = clopper_pearson(k, n) if n else (None, None)
        out[lab] = {
            "runs": n,
            "successes": k,
            "success_rate": rate,
            "success_ci95": [lo, hi],
            "success_ci95_kind": CI95_KIND,
        }
    return {
        "folder": folder,
        "summary_json": f"{folder}/summary.json",
        "runs_parquet": f"{folder}/runs.parquet",
        "success_rule": summary["success_rule"],
        "controllers": out,
    }
