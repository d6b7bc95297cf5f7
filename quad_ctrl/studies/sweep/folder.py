"""A sweep into its folder, as ``quad-ctrl sweep`` writes it: chunks, table, figures, summary."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from quad_ctrl.errors import ConfigError, escape_text
from quad_ctrl.studies.sweep.schema import Sweep

__all__ = ["SWEEP_FILES", "sweep_into"]

#: the files of a sweep folder (besides its chunks and per-parameter figures)
SWEEP_FILES = ("runs.parquet", "summary.json", "runs.csv", "figures/metrics.png")


def sweep_into(
    sweep: Sweep,
    out_path: str | Path,
    *,
    resume: bool = False,
    force: bool = False,
    csv: bool = False,
    scheduler: Any = None,
    max_memory: int | None = None,
    worker_wait: float = 30.0,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or finish, with ``resume``) ``sweep`` into ``out_path``; returns its summary.json.

    ``scheduler`` is a Dask client (None: here). ConfigError when every run's parameters are
    invalid (nothing is written then).
    """
    from quad_ctrl.outputs import OutputDir, strictjson
    from quad_ctrl.outputs.summary import versions
    from quad_ctrl.studies.sweep.chunks import _chunk_key, _sweep_jobs
    from quad_ctrl.studies.sweep.plotting import stage_figures
    from quad_ctrl.studies.sweep.run import run_sweep
    from quad_ctrl.studies.sweep.schema import total_runs
    from quad_ctrl.studies.sweep.table import collect

    n_runs = total_runs(sweep.file)
    labels = list(sweep.file.controllers or [c.label for c in sweep.base.controllers])
    with OutputDir(out_path, force=force, resume=resume, command="sweep") as out:
        out.claim(list(SWEEP_FILES))
        timing = run_sweep(
            sweep, out, resume=resume, scheduler=scheduler, max_memory=max_memory,
            worker_wait=worker_wait, progress=progress,
        )  # fmt: skip
        written, stats = collect(sweep, out, csv=csv)
        if all(st["valid_runs"] == 0 for st in stats.values()):
            raise ConfigError(
                f"{escape_text(sweep.source)}: every run has invalid parameters "
                f"(e.g. {escape_text(stats[labels[0]].get('first_invalid', ''))}); no figures or "
                "summary written"
            )
        written += stage_figures(sweep, out)
        summary = {
            "schema_version": 1,
            "sweep": {"source": sweep.source, "parsed": sweep.file.model_dump(mode="json")},
            "base_scenario": sweep.base.source,
            **({"overrides": list(sweep.base.overrides)} if sweep.base.overrides else {}),
            "seed": sweep.file.seed,
            "versions": versions(),
            "success_rule": sweep.file.success.model_dump(mode="json"),
            "controllers": stats,
            "timing": {
                **timing,
                "vehicle_steps_per_s": timing["vehicle_steps"] / timing["wall_s"]
                if timing["wall_s"] > 0
                else None,
            },
        }
        out.stage_text("summary.json", strictjson.dumps(summary, indent=2) + "\n")
        out.commit(keep=[_chunk_key(lab, c0) for lab, c0 in _sweep_jobs(sweep, n_runs)])
    summary["folder"] = str(out.path)
    summary["files"] = written
    return summary
