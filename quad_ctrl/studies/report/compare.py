"""``quad-ctrl compare``: finished run folders side by side, with the report's tables and figures.

Each run folder (as ``quad-ctrl run`` or a report writes it) is read through the one checked
reader (:func:`quad_ctrl.outputs.plots.load_run_dir`); its runs become rows of the report's
row format (:func:`quad_ctrl.studies.report.tables.run_row`, margins included where the folder
has a ``margins.json``), and the run figures are drawn once with every run overlaid, each
curve named ``<folder>/<label>``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from quad_ctrl.errors import ConfigError, escape_text
from quad_ctrl.studies.report.render import (
    BLANKS_NOTE,
    SHOWN_METRICS,
    _md_table,
    metric_cells,
    settling_column,
    verdict,
)
from quad_ctrl.studies.report.tables import run_row

__all__ = ["COMPARE_FILES", "compare_runs", "table", "table_notes"]

#: the files of a comparison folder (besides the overlaid run figures)
COMPARE_FILES = ("compare.md", "compare.json")
#: most run folders one comparison reads
MAX_RUN_DIRS = 64


def _names(dirs: list[Path]) -> list[str]:
    """Short unique names: the folder name, else the path as given."""
    base = [d.name or str(d) for d in dirs]
    return [b if base.count(b) == 1 else str(d) for b, d in zip(base, dirs, strict=True)]


def _margins(run_dir: Path) -> dict[str, Any]:
    try:
        doc = json.loads((run_dir / "margins.json").read_text(encoding="utf-8"))
        ctrl = doc.get("controllers") if isinstance(doc, dict) else None
        return ctrl if isinstance(ctrl, dict) else {}
    except (OSError, ValueError):
        return {}


def _check_schema(run_dir: Path, summary: dict[str, Any]) -> None:
    """Refuse (ConfigError) a summary.json of a schema version this quad-ctrl does not know."""
    from quad_ctrl.outputs.summary import SCHEMA_VERSION

    v = summary.get("schema_version")
    if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= SCHEMA_VERSION:
        raise ConfigError(
            f"{escape_text(run_dir)}/summary.json: schema_version = {escape_text(repr(v))[:40]} "
            f"is not one this quad-ctrl reads (1-{SCHEMA_VERSION}); not compared"
        )


def _merged_facts(facts: list[Any]) -> Any:
    """One run's facts for the overlay: a figure applies if it applies to any folder."""
    import dataclasses

    known = [f for f in facts if f is not None]
    if len(known) != len(facts) or not known:
        return None  # read off the series
    first = known[0]
    merged = {}
    for field in dataclasses.fields(first):
        vals = [getattr(f, field.name) for f in known]
        merged[field.name] = any(vals) if all(isinstance(v, bool) for v in vals) else vals[0]
    return dataclasses.replace(first, **merged)


def compare_runs(
    run_dirs: list[str | Path], out: str | Path, *, force: bool = False
) -> dict[str, Any]:
    """Compare finished run folders into ``out``; returns the content of ``compare.json``."""
    from quad_ctrl.outputs import OutputDir, strictjson
    from quad_ctrl.outputs.figrun import facts_from_summary
    from quad_ctrl.outputs.plots import FIGURES, load_run_dir, write_figures

    dirs = [Path(d) for d in run_dirs]
    if not 1 <= len(dirs) <= MAX_RUN_DIRS:
        raise ConfigError(f"compare: give 1 to {MAX_RUN_DIRS} run folders, got {len(dirs)}")
    resolved = [d.resolve() for d in dirs]
    if len(set(resolved)) != len(resolved):
        raise ConfigError("compare: a run folder is given twice")
    names = _names(dirs)
    series_all: dict[str, Any] = {}
    runs: list[dict[str, Any]] = []
    scenarios = []
    folder_facts: list[Any] = []
    for name, d in zip(names, dirs, strict=True):
        series, summary = load_run_dir(d)  # regular files inside the folder only, checked
        _check_schema(d, summary)
        folder_facts.append(facts_from_summary(summary))
        margins = _margins(d)
        scen = summary.get("scenario", {}).get("parsed", {}).get("name")
        overrides = summary.get("overrides", [])  # the run's --set, part of what it ran
        overrides = [str(o) for o in overrides] if isinstance(overrides, list) else []
        scenarios.append((scen, tuple(overrides)))
        for lab in summary["runs"]:
            key = f"{name}/{lab}"
            series_all[key] = series[lab]
            try:
                row = run_row(summary, lab, margins.get(lab), None, source=f"{d}/summary.json")
            except (KeyError, TypeError, AttributeError) as exc:
                raise ConfigError(
                    f"{escape_text(d)}/summary.json: runs.{escape_text(lab)} is not a run "
                    f"quad-ctrl wrote ({escape_text(exc)})"
                ) from None
            runs.append({"run": key, "folder": str(d), "scenario": scen,
                         "overrides": overrides, **row})  # fmt: skip
    notes = []
    if len(set(scenarios)) > 1:
        notes.append(
            "the folders hold different scenarios ("
            + ", ".join(sorted({_scenario_cell(*s) for s in scenarios}))
            + "): the rows compare different tasks"
        )
    bands = sorted({r["settling_definition"] for r in runs})
    if len(bands) > 1:
        notes.append(
            "the runs' settling times use different bands or events ("
            + "; ".join(bands)
            + "): the rows compare different tasks"
        )
    doc = {"schema_version": 1, "runs": runs, "notes": notes, "folders": [str(d) for d in dirs]}
    with OutputDir(out, force=force, command="compare") as od:
        od.claim([*COMPARE_FILES, *FIGURES])
        rotors = any(s.get("f") is not None for s in series_all.values())
        facts = _merged_facts(folder_facts)
        figs = write_figures(od.path, series_all, rotor_limits=None if not rotors else (0.0, 4.0),
                             staging=od, facts=facts)  # fmt: skip
        doc["figures"] = figs
        od.stage_text("compare.json", strictjson.dumps(doc, indent=2) + "\n")
        od.stage_text("compare.md", _markdown(doc))
        od.commit()
    doc["out"] = str(od.path)
    return doc


def table(doc: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """The comparison table: a row per run, the report's measured columns.

    Each settling time is tagged with its definition's number (:func:`table_notes`).
    """
    head = ["run", "scenario", "law", "result", *(t for _, t in SHOWN_METRICS), "termination"]
    settle, _ = settling_column(doc["runs"])
    rows = [
        [r["run"], _scenario_cell(r["scenario"], r.get("overrides", ())), r["law"], verdict(r),
         *metric_cells(r, st), r["termination"]]
        for r, st in zip(doc["runs"], settle, strict=True)
    ]  # fmt: skip
    return head, rows


def table_notes(doc: dict[str, Any]) -> list[str]:
    """The lines under the table: each settling definition, then what ``-`` and ``nan`` mean."""
    return [*settling_column(doc["runs"], differ_line=False)[1], BLANKS_NOTE]


def _scenario_cell(name: Any, overrides: Any) -> str:
    """The scenario's name with the run's ``--set`` overrides, e.g. ``paper (--set a=3)``."""
    sets = " ".join(f"--set {o}" for o in overrides)
    return f"{name} ({sets})" if sets else str(name)


def _markdown(doc: dict[str, Any]) -> str:
    out = ["# Comparison", "", *(f"- {f}" for f in doc["folders"]), ""]
    out += [f"Note: {n}." for n in doc["notes"]] + ([""] if doc["notes"] else [])
    out += ["Measured on each run (its folder's summary.json):", ""]
    out += [*_md_table(*table(doc)), ""]
    out += [*(f"- {n}" for n in table_notes(doc)), ""]
    out += [f"![{f}]({f})" for f in doc["figures"]]
    return "\n".join(out).rstrip() + "\n"
