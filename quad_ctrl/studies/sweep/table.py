"""Collecting a finished sweep: runs.parquet (and runs.csv) from its chunks, summary statistics."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pyarrow.parquet as pq

from quad_ctrl import signals
from quad_ctrl.errors import OutputError, escape_text
from quad_ctrl.studies.sweep.chunks import _chunk_key, _chunk_name, _chunk_ok, _sweep_jobs
from quad_ctrl.studies.sweep.draws import draw
from quad_ctrl.studies.sweep.schema import METRICS, Sweep, total_runs

__all__ = ["collect"]


def collect(sweep: Sweep, out: Any, *, csv: bool) -> tuple[list[str], dict[str, Any]]:
    """Stage runs.parquet (and runs.csv) from the chunks; per-controller summary statistics.

    Reads exactly the sweep's chunks, in run order, each verified: the table has exactly
    runs x controllers rows, every (run, controller) once.

    Args:
        sweep: the sweep.
        out: the folder's :class:`quad_ctrl.outputs.OutputDir` (the caller commits), or a path
            (opened and committed here).
        csv: also write runs.csv.

    Raises:
        OutputError: a chunk is missing or damaged (``--resume`` redoes it).
    """
    from quad_ctrl.outputs import OutputDir
    from quad_ctrl.stats import CI95_KIND, clopper_pearson

    if not isinstance(out, OutputDir):
        with OutputDir(out, resume=True, command="sweep") as od:
            res = collect(sweep, od, csv=csv)
            jobs = _sweep_jobs(sweep, total_runs(sweep.file))
            od.commit(keep=[_chunk_key(lab, c0) for lab, c0 in jobs])
        return res
    import pyarrow.csv as pacsv

    params = draw(sweep)
    n = len(params)
    labels = list(sweep.file.controllers or [c.label for c in sweep.base.controllers])
    tmp = out.stage("runs.parquet")
    tmp_csv = out.stage("runs.csv") if csv else None
    writer = None
    csv_writer = None
    stats: dict[str, dict[str, list[float]]] = {}
    succ: dict[str, list[bool]] = {}
    seen: set[tuple[int, str]] = set()
    valid: dict[str, int] = {}
    first_invalid: dict[str, str] = {}
    rows = 0
    try:
        for lab, c0 in _sweep_jobs(sweep, n):
            signals.raise_if_requested()
            idxs = list(range(c0, min(n, c0 + sweep.file.chunk)))
            t = _chunk_ok(out.path / _chunk_key(lab, c0), lab, idxs, params)
            if t is None:
                raise OutputError(
                    f"{escape_text(out.path)}: chunk {_chunk_name(lab, c0)} is missing or "
                    "damaged; run the sweep again with --resume"
                )
            if writer is None:
                writer = pq.ParquetWriter(tmp, t.schema)
                if tmp_csv is not None:
                    csv_writer = pacsv.CSVWriter(tmp_csv, t.schema)
            writer.write_table(t)
            if csv_writer is not None:
                csv_writer.write_table(t)
            d = t.to_pydict()
            for k in range(t.num_rows):
                seen.add((d["run"][k], lab))
                succ.setdefault(lab, []).append(bool(d["success"][k]))
                if d["termination"][k] != "invalid_parameters":
                    valid[lab] = valid.get(lab, 0) + 1
                else:
                    first_invalid.setdefault(lab, d["message"][k])
                for m in METRICS:
                    v = d[m][k]
                    if v is not None and math.isfinite(v):
                        stats.setdefault(lab, {}).setdefault(m, []).append(v)
            rows += t.num_rows
    finally:
        if writer is not None:
            writer.close()
        if csv_writer is not None:
            csv_writer.close()
    if rows != n * len(labels) or len(seen) != rows:
        raise OutputError(
            f"{escape_text(out.path)}: the chunks hold {rows} rows ({len(seen)} distinct), "
            f"not runs x controllers = {n} x {len(labels)}; run again with --resume"
        )
    written = ["runs.parquet", *(["runs.csv"] if csv else [])]
    summary = {}
    for lab in labels:
        s = succ.get(lab, [])
        summary[lab] = {
            "runs": len(s),
            "valid_runs": valid.get(lab, 0),
            "first_invalid": first_invalid.get(lab),
            "success_rate": float(np.mean(s)) if s else None,
            "successes": int(sum(s)),
            "success_ci95": list(clopper_pearson(int(sum(s)), len(s))) if s else None,
            "success_ci95_kind": CI95_KIND,
            "quantile_method": "linear interpolation between order statistics (numpy's default)",
            "quantiles": {
                m: {str(q): float(np.quantile(v, q)) for q in (0.05, 0.25, 0.5, 0.75, 0.95)}
                for m, v in stats.get(lab, {}).items()
            },
        }
    return written, summary
