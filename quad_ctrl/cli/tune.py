"""``quad-ctrl tune``: gain design from a tune file into a folder (resumable)."""

from __future__ import annotations

import argparse
import sys

from quad_ctrl.cli.exits import EXIT_OK
from quad_ctrl.errors import escape_text


def _cmd_tune(args: argparse.Namespace) -> int:
    from quad_ctrl.cli.run import print_vehicle_notes
    from quad_ctrl.studies.sweep.scheduler import scheduler_client
    from quad_ctrl.studies.tune import load_tune, tune
    from quad_ctrl.studies.tune.figures import cost_label, stat_label

    t = load_tune(args.tune, overrides=args.overrides)
    print_vehicle_notes(t.base)
    tf = t.file
    with scheduler_client(args.scheduler) as client:  # checked before any folder is made
        res = tune(
            t,
            args.out,
            resume=args.resume,
            force=args.force,
            scheduler=client,
            max_memory=args.max_memory,
            worker_wait=args.worker_wait,
        )
    what = f"{stat_label(tf)} of {cost_label(tf)}"
    print(f"{'gains':<8} {'objective train':>16} {'objective test':>15} "
          f"{'success train':>14} {'success test':>13}  feasible (train)")  # fmt: skip
    for name, tr, te in (("initial", res.initial_train, res.initial_test),
                         ("tuned", res.best_train, res.best_test)):  # fmt: skip
        print(f"{name:<8} {tr.objective:>16.6g} {te.objective:>15.6g} "
              f"{tr.success_share:>14.3f} {te.success_share:>13.3f}  {tr.feasible}")  # fmt: skip
    from quad_ctrl.stats import success_text

    for name, tr, te in (("initial", res.initial_train, res.initial_test),
                         ("tuned", res.best_train, res.best_test)):  # fmt: skip
        for part, sc, n in (("train", tr, tf.draws.n_train), ("test", te, tf.draws.n_test)):
            print(f"success {name} {part}: {success_text(round(sc.success_share * n), n)}")
    best = ", ".join(f"{n} = {v:.6g}" for n, v in zip(res.parameters, res.best, strict=True))
    start = " (the initial gains: no candidate scored lower)" if res.best_is_initial else ""
    print(f"objective: {what} (measured over the draws); success: share of the draws that "
          f"completed and met every criterion (feasible: >= {tf.constraints.min_success:g}"
          f"{' and the H-infinity bound' if tf.constraints.max_linear_hinf_norm else ''}); "
          f"tuned: {best}{start}")  # fmt: skip
    if not res.best_train.feasible:
        print(
            f"quad-ctrl: tune {escape_text(tf.name)}: no candidate met the constraints on the "
            f"training draws (the tuned gains are the least infeasible: violation "
            f"{res.best_train.violation:.3g}); best.toml holds them",
            file=sys.stderr,
        )
    print(
        f"wrote {res.out}/tune.json, best.toml, history.parquet, convergence.png, "
        f"before_after.png ({res.generations_run} generations, stopped by {res.stopped_by})"
    )
    return EXIT_OK
