"""``quad-ctrl report``: a suite file into a comparison report (report.md/.html/.json)."""

from __future__ import annotations

import argparse
import shlex
import sys

from quad_ctrl.cli.exits import EXIT_OK, EXIT_RUN_FAILED


def _cmd_report(args: argparse.Namespace) -> int:
    from quad_ctrl.studies.report import load_suite, report
    from quad_ctrl.studies.report.render import verdict
    from quad_ctrl.studies.report.schema import shipped_reports
    from quad_ctrl.studies.sweep.scheduler import scheduler_client

    suite = load_suite(shipped_reports().get(args.suite, args.suite))
    with scheduler_client(args.scheduler) as client:  # checked before any folder is made
        res = report(
            suite, args.out, resume=args.resume, force=args.force, scheduler=client,
            max_memory=args.max_memory, worker_wait=args.worker_wait,
            command=shlex.join(["quad-ctrl", *sys.argv[1:]]),
        )  # fmt: skip
    failed = 0
    for g in res.doc["groups"]:
        for lab, c in g["cells"].items():
            v = verdict(c)
            failed += v != "pass" and c["acceptance_pass"] is not None
            print(f"{g['key']:<32} {lab:<12} {v}")
    from quad_ctrl.stats import success_text

    for s in res.doc["sweeps"]:
        for lab, c in s["controllers"].items():
            print(f"{s['key']:<32} {lab:<12} success {success_text(c['successes'], c['runs'])}")
    print(f"wrote {res.out}/report.md, report.html, report.json, results.parquet "
          f"({res.groups_run} groups run, {res.groups_reused} reused, {res.sweeps_run} sweeps; "
          f"{res.doc['wall_time_s']:.1f} s)")  # fmt: skip
    if failed:
        print(f"quad-ctrl: report: {failed} cell(s) failed their acceptance criteria (the report "
              "says which)", file=sys.stderr)  # fmt: skip
    return EXIT_OK if not failed or not args.strict else EXIT_RUN_FAILED
