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
from quad_ctrl.studies.report.render import SHOWN_METRICS, _md_table, fmt, verdict
from quad_ctrl.studies.report.tables import run_row

__all__ = ["COMPARE_FILES", "compare_runs"]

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
                row = run_row(summary, lab, margins.get(lab), None)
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
    """The comparison table: a row per run, the report's measured columns."""
    head = ["run", "scenario", "law", "result", *(t for _, t in SHOWN_METRICS), "termination"]
    rows = [
        [r["run"], _scenario_cell(r["scenario"], r.get("overrides", ())), r["law"], verdict(r),
         *(fmt(r[m]) for m, _ in SHOWN_METRICS), r["termination"]]
        for r in doc["runs"]
    ]  # fmt: skip
    return head, rows


def _scenario_cell(name: Any, overrides: Any) -> str:
    """The scenario's name with the run's ``--set`` overrides, e.g. ``paper (--set a=3)``."""
    sets = " ".join(f"--set {o}" for o in overrides)
    return f"{name} ({sets})" if sets else str(name)


def _markdown(doc: dict[str, Any]) -> str:
    out = ["# Comparison", "", *(f"- {f}" for f in doc["folders"]), ""]
    out += [f"Note: {n}." for n in doc["notes"]] + ([""] if doc["notes"] else [])
    out += ["Measured on each run (its folder's summary.json):", ""]
    out += [*_md_table(*table(doc)), ""]
    out += [f"![{f}]({f})" for f in doc["figures"]]
    return "\n".join(out).rstrip() + "\n"
