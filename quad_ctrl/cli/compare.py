"""``quad-ctrl compare``: finished run folders side by side (a table and overlaid figures)."""

from __future__ import annotations

import argparse
from pathlib import Path

from quad_ctrl.cli.exits import EXIT_OK


def _cmd_compare(args: argparse.Namespace) -> int:
    from quad_ctrl.studies.report.compare import compare_runs, table, table_notes

    out = args.out or Path("runs") / "compare"
    doc = compare_runs(args.run_dir, out, force=args.force)
    head, rows = table(doc)
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    for line in (head, *rows):
        print("  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)).rstrip())
    for line in table_notes(doc):
        print(line)
    for note in doc["notes"]:
        print(f"note: {note}")
    print(f"wrote {doc['out']}/compare.md, compare.json and {len(doc['figures'])} figure(s)")
    return EXIT_OK
