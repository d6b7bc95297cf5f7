"""The ``quad-ctrl`` command line: run, list, validate, bench.

Exit codes: 0 every run completed; 1 a run ended abnormally; 2 bad input (scenario, arguments,
paths); 130 interrupted (SIGINT); 143 terminated (SIGTERM).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path

from quad_ctrl.errors import ConfigError, OutputError, QuadCtrlError

__all__ = ["main"]

EXIT_OK, EXIT_RUN_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143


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
    r.add_argument("--rrd", metavar="FILE.rrd", help="write a rerun recording of every controller")
    r.add_argument("--video", metavar="FILE.mp4", help="render an offscreen video (.mp4 or .gif)")
    r.add_argument("--fps", type=_positive("--fps"), default=30.0, help="video frames per second")
    r.add_argument("--size", type=_size, default=(640, 480), metavar="WxH", help="video tile size")
    r.add_argument(
        "--slowmo", type=_positive("--slowmo"), default=1.0, metavar="FACTOR", help="slow motion"
    )
    r.add_argument("--plots", metavar="DIR", help="write paper-style PNG figures into DIR")
    sw = sub.add_parser("sweep", help="Monte Carlo / grid sweep of a base scenario")
    sw.add_argument("sweep", metavar="SWEEP.toml")
    sw.add_argument("--out", metavar="DIR", help="output folder (default: runs/sweeps/<name>/)")
    sw.add_argument("--resume", action="store_true", help="finish an interrupted sweep")
    sw.add_argument("--csv", action="store_true", help="also write runs.csv")
    sw.add_argument("--force", action="store_true", help="write into a folder holding other files")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address, or 'local'")
    an = sub.add_parser("analyze", help="L2 gain, region of attraction and HJI check")
    an.add_argument("scenario")
    an.add_argument("--out", metavar="DIR", help="output folder (default: runs/analysis/<name>/)")
    an.add_argument("--controller", action="append", metavar="NAME", help="labels (default: all)")
    an.add_argument(
        "--amplitude", type=_positive("--amplitude"), default=0.5, help="sinusoid amplitude [N m]"
    )
    an.add_argument("--fmin", type=_positive("--fmin"), default=0.1, help="lowest frequency [Hz]")
    an.add_argument("--fmax", type=_positive("--fmax"), default=20.0, help="highest frequency [Hz]")
    an.add_argument("--nfreq", type=int, default=12, help="frequencies (log-spaced)")
    an.add_argument(
        "--gain-duration",
        type=_positive("--gain-duration"),
        default=30.0,
        help="run length per frequency [s]",
    )
    an.add_argument("--roa-samples", type=int, default=200, help="initial attitudes on SO(3)")
    an.add_argument("--hji-samples", type=int, default=20000, help="sampled states for the HJI")
    an.add_argument("--seed", type=_seed, default=0, help="seed of the samples")
    an.add_argument("--force", action="store_true", help="write into a folder holding other files")
    pl = sub.add_parser("plot", help="paper-style PNG figures of a finished run folder")
    pl.add_argument("run_dir", metavar="RUN_DIR")
    pl.add_argument("--out", metavar="DIR", help="figure folder (default RUN_DIR/figures)")
    pl.add_argument("--force", action="store_true", help="write into a folder holding other files")
    ls = sub.add_parser("list", help="list controllers, disturbances and shipped scenarios")
    ls.add_argument("--json", action="store_true", help="print one JSON object")
    v = sub.add_parser("validate", help="check a scenario file without running it")
    v.add_argument("scenario")
    b = sub.add_parser("bench", help="closed-loop speed against bare mj_step")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.add_argument("--scenario", default="paper", help="scenario (default: paper)")
    b.add_argument("--repeats", type=int, default=5, help="interleaved repetitions (best is kept)")
    b.add_argument("--duration", type=float, default=5.0, help="simulated seconds per repetition")
    b.add_argument("--loop-only", action="store_true", help="skip the recording/render figures")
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


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--size must be WxH, e.g. 640x480, got {text!r}"
        ) from None
    if not (16 <= w <= 1280 and 16 <= h <= 720) or w % 2 or h % 2:
        raise argparse.ArgumentTypeError(
            f"--size {text}: width and height must be even, 16..1280 x 16..720 (the model's "
            "offscreen framebuffer)"
        )
    return w, h


def _positive(name: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not (v > 0 and v < 1e6):
            raise argparse.ArgumentTypeError(f"{name} must be > 0, got {text!r}")
        return v

    return parse


def _target_file(option: str, value: str, suffixes: tuple[str, ...]) -> Path:
    """Check an output file path before any simulation work (OutputError, exit 2)."""
    path = Path(value)
    if path.suffix.lower() not in suffixes:
        raise OutputError(f"{option} {value}: file name must end in {' or '.join(suffixes)}")
    if path.is_dir():
        raise OutputError(f"{option} {value}: is a folder")
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            f"{option} {value}: cannot create folder {parent}: {exc.strerror}"
        ) from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {value}: folder {parent} is not writable")
    return path


def _cmd_run(args: argparse.Namespace) -> int:
    from quad_ctrl.outputs import OutputDir, Staging, format_table, write_csvs, write_summary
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
    # every output location is checked before any simulation work
    out = OutputDir(args.out or Path("runs") / sc.name, force=args.force)
    out.claim([f"{lab}.csv" for lab in labels] + ["summary.json"])
    rrd = _target_file("--rrd", args.rrd, (".rrd",)) if args.rrd else None
    video = _target_file("--video", args.video, (".mp4", ".gif")) if args.video else None
    plots = None
    if args.plots:
        same = Path(args.plots).resolve() == out.path.resolve()
        plots = out if same else OutputDir(args.plots, force=args.force)
    from quad_ctrl.acceptance import evaluate
    from quad_ctrl.authority import authority_report

    authority = authority_report(sc)
    if authority is not None:
        for axis, a in authority["axes"].items():
            if a["exceeded"]:
                print(
                    f"quad-ctrl: warning: disturbance peak {a['disturbance']:.3g} N m about {axis} "
                    f"exceeds the rotors' authority {a['authority']:.3g} N m around hover "
                    f"({a['ratio']:.2f}x): no controller can reject it",
                    file=sys.stderr,
                )
    results = {}
    for lab in labels:
        results[lab] = Simulation(sc, sc.controller(lab)).run()
    acceptance = {lab: evaluate(sc, r) for lab, r in results.items()}
    staging = Staging()
    try:
        written = write_csvs(out, results, staging)
        artifacts: dict[str, object] = {}
        if authority is not None:
            artifacts["authority"] = authority
        if any(acceptance.values()):
            artifacts["acceptance"] = acceptance
        plot_names: list[str] = []
        if plots is not None:
            from quad_ctrl.plots import series_from_result, write_figures

            series = {k: series_from_result(v) for k, v in results.items()}
            plot_names = write_figures(plots.path, series, staging=staging)
            artifacts["plots"] = [str(plots.path / n) for n in plot_names]
            if plots is out:
                written += plot_names
        if rrd is not None:
            from quad_ctrl.recording import write_rrd

            write_rrd(staging.temp_for(rrd), sc, results, atomic=False)
            artifacts["rrd"] = str(rrd)
        if video is not None:
            from quad_ctrl.video import VideoSpec, write_video

            w, h = args.size
            spec = VideoSpec(width=w, height=h, fps=args.fps, slowmo=args.slowmo)
            n = write_video(staging.temp_for(video), sc, results, spec, atomic=False)
            artifacts["video"] = {
                "path": str(video),
                "frames": n,
                "fps": args.fps,
                "size": [w * len(results), h],
            }
        for target in (rrd, video):  # a recording or video inside --out is ours there too
            if target is not None and target.parent.resolve() == out.path.resolve():
                written.append(target.name)
        # every output is complete: rename them all, summary.json last
        write_summary(out, sc, results, written, artifacts, staging=staging)
        if plots is not None and plots is not out:
            plots.finish(plot_names)
    except BaseException:
        staging.discard()
        raise
    print(f"scenario {sc.name} ({sc.source}), seed {sc.file.seed}")
    print(format_table(results))
    print(f"wrote {out.path}/summary.json and {len(results)} CSV file(s)")
    for key, value in artifacts.items():
        if key in ("authority", "acceptance"):
            continue
        shown = value["path"] if isinstance(value, dict) else value
        print(f"wrote {key}: {shown if not isinstance(shown, list) else ', '.join(shown)}")
    failed = [r for r in results.values() if not r.completed]
    for r in failed:
        print(f"quad-ctrl: {r.label}: {r.termination}: {r.message}", file=sys.stderr)
    rejected = []
    for lab, crit in acceptance.items():
        for name, c in crit.items():
            mark = "pass" if c["pass"] else "FAIL"
            print(
                f"acceptance {lab:<12} {name:<20} {_num(c['value']):>10} <= {c['limit']:<8g} {mark}"
            )
            if not c["pass"]:
                rejected.append(f"{lab}.{name}")
    if rejected:
        print(f"quad-ctrl: acceptance failed: {', '.join(rejected)}", file=sys.stderr)
    return EXIT_RUN_FAILED if (failed or rejected) else EXIT_OK


def _num(v: object) -> str:
    return "-" if v is None else f"{v:.4g}" if isinstance(v, float) else str(v)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from quad_ctrl.outputs import OutputDir, versions
    from quad_ctrl.sweep import collect, figures, load_sweep, run_sweep

    sweep = load_sweep(args.sweep)
    out = OutputDir(
        args.out or Path("runs") / "sweeps" / sweep.file.name, force=args.force or args.resume
    )
    out.claim(["runs.parquet", "summary.json", "runs.csv"])
    if args.scheduler:
        from quad_ctrl.sweep import open_scheduler

        client, cluster = open_scheduler(args.scheduler)
        try:
            timing = run_sweep(sweep, out.path, resume=args.resume, scheduler=client)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    else:
        timing = run_sweep(sweep, out.path, resume=args.resume)
    written, stats = collect(sweep, out.path, csv=args.csv)
    written += figures(out.path, sweep)
    summary = {
        "schema_version": 1,
        "sweep": {"source": sweep.source, "parsed": sweep.file.model_dump(mode="json")},
        "base_scenario": sweep.base.source,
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
    out.write_text("summary.json", json.dumps(summary, indent=2, allow_nan=False) + "\n")
    out.finish([*[w for w in written if "/" not in w], "summary.json", ".chunks", "figures"])
    for lab, st in stats.items():
        rate = st["success_rate"]
        print(f"{lab:<14} runs {st['runs']:>6}  success {rate if rate is None else f'{rate:.3f}'}")
    print(f"wrote {out.path}/runs.parquet, summary.json and figures/ ({timing['wall_s']:.1f} s)")
    return EXIT_OK


def _cmd_analyze(args: argparse.Namespace) -> int:
    import numpy as np

    from quad_ctrl import analysis
    from quad_ctrl.outputs import OutputDir, versions
    from quad_ctrl.scenario import load_scenario

    sc = load_scenario(_resolve(args.scenario))
    if (
        not 2 <= args.nfreq <= 200
        or not 1 <= args.roa_samples <= 100000
        or not 1 <= args.hji_samples <= 10**7
    ):
        raise ConfigError("analyze: --nfreq 2..200, --roa-samples 1..100000, --hji-samples 1..1e7")
    if not args.fmin < args.fmax:
        raise ConfigError(f"analyze: --fmin {args.fmin} must be below --fmax {args.fmax}")
    labels = args.controller or [c.label for c in sc.controllers]
    for lab in labels:
        spec = sc.controller(lab)
        if spec.cls(spec.params, dt=sc.file.control.period).compiled_kernel_params() is None:
            raise ConfigError(
                f"analyze: controller {lab!r} is not of the H-infinity family (eq. 9 needs a, b, c)"
            )
    out = OutputDir(args.out or Path("runs") / "analysis" / sc.name, force=args.force)
    out.claim(["analysis.json", "l2_gain.png", "roa.png", "hji.png"])
    freqs = np.logspace(np.log10(args.fmin), np.log10(args.fmax), args.nfreq)
    res = analysis.analyze(
        sc, labels, amplitude=args.amplitude, freqs=freqs, duration=args.gain_duration,
        roa_samples=args.roa_samples, hji_samples=args.hji_samples, seed=args.seed,
    )  # fmt: skip
    res["versions"] = versions()
    names = analysis.figures(out.path, res)
    out.write_text("analysis.json", json.dumps(res, indent=2, allow_nan=False) + "\n")
    out.finish([*names, "analysis.json"])
    for lab, e in res["controllers"].items():
        l2 = e["l2_gain"]
        hji = e.get("hji", {})
        print(
            f"{lab:<12} L2 gain {l2['worst_gain']:.3f} at {l2['worst_frequency_hz']:.3g} Hz "
            f"(gamma {l2['gamma']:.3f}, below: {l2['below_gamma']}), RoA success "
            f"{e['region_of_attraction']['success_rate']:.3f}, "
            f"HJI holds to {hji.get('holds_up_to_deg', float('nan')):.1f} deg"
        )
    print(f"wrote {out.path}/analysis.json and {len(names)} figures")
    return EXIT_OK


def _cmd_plot(args: argparse.Namespace) -> int:
    from quad_ctrl.outputs import OutputDir
    from quad_ctrl.plots import load_run_dir, write_figures

    run_dir = Path(args.run_dir)
    series, _ = load_run_dir(run_dir)
    dest = OutputDir(args.out or run_dir / "figures", force=args.force)
    rotors = any(s["f"] is not None for s in series.values())
    names = write_figures(dest.path, series, rotor_limits=(0.0, 4.0) if rotors else None)
    dest.finish(names)
    print(f"wrote {len(names)} figure(s) to {dest.path}: {', '.join(names)}")
    return EXIT_OK


def _cmd_list(args: argparse.Namespace) -> int:
    from quad_ctrl.controllers import CONTROLLERS
    from quad_ctrl.disturbances import DISTURBANCES
    from quad_ctrl.paths import shipped_scenarios

    data = {
        "controllers": CONTROLLERS.names(),
        "disturbances": DISTURBANCES.names(),
        "scenarios": list(shipped_scenarios()),
        # model edits a scenario can make (MjSpec), besides the torque disturbances above
        "model_effects": ["payload", "inertia", "rotor_loss", "motor_lag", "rotor_delay"],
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
    res = bench(
        _resolve(args.scenario),
        repeats=args.repeats,
        duration=args.duration,
        extras=not args.loop_only,
    )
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
            "plot": _cmd_plot,
            "sweep": _cmd_sweep,
            "analyze": _cmd_analyze,
            "list": _cmd_list,
            "validate": _cmd_validate,
            "bench": _cmd_bench,
        }
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
        try:
            return handler[args.cmd](args)
        finally:
            signal.signal(signal.SIGTERM, previous)
    except (ConfigError, OutputError) as exc:
        print(f"quad-ctrl: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except QuadCtrlError as exc:
        print(f"quad-ctrl: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("quad-ctrl: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except _Terminated:
        print("quad-ctrl: terminated", file=sys.stderr)
        return EXIT_TERMINATED


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so temporary files are cleaned up on the way out."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise _Terminated


if __name__ == "__main__":
    sys.exit(main())
