"""The ``quad-ctrl`` command line: run, list, validate, bench.

Exit codes: 0 every run completed; 1 a run ended abnormally; 2 bad input (scenario, arguments,
paths); 130 interrupted.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from quad_ctrl.errors import ConfigError, OutputError, QuadCtrlError

__all__ = ["main"]

EXIT_OK, EXIT_RUN_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"quad-ctrl: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _seed(text: str) -> int:
    try:
        v = int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seed must be an integer, got {text!r}") from None
    if not 0 <= v <= 2**63 - 1:
        raise argparse.ArgumentTypeError(f"--seed must be in [0, 2^63 - 1], got {v}")
    return v


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="quad-ctrl", description="MuJoCo quadrotor testbed for robust attitude control"
    )
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run a scenario's controllers and write CSV + summary.json")
    r.add_argument("scenario", help="scenario file, or the name of a shipped scenario (e.g. paper)")
    r.add_argument(
        "--controller",
        action="append",
        metavar="NAME",
        help="controller label to run (repeatable; default: all)",
    )
    r.add_argument("--seed", type=_seed, help="override the scenario's seed")
    r.add_argument("--out", metavar="DIR", help="output folder (default: runs/<scenario name>/)")
    r.add_argument(
        "--force",
        action="store_true",
        help="write into a folder holding other files (never touches them)",
    )
    ls = sub.add_parser("list", help="list controllers, disturbances and shipped scenarios")
    ls.add_argument("--json", action="store_true", help="print one JSON object")
    v = sub.add_parser("validate", help="check a scenario file without running it")
    v.add_argument("scenario")
    b = sub.add_parser("bench", help="closed-loop speed against bare mj_step")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.add_argument("--scenario", default="paper", help="scenario (default: paper)")
    b.add_argument("--repeats", type=int, default=5, help="interleaved repetitions (best is kept)")
    b.add_argument("--duration", type=float, default=5.0, help="simulated seconds per repetition")
    return p


def _resolve(name: str) -> str:
    from quad_ctrl.paths import shipped_scenarios

    p = Path(name)
    if p.exists() or p.suffix == ".toml" or "/" in name:
        return name
    shipped = shipped_scenarios()
    if name in shipped:
        return str(shipped[name])
    return name


def _cmd_run(args: argparse.Namespace) -> int:
    from quad_ctrl.outputs import OutputDir, format_table, write_run
    from quad_ctrl.runner import Simulation
    from quad_ctrl.scenario import load_scenario

    sc = load_scenario(_resolve(args.scenario))
    if args.seed is not None:
        sc = dataclasses.replace(sc, file=sc.file.model_copy(update={"seed": args.seed}))
    labels = args.controller or [c.label for c in sc.controllers]
    seen: set[str] = set()
    for lab in labels:
        if lab in seen:
            raise ConfigError(f"--controller {lab}: given twice")
        seen.add(lab)
        sc.controller(lab)  # unknown label: ConfigError listing the valid ones
    out = OutputDir(args.out or Path("runs") / sc.name, force=args.force)
    out.claim([f"{lab}.csv" for lab in labels] + ["summary.json"])
    results = {}
    for lab in labels:
        sim = Simulation(sc, sc.controller(lab))
        results[lab] = sim.run()
    write_run(out, sc, results)
    print(f"scenario {sc.name} ({sc.source}), seed {sc.file.seed}")
    print(format_table(results))
    print(f"wrote {out.path}/summary.json and {len(results)} CSV file(s)")
    failed = [r for r in results.values() if not r.completed]
    for r in failed:
        print(f"quad-ctrl: {r.label}: {r.termination}: {r.message}", file=sys.stderr)
    return EXIT_RUN_FAILED if failed else EXIT_OK


def _cmd_list(args: argparse.Namespace) -> int:
    from quad_ctrl.controllers import CONTROLLERS
    from quad_ctrl.disturbances import DISTURBANCES
    from quad_ctrl.paths import shipped_scenarios

    data = {
        "controllers": CONTROLLERS.names(),
        "disturbances": DISTURBANCES.names(),
        "scenarios": list(shipped_scenarios()),
    }
    if args.json:
        print(json.dumps(data))
        return EXIT_OK
    for key, names in data.items():
        print(f"{key}:")
        for n in names:
            origin = ""
            if key == "controllers" and CONTROLLERS.origin(n) != "quad_ctrl":
                origin = f"  ({CONTROLLERS.origin(n)})"
            print(f"  {n}{origin}")
    return EXIT_OK


def _cmd_validate(args: argparse.Namespace) -> int:
    from quad_ctrl.scenario import load_scenario

    sc = load_scenario(_resolve(args.scenario))
    labels = ", ".join(f"{c.label} ({c.name})" for c in sc.controllers)
    print(
        f"ok: {sc.source}: scenario {sc.name}, {sc.n_steps} physics steps of "
        f"{sc.file.physics.timestep} s, controllers: {labels}, "
        f"{len(sc.disturbances)} disturbance(s)"
    )
    return EXIT_OK


def _cmd_bench(args: argparse.Namespace) -> int:
    from quad_ctrl.bench import bench

    if args.repeats < 1 or not args.duration > 0:
        raise ConfigError("bench: --repeats must be >= 1 and --duration > 0")
    res = bench(_resolve(args.scenario), repeats=args.repeats, duration=args.duration)
    if args.json:
        print(json.dumps(res))
    else:
        for k, v in res.items():
            print(f"{k:>26}: {v}")
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``quad-ctrl``; returns the exit code."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
        handler = {
            "run": _cmd_run,
            "list": _cmd_list,
            "validate": _cmd_validate,
            "bench": _cmd_bench,
        }
        return handler[args.cmd](args)
    except (ConfigError, OutputError) as exc:
        print(f"quad-ctrl: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except QuadCtrlError as exc:
        print(f"quad-ctrl: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("quad-ctrl: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
