"""``quad-ctrl sweep``: run a sweep file into a folder (resumable), table and figures."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from quad_ctrl.cli.exits import EXIT_OK
from quad_ctrl.errors import escape_text


def success_rule_text(rule: dict[str, Any], scenario_band: float) -> str:
    """What a sweep's run counts as a success, in words (its ``success_rule``)."""
    if rule["rule"] == "completed":
        return "the run completed (no early termination)"
    band = rule["band"]
    which = "the sweep's band" if band is not None else "the base scenario's settling_band"
    return (
        f"the run completed with its final attitude error within {band or scenario_band:g} rad "
        f"({which})"
    )


def _cmd_sweep(args: argparse.Namespace) -> int:
    from quad_ctrl.cli.run import print_vehicle_notes
    from quad_ctrl.resources import check_sweep
    from quad_ctrl.studies.sweep.folder import sweep_into
    from quad_ctrl.studies.sweep.schema import load_sweep, total_runs

    sweep = load_sweep(args.sweep, overrides=args.overrides)
    print_vehicle_notes(sweep.base)  # once: the base vehicle's warnings and rotor layout
    n_runs = total_runs(sweep.file)
    labels = list(sweep.file.controllers or [c.label for c in sweep.base.controllers])
    check_sweep(sweep, n_runs, len(labels), max_memory=args.max_memory)
    if args.scheduler is not None:  # '' is refused, not taken for "run here"
        from quad_ctrl.studies.sweep.scheduler import require_cluster

        require_cluster(args.scheduler)  # before any folder is made
    print(  # which base file: a path given wins over a shipped name
        f"quad-ctrl: sweep {escape_text(sweep.file.name)}: base scenario "
        f"{escape_text(sweep.base.source)}",
        file=sys.stderr,
    )
    out_path = args.out or Path("runs") / "sweeps" / sweep.file.name
    from quad_ctrl.studies.sweep.scheduler import scheduler_client

    with scheduler_client(args.scheduler) as client:
        summary = sweep_into(
            sweep, out_path, resume=args.resume, force=args.force, csv=args.csv,
            scheduler=client, max_memory=args.max_memory, worker_wait=args.worker_wait,
        )  # fmt: skip
    from quad_ctrl.stats import success_text

    stats, timing = summary["controllers"], summary["timing"]
    for lab, st in stats.items():
        success = success_text(st["successes"], st["runs"])
        print(f"{lab:<14} runs {st['runs']:>6}  success {success}")
    band = sweep.base.file.metrics.settling_band
    print(f"success: {success_rule_text(summary['success_rule'], band)}")
    print(
        f"wrote {summary['folder']}/runs.parquet, summary.json and figures/ "
        f"({timing['wall_s']:.1f} s)"
    )
    return EXIT_OK
