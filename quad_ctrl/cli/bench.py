"""``quad-ctrl bench``: the loop's speed against bare MuJoCo stepping."""

from __future__ import annotations

import argparse

from quad_ctrl.cli.exits import EXIT_OK
from quad_ctrl.errors import ConfigError


def _cmd_bench(args: argparse.Namespace) -> int:
    from quad_ctrl.outputs import strictjson  # lazily: numpy is heavy at start-up
    from quad_ctrl.studies.bench import bench

    if args.repeats < 1 or not args.duration > 0:
        raise ConfigError("bench: --repeats must be >= 1 and --duration > 0")
    res = bench(
        args.scenario,
        repeats=args.repeats,
        duration=args.duration,
        controller=args.controller,
        overrides=args.overrides,
        extras=not args.loop_only,
        setup_large=args.setup,
    )
    if args.scaling:
        from quad_ctrl.studies.scaling import scaling_table

        res["scaling"] = scaling_table(repeats=min(args.repeats, 3))
    if args.json:
        print(strictjson.dumps(res))
    else:
        for k, v in res.items():
            if k != "scaling":
                print(f"{k:>26}: {v}")
        for name, block in res.get("scaling", {}).get("scenarios", {}).items():
            print(f"scaling {name} ({block['controller']}, {res['scaling']['duration_s']} s runs):")
            print(f"{'B':>6} {'closed [veh-steps/s]':>22} {'bare batch':>12} {'ratio':>7} "
                  f"{'set-up [ms/run]':>16} {'peak traced [MiB]':>18}")  # fmt: skip
            for r in block["rows"]:
                print(f"{r['vehicles']:>6} {r['vehicle_steps_per_s']:>22,.0f} "
                      f"{r['bare_batch_steps_per_s']:>12,.0f} {r['ratio']:>7.3f} "
                      f"{1e3 * r['setup_s_per_run']:>16.3f} "
                      f"{r['peak_traced_mib']:>18.1f}")  # fmt: skip
    return EXIT_OK
