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
        extras=not args.loop_only,
        setup_large=args.setup,
    )
    if args.json:
        print(strictjson.dumps(res))
    else:
        for k, v in res.items():
            print(f"{k:>26}: {v}")
    return EXIT_OK
