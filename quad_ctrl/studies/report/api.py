"""``quad_ctrl.report``: a suite file in, a comparison report a paper can cite out.

Folder (``DIR``, default ``runs/reports/<name>/``):

* ``report.md``, ``report.html`` (self-contained: figures embedded), ``report.json`` (the same
  numbers), ``results.parquet`` (one row per cell: scenario x vehicle x controller);
* ``runs/<scenario>@<vehicle>/``: a run folder per group as ``quad-ctrl run --plots`` writes it
  (``summary.json``, ``<label>.csv``, the run figures) plus ``margins.json``, ``bode.png``,
  ``nyquist.png``;
* ``sweeps/<sweep>@<vehicle>/``: a sweep folder per sweep as ``quad-ctrl sweep`` writes it.
"""

from __future__ import annotations

import os
import platform
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from quad_ctrl import signals
from quad_ctrl.studies.report.schema import Suite, load_suite

__all__ = ["OUTPUTS", "ReportResult", "report"]

#: the report's own files (besides its run and sweep folders)
OUTPUTS = ("report.md", "report.html", "report.json", "results.parquet")

NUMBERS_NOTE = (
    "Every number is measured on the simulated runs of this folder (the runs' summary.json, "
    "margins.json and the sweeps' summary.json hold each one; results.parquet has a row per "
    "cell naming its files), except the margins, which are properties of the engine's "
    "linearisation about the operating point each margins.json states (discrete time at the "
    "control period, loop broken at the plant input (torque) per axis with the other two "
    "closed), and the sweeps' intervals, which are exact 95 % Clopper-Pearson intervals of the "
    "success probability."
)
MATRIX_NOTE = (
    "Each cell: pass, or FAIL with the failed acceptance criteria of the scenario file (a run "
    "that did not complete fails every criterion; its termination is added), then the "
    "headline value: the criterion (or metric) the suite's [headline] names for that scenario, "
    "else the first failed criterion, else the first criterion; '<1e-4' below 1e-4."
)


@dataclass(frozen=True)
class ReportResult:
    """A finished report: its folder, its report.json content, and what ran anew."""

    out: Path
    doc: dict[str, Any]
    groups_run: int
    groups_reused: int
    sweeps_run: int


def _git_commit() -> tuple[str | None, bool | None]:
    """(HEAD, dirty) of the checkout holding the package, or (None, None)."""
    root = Path(__file__).resolve().parents[3]
    if not (root / ".git").exists():
        return None, None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=20, check=True).stdout.strip()  # fmt: skip
        status = ["git", "-C", str(root), "status", "--porcelain", "--", "quad_ctrl"]
        dirty = subprocess.run(status, capture_output=True, text=True, timeout=20,
                               check=True).stdout  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None, None
    return head or None, bool(dirty.strip())


def _machine() -> str:
    model = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{platform.system()} {platform.machine()}, {os.cpu_count()} CPUs"
            f"{f' ({model})' if model else ''}, Python {platform.python_version()}")  # fmt: skip


def _header(suite: Suite, command: str | None) -> dict[str, Any]:
    from quad_ctrl import __version__

    head, dirty = _git_commit()
    return {
        "version": __version__,
        "git_commit": None if head is None else head + (" (modified)" if dirty else ""),
        "machine": _machine(),
        "date_utc": datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S"),
        "command": command or shlex.join(["python", *sys.argv]),
        "suite": suite.source,
    }


def report(
    suite_or_path: Suite | str | Path,
    out: str | Path | None = None,
    *,
    resume: bool = False,
    force: bool = False,
    scheduler: Any = None,
    max_memory: int | None = None,
    worker_wait: float = 30.0,
    command: str | None = None,
    progress: bool = True,
) -> ReportResult:
    """Run a suite and write its report folder (see the module docstring).

    Args:
        suite_or_path: a :class:`~quad_ctrl.studies.report.schema.Suite` or a suite file.
        out: the folder (default ``runs/reports/<name>/``).
        resume: reuse every finished group whose identity (scenario, vehicle, labels, version)
            matches and whose files are as the folder's manifest records them (a missing one:
            the group is run again; a changed one: OutputError), and every finished sweep
            chunk; redo the rest.
        force: write into a folder holding other files (they stay untouched).
        scheduler: a Dask client for the sweeps (runs and margins run here).
        max_memory: ``--max-memory`` [bytes].
        worker_wait: with a scheduler, seconds to wait without workers.
        command: the command line for the header (default: this process's).
        progress: a line per group on stderr.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    from quad_ctrl.outputs import OutputDir, strictjson
    from quad_ctrl.studies.report.execute import finished_group, run_group
    from quad_ctrl.studies.report.render import html_text, markdown_text
    from quad_ctrl.studies.report.tables import cell_rows, sweep_block
    from quad_ctrl.studies.sweep.folder import sweep_into

    suite = suite_or_path if isinstance(suite_or_path, Suite) else load_suite(suite_or_path)
    sf = suite.file
    out_path = Path(out) if out is not None else Path("runs") / "reports" / sf.name
    t0 = time.perf_counter()
    header = _header(suite, command)
    rows: list[dict[str, Any]] = []
    groups_doc, sweeps_doc = [], []
    ran = reused = 0
    with OutputDir(out_path, force=force, resume=resume, command="report") as od:
        od.claim(list(OUTPUTS))
        if suite.groups:
            od.prepare_dir("runs")
        if suite.sweeps:
            od.prepare_dir("sweeps")
        for i, g in enumerate(suite.groups):
            signals.raise_if_requested()
            rel = f"runs/{g.key}"
            st = sf.studies
            figs = suite.figures if st.plots else ()
            rec = finished_group(od.path / rel, g, st.margins, figs) if resume else None
            if rec is None:
                if progress:
                    print(f"quad-ctrl: report {sf.name}: [{i + 1}/{len(suite.groups)}] {g.key} "
                          f"({', '.join(g.labels)})", file=sys.stderr)  # fmt: skip
                rec = run_group(od.path / rel, g, margins=st.margins, figures=figs,
                                force=force, max_memory=max_memory)  # fmt: skip
                ran += 1
            else:
                reused += 1
            cells = cell_rows(suite, g, rec, rel, root=str(od.path))
            rows += cells
            figs = [f for f in rec["summary"]["files"] if f.endswith(".png")]
            cdoc = {}
            for c in cells:
                lab = c["controller"]
                cdoc[lab] = dict(c, acceptance=rec["summary"].get("acceptance", {}).get(lab, {}))
                mb = rec["margins"].get(lab)
                if mb is not None and not mb.get("linearised"):
                    cdoc[lab]["margins_reason"] = mb.get("reason")
            first = next((m for m in rec["margins"].values() if m.get("linearised")), None)
            groups_doc.append({
                "key": g.key, "scenario": g.scenario.name, "vehicle": g.vehicle,
                "scenario_source": rec["summary"]["scenario"]["source"], "run_dir": rel,
                "figures": figs, "cells": cdoc,
                "operating_point": None if first is None else first.get("operating_point"),
                "margins_title": "Margins of the engine's linearisation (" + (
                    first["time_domain"] if first else "none linearised") + "; loop broken at "
                    "the plant input (torque) per axis, the other axes closed; gain margins "
                    "down / up: the gain change to the nearest phase crossover on each side; "
                    "MIMO disk: the balanced disk margin's gain (+/- dB) and phase margins, "
                    "which hold together at all three inputs at once)",
            })  # fmt: skip
        for s in suite.sweeps:
            signals.raise_if_requested()
            rel = f"sweeps/{s.key}"
            if progress:
                print(f"quad-ctrl: report {sf.name}: sweep {s.key}", file=sys.stderr)
            summ = sweep_into(s.sweep, od.path / rel, resume=resume, force=force,
                              scheduler=scheduler, max_memory=max_memory,
                              worker_wait=worker_wait, progress=progress)  # fmt: skip
            block = sweep_block(summ, rel)
            figs = [f for f in summ["files"] if f.endswith(".png")]
            sweeps_doc.append({"key": s.key, "sweep": s.sweep.file.name, "vehicle": s.vehicle,
                               "base_scenario": s.base_name, "figures": figs, **block})  # fmt: skip
        doc = {
            "schema_version": 1,
            "name": sf.name,
            "description": sf.description,
            "header": header,
            "suite": {"source": suite.source, "parsed": sf.model_dump(mode="json")},
            "notes": {"numbers": NUMBERS_NOTE, "matrix": MATRIX_NOTE},
            "groups": groups_doc,
            "sweeps": sweeps_doc,
            "files": [*OUTPUTS],
            "wall_time_s": time.perf_counter() - t0,
        }
        if rows:
            pq.write_table(pa.Table.from_pylist(rows), od.stage("results.parquet"))
        else:
            doc["files"].remove("results.parquet")
        od.stage_text("report.md", markdown_text(doc))
        od.stage_text("report.html", html_text(doc, od.path))
        od.stage_text("report.json", strictjson.dumps(doc, indent=2) + "\n")
        od.commit()
    return ReportResult(out=od.path, doc=doc, groups_run=ran, groups_reused=reused,
                        sweeps_run=len(suite.sweeps))  # fmt: skip
