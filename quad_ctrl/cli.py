"""The ``quad-ctrl`` command line: run, list, validate, bench.

Exit codes: 0 every run completed; 1 a run ended abnormally; 2 bad input (scenario, arguments,
paths, caps); 75 the output folder is locked by another quad-ctrl process (its pid is named);
130 interrupted (SIGINT); 143 terminated (SIGTERM).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import signal
import sys
from collections.abc import Callable
from pathlib import Path

from quad_ctrl import progress
from quad_ctrl.errors import ConfigError, OutputError, QuadCtrlError, escape_text

__all__ = ["main"]

EXIT_OK, EXIT_RUN_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143
#: another quad-ctrl process holds the output folder's lock (EX_TEMPFAIL: try again later)
EXIT_LOCKED = 75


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
    from quad_ctrl import __version__

    p = _Parser(
        prog="quad-ctrl", description="MuJoCo quadrotor testbed for robust attitude control"
    )
    p.add_argument("--version", action="version", version=f"quad-ctrl {__version__}")
    p.add_argument(
        "-q", "--quiet", action="store_true", help="no progress reports on stderr (any command)"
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
    r.add_argument(
        "--vehicle",
        metavar="NAME_OR_PATH",
        help="fly the scenario on this vehicle: a shipped name (quad-ctrl list) or an MJCF path "
        "relative to the working directory",
    )
    r.add_argument("--out", metavar="DIR", help="output folder (default: runs/<scenario name>/)")
    r.add_argument(
        "--force",
        action="store_true",
        help="write into a folder holding other files (never touches them)",
    )
    r.add_argument("--rrd", metavar="FILE.rrd", help="write a rerun recording of every controller")
    r.add_argument("--video", metavar="FILE.mp4", help="render an offscreen video (.mp4 or .gif)")
    r.add_argument(
        "--fps", type=_bounded("--fps", 1, 240), default=30.0, help="video frames per second, 1-240"
    )
    r.add_argument(
        "--size",
        type=_size,
        default=(640, 480),
        metavar="WxH",
        help="video tile size, even, 16-1280 x 16-720",
    )
    r.add_argument(
        "--slowmo",
        type=_bounded("--slowmo", 0.01, 100),
        default=1.0,
        metavar="FACTOR",
        help="slow motion factor, 0.01-100",
    )
    r.add_argument("--plots", metavar="DIR", help="write paper-style PNG figures into DIR")
    r.add_argument(
        "--max-memory",
        type=_byte_size,
        metavar="SIZE",
        help="memory cap of the run's estimate, 64M-1P (default: 4G or the machine's available "
        "memory, whichever is smaller)",
    )
    sw = sub.add_parser("sweep", help="Monte Carlo / grid sweep of a base scenario")
    sw.add_argument("sweep", metavar="SWEEP.toml")
    sw.add_argument("--out", metavar="DIR", help="output folder (default: runs/sweeps/<name>/)")
    sw.add_argument(
        "--resume",
        action="store_true",
        help="finish an interrupted sweep (the same sweep only; does not imply --force)",
    )
    sw.add_argument("--csv", action="store_true", help="also write runs.csv")
    sw.add_argument("--force", action="store_true", help="write into a folder holding other files")
    sw.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler: tcp://HOST:PORT, tls://HOST:PORT or 'local' (10 s to connect)",
    )
    sw.add_argument(
        "--max-memory",
        type=_byte_size,
        metavar="SIZE",
        help="memory cap of the sweep's estimate, 64M-1P (default: 4G or the machine's "
        "available memory, whichever is smaller)",
    )
    an = sub.add_parser(
        "analyze", help="worst-case L2 gain, region of attraction and HJI region (any controller)"
    )
    an.add_argument("scenario")
    an.add_argument("--out", metavar="DIR", help="output folder (default: runs/analysis/<name>/)")
    an.add_argument("--controller", action="append", metavar="NAME", help="labels (default: all)")
    an.add_argument(
        "--amplitude",
        type=_bounded("--amplitude", 1e-6, 100),
        metavar="N_m",
        help="largest sinusoid amplitude [N m], 1e-6-100 (default: 0.5 for ideal torque, 50 %% "
        "of the smallest rotor authority for rotors)",
    )
    an.add_argument(
        "--amp-min",
        type=_bounded("--amp-min", 1e-6, 100),
        metavar="N_m",
        help="smallest sinusoid amplitude [N m], 1e-6-100 (default: a tenth of --amplitude)",
    )
    an.add_argument(
        "--namp", type=_bounded("--namp", 1, 20, integer=True), metavar="N",
        help="amplitudes tried at the worst frequency, 1-20 (default 3; --full 4, on the grid)",
    )  # fmt: skip
    an.add_argument(
        "--fmin",
        type=_bounded("--fmin", 1e-3, 1e3),
        default=0.05,
        help="lowest frequency [Hz], 1e-3-1e3 (default 0.05)",
    )
    an.add_argument(
        "--fmax",
        type=_bounded("--fmax", 1e-3, 1e4),
        help="highest frequency [Hz], 1e-3-1e4 and up to the control rate's Nyquist (default: "
        "0.4 x the control rate)",
    )
    an.add_argument(
        "--nfreq", type=_bounded("--nfreq", 2, 200, integer=True), metavar="N",
        help="coarse frequency grid, log-spaced, 2-200 (default 16; --full 24)",
    )  # fmt: skip
    an.add_argument(
        "--cycles",
        type=_bounded("--cycles", 1, 1000),
        default=20.0,
        help="cycles per sinusoid test, 1-1000 (default 20; each test lasts 2-20 s)",
    )
    an.add_argument(
        "--roa-samples", type=_bounded("--roa-samples", 1, 100000, integer=True), default=128,
        help="initial attitudes on SO(3), 1-100000 (default 128)",
    )  # fmt: skip
    an.add_argument(
        "--hji-axes", type=_bounded("--hji-axes", 1, 100000, integer=True), metavar="N",
        help="rotation axes sampled on the sphere for the HJI region, 1-100000 (default 400; "
        "--full 4000)",
    )  # fmt: skip
    an.add_argument(
        "--max-altitude-loss",
        type=_bounded("--max-altitude-loss", 1e-3, 100),
        default=0.5,
        metavar="M",
        help="free flight: largest altitude loss of a region-of-attraction success [m], "
        "1e-3-100 (default 0.5)",
    )
    an.add_argument(
        "--full",
        action="store_true",
        help="exhaustive L2-gain search (nine directions x four amplitudes on a 24-point grid, "
        "longer refinement); several minutes",
    )
    an.add_argument("--seed", type=_seed, default=0, help="seed of the phases and attitudes")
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
    b.add_argument(
        "--repeats", type=_bounded("--repeats", 1, 100, integer=True), default=5,
        help="interleaved repetitions (best is kept), 1-100",
    )  # fmt: skip
    b.add_argument(
        "--duration", type=_bounded("--duration", 0.01, 600), default=5.0,
        help="simulated seconds per repetition, 0.01-600",
    )  # fmt: skip
    b.add_argument("--loop-only", action="store_true", help="skip the recording/render figures")
    for command in sub.choices.values():  # --quiet also after the command name
        command.add_argument(
            "-q", "--quiet", action="store_true", default=argparse.SUPPRESS, help="no progress"
        )
    return p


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


def _bounded(name: str, lo: float, hi: float, *, integer: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite number (an integer if ``integer``) in [lo, hi] (exit 2)."""

    def parse(text: str) -> float:
        try:
            v: float = int(text, 10) if integer else float(text)
        except ValueError:
            kind = "an integer" if integer else "a number"
            raise argparse.ArgumentTypeError(
                f"{name} must be {kind}, got {escape_text(text)!r}"
            ) from None
        if not (lo <= v <= hi):  # NaN fails too
            raise argparse.ArgumentTypeError(f"{name} must be in {lo:g}-{hi:g}, got {text!r}")
        return v

    return parse


def _byte_size(text: str) -> int:
    from quad_ctrl.resources import parse_bytes

    try:
        v = parse_bytes(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--max-memory: {exc}") from None
    if v < 64 * 2**20:
        raise argparse.ArgumentTypeError(f"--max-memory must be 64M-1P, got {text!r}")
    return v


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
    """Check an output file name before any simulation work (OutputError, exit 2).

    Nothing is created here: the folder is made when the file is staged
    (:meth:`quad_ctrl.outputs.OutputDir.stage_external`), and removed again on failure.
    """
    path = Path(value)
    if path.suffix.lower() not in suffixes:
        raise OutputError(
            f"{option} {escape_text(value)}: file name must end in {' or '.join(suffixes)}"
        )
    if path.is_dir():
        raise OutputError(f"{option} {escape_text(value)}: is a folder")
    return path


def _cmd_run(args: argparse.Namespace) -> int:
    from quad_ctrl import mjlog, signals
    from quad_ctrl.outputs import OutputDir, format_table, write_csvs, write_summary
    from quad_ctrl.resources import check_model, check_run
    from quad_ctrl.runner import Simulation
    from quad_ctrl.scenario import load_scenario

    sc = load_scenario(args.scenario, vehicle=args.vehicle)
    for warning in sc.vehicle_info.warnings if sc.vehicle_info is not None else ():
        print(f"quad-ctrl: warning: vehicle {sc.vehicle_info.model}: {warning}", file=sys.stderr)
    if args.seed is not None:
        sc = dataclasses.replace(sc, file=sc.file.model_copy(update={"seed": args.seed}))
    labels = args.controller or [c.label for c in sc.controllers]
    seen: set[str] = set()
    for lab in labels:
        if lab in seen:
            raise ConfigError(f"--controller {escape_text(lab)}: given twice")
        seen.add(lab)
        sc.controller(lab)  # unknown label: ConfigError listing the valid ones
    check_model(sc)  # what MuJoCo's compiler refuses, before any folder is made
    out_path = Path(args.out or Path("runs") / sc.name)
    check_run(sc, len(labels), rrd=bool(args.rrd), max_memory=args.max_memory, out_dir=out_path)
    rrd = _target_file("--rrd", args.rrd, (".rrd",)) if args.rrd else None
    video = _target_file("--video", args.video, (".mp4", ".gif")) if args.video else None
    # every output location is checked (and locked) before any simulation work
    with contextlib.ExitStack() as stack:
        out = stack.enter_context(OutputDir(out_path, force=args.force, command="run"))
        out.claim([f"{lab}.csv" for lab in labels] + ["summary.json"])
        plots = None
        if args.plots:
            same = Path(args.plots).absolute() == out.path.absolute() or (
                Path(args.plots).exists() and Path(args.plots).resolve() == out.path.resolve()
            )
            plots = (
                out
                if same
                else stack.enter_context(
                    OutputDir(args.plots, force=args.force, command="run", option="--plots")
                )
            )
            from quad_ctrl.plots import FIGURES

            plots.claim(list(FIGURES))
        rrd_tmp = out.stage_external(rrd, "--rrd") if rrd is not None else None
        video_tmp = out.stage_external(video, "--video") if video is not None else None
        from quad_ctrl.acceptance import evaluate
        from quad_ctrl.authority import authority_report

        authority = authority_report(sc)
        if authority is not None:
            for axis, a in authority["axes"].items():
                if a["exceeded"]:
                    print(
                        f"quad-ctrl: warning: disturbance peak {a['disturbance']:.3g} N m about "
                        f"{axis} exceeds the rotors' authority {a['authority']:.3g} N m around "
                        f"hover ({a['ratio']:.2f}x): no controller can reject it",
                        file=sys.stderr,
                    )
        mjlog.take()
        results = {}
        for lab in labels:
            signals.raise_if_requested()
            results[lab] = Simulation(sc, sc.controller(lab)).run()
        signals.raise_if_requested()
        acceptance = {lab: evaluate(sc, r) for lab, r in results.items()}
        written = write_csvs(out, results)
        artifacts: dict[str, object] = {}
        if authority is not None:
            artifacts["authority"] = authority
        if any(acceptance.values()):
            artifacts["acceptance"] = acceptance
        if plots is not None:
            from quad_ctrl.plots import series_from_result, write_figures

            series = {k: series_from_result(v) for k, v in results.items()}
            plot_names = write_figures(plots.path, series, staging=plots)
            artifacts["plots"] = [str(plots.path / n) for n in plot_names]
            if plots is out:
                written += plot_names
        signals.raise_if_requested()
        if rrd is not None:
            from quad_ctrl.recording import write_rrd

            write_rrd(rrd_tmp, sc, results, atomic=False)
            artifacts["rrd"] = str(rrd)
        signals.raise_if_requested()
        if video is not None:
            from quad_ctrl.video import VideoSpec, write_video

            w, h = args.size
            spec = VideoSpec(width=w, height=h, fps=args.fps, slowmo=args.slowmo)
            n = write_video(video_tmp, sc, results, spec, atomic=False)
            artifacts["video"] = {
                "path": str(video),
                "frames": n,
                "fps": args.fps,
                "size": [w * len(results), h],
            }
        for target in (rrd, video):  # a recording or video inside --out is listed there too
            if target is not None and out.is_staged(target.name):
                written.append(target.name)
        warnings = mjlog.take()
        # every output is complete: rename them all (plots first), summary.json last
        if plots is not None and plots is not out:
            plots.commit()
        write_summary(out, sc, results, written, artifacts, extra={"mujoco_warnings": warnings})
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
        print(f"quad-ctrl: {r.label}: {r.termination}: {escape_text(r.message)}", file=sys.stderr)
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
    from quad_ctrl.resources import check_sweep
    from quad_ctrl.sweep import (
        _chunk_key,
        _sweep_jobs,
        collect,
        load_sweep,
        run_sweep,
        stage_figures,
        total_runs,
    )

    sweep = load_sweep(args.sweep)
    n_runs = total_runs(sweep.file)
    labels = list(sweep.file.controllers or [c.label for c in sweep.base.controllers])
    check_sweep(sweep, n_runs, len(labels), max_memory=args.max_memory)
    if args.scheduler:
        from quad_ctrl.sweep import require_cluster

        require_cluster(args.scheduler)  # before any folder is made
    out_path = args.out or Path("runs") / "sweeps" / sweep.file.name
    with OutputDir(out_path, force=args.force, resume=args.resume, command="sweep") as out:
        out.claim(["runs.parquet", "summary.json", "runs.csv", "figures/metrics.png"])
        if args.scheduler:
            from quad_ctrl.sweep import open_scheduler

            client, cluster = open_scheduler(args.scheduler)
            try:
                timing = run_sweep(sweep, out, resume=args.resume, scheduler=client)
            finally:
                client.close()
                if cluster is not None:
                    cluster.close()
        else:
            timing = run_sweep(sweep, out, resume=args.resume)
        written, stats = collect(sweep, out, csv=args.csv)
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
        out.stage_text("summary.json", json.dumps(summary, indent=2, allow_nan=False) + "\n")
        out.commit(keep=[_chunk_key(lab, c0) for lab, c0 in _sweep_jobs(sweep, n_runs)])
    for lab, st in stats.items():
        rate = st["success_rate"]
        print(f"{lab:<14} runs {st['runs']:>6}  success {rate if rate is None else f'{rate:.3f}'}")
    print(f"wrote {out.path}/runs.parquet, summary.json and figures/ ({timing['wall_s']:.1f} s)")
    return EXIT_OK


def _cmd_analyze(args: argparse.Namespace) -> int:
    from quad_ctrl import analysis
    from quad_ctrl.outputs import OutputDir, versions
    from quad_ctrl.scenario import load_scenario

    sc = load_scenario(args.scenario)
    nyquist = 0.5 / sc.file.control.period
    fmax = args.fmax if args.fmax is not None else 0.4 / sc.file.control.period
    if not args.fmin < fmax <= nyquist:
        raise ConfigError(
            f"analyze: need --fmin {args.fmin} < --fmax {fmax:g} <= {nyquist:g} Hz (the Nyquist "
            f"frequency of control.period = {sc.file.control.period} s in {args.scenario})"
        )
    if args.amp_min is not None and args.amplitude is not None and args.amp_min > args.amplitude:
        raise ConfigError(
            f"analyze: --amp-min {args.amp_min} must not exceed --amplitude {args.amplitude}"
        )
    labels = args.controller or [c.label for c in sc.controllers]
    for lab in labels:
        sc.controller(lab)  # an unknown label: a clear error before any work
    from quad_ctrl.resources import check_model

    check_model(sc)
    out = OutputDir(
        args.out or Path("runs") / "analysis" / sc.name, force=args.force, command="analyze"
    )  # rolled back by main() if the command fails
    out.claim(["analysis.json", "l2_gain.png", "roa.png", "hji.png"])
    search_kw = dict(
        f_min_hz=args.fmin, f_max_hz=fmax, n_freq=args.nfreq, amp_min=args.amp_min,
        amp_max=args.amplitude, n_amp=args.namp, cycles=args.cycles,
    )  # fmt: skip
    if args.full:
        search = analysis.GainSearch.exhaustive(**search_kw)
    else:
        search = analysis.GainSearch(**{k: v for k, v in search_kw.items() if v is not None})
    hji_axes = args.hji_axes or (4000 if args.full else 400)
    res = analysis.analyze(
        sc, labels, search=search, roa_samples=args.roa_samples, seed=args.seed,
        hji_axes=hji_axes, altitude_loss_limit=args.max_altitude_loss,
    )  # fmt: skip
    res["versions"] = versions()
    fig_tmp = out.stage_dir()  # figures drawn there, renamed into place by the commit
    names = out.adopt_dir(fig_tmp, analysis.figures(fig_tmp, res))
    out.stage_text("analysis.json", json.dumps(res, indent=2, allow_nan=False) + "\n")
    out.commit()
    for lab, e in res["controllers"].items():
        print(analysis.summary_line(lab, e))
    kind = "exhaustive search (--full)" if args.full else "default search"
    print(f"{kind}: {res['wall_time_s']:.1f} s")
    print(f"wrote {out.path}/analysis.json and {len(names)} figures")
    return EXIT_OK


def _cmd_plot(args: argparse.Namespace) -> int:
    from quad_ctrl.outputs import OutputDir
    from quad_ctrl.plots import FIGURES, load_run_dir, write_figures

    run_dir = Path(args.run_dir)
    series, _ = load_run_dir(run_dir)  # regular files inside RUN_DIR only, checked
    dest_path = Path(args.out) if args.out else run_dir / "figures"
    try:  # figures inside the run folder are listed in its manifest
        sub = dest_path.absolute().relative_to(run_dir.absolute())
    except ValueError:
        sub = None
    if sub is not None and str(sub) not in ("", "."):
        dest = OutputDir(run_dir, force=True, command="plot", option="RUN_DIR")
        other = [
            e.name
            for e in (run_dir / sub).iterdir()
            if (run_dir / sub).is_dir() and not dest.owns(f"{sub}/{e.name}")
        ] if (run_dir / sub).is_dir() else []  # fmt: skip
        if other and not args.force:
            raise OutputError(
                f"--out {escape_text(dest_path)}: folder holds files quad-ctrl did not write "
                f"({', '.join(escape_text(n) for n in sorted(other)[:5])}); choose an empty "
                "folder or pass --force (other files are never touched)"
            )
        dest.prepare_dir(str(sub))
    else:
        dest = OutputDir(dest_path, force=args.force, command="plot")
        sub = None
    prefix = f"{sub}/" if sub is not None else ""
    dest.claim([prefix + n for n in FIGURES])
    rotors = any(s["f"] is not None for s in series.values())
    fig_dir = dest.path / sub if sub is not None else dest.path
    names = write_figures(
        fig_dir, series, rotor_limits=(0.0, 4.0) if rotors else None, staging=dest
    )
    dest.commit()
    print(f"wrote {len(names)} figure(s) to {fig_dir}: {', '.join(names)}")
    return EXIT_OK


def _cmd_list(args: argparse.Namespace) -> int:
    from quad_ctrl.controllers import CONTROLLERS
    from quad_ctrl.disturbances import DISTURBANCES
    from quad_ctrl.paths import shipped_scenarios
    from quad_ctrl.vehicle import shipped_vehicles

    data = {
        "controllers": CONTROLLERS.names(),
        "disturbances": DISTURBANCES.names(),
        "scenarios": list(shipped_scenarios()),
        "vehicles": list(shipped_vehicles()),
        # model edits a scenario can make (MjSpec), besides the torque disturbances above
        "model_effects": ["payload", "inertia", "rotor_loss", "motor_lag", "rotor_delay"],
    }
    # plugins whose import raised: skipped (and reported once on stderr), the rest works
    plugin_errors = CONTROLLERS.errors + DISTURBANCES.errors
    if args.json:
        print(json.dumps({**data, "plugin_errors": plugin_errors}))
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
    from quad_ctrl.resources import check_model, estimate_run
    from quad_ctrl.scenario import load_scenario

    sc = load_scenario(args.scenario)
    check_model(sc)  # MuJoCo's compiler, from the MjSpec, without stepping
    labels = ", ".join(f"{c.label} ({c.name})" for c in sc.controllers)
    est = estimate_run(sc, len(sc.controllers))
    print(
        f"ok: {escape_text(sc.source)}: scenario {sc.name}, {sc.n_steps} physics steps of "
        f"{sc.file.physics.timestep} s, controllers: {labels}, "
        f"{len(sc.disturbances)} disturbance(s); a run needs about "
        f"{est['memory_bytes'] / 2**20:.0f} MiB"
    )
    return EXIT_OK


def _cmd_bench(args: argparse.Namespace) -> int:
    from quad_ctrl.bench import bench

    if args.repeats < 1 or not args.duration > 0:
        raise ConfigError("bench: --repeats must be >= 1 and --duration > 0")
    res = bench(
        args.scenario,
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


def entry() -> None:
    """The ``quad-ctrl`` console script: :func:`main`, then exit with its code.

    The signal handlers stay installed to the end of the process, so a signal that arrives
    while the interpreter shuts down is a flag too, never a traceback or a kill.
    """
    sys.exit(main(restore_handlers=False))


def main(argv: list[str] | None = None, *, restore_handlers: bool = True) -> int:
    """Entry point of ``quad-ctrl``; returns the exit code.

    ``restore_handlers`` puts back the caller's SIGINT/SIGTERM handlers on return (for
    in-process callers such as tests; the console script keeps ours).
    """
    from quad_ctrl import signals

    installed = signals.install()  # first: a signal from here on is a flag, never a traceback
    try:
        return _main(argv)
    except signals.Interrupted as exc:
        print(f"quad-ctrl: {'interrupted' if exc.signum == signal.SIGINT else 'terminated'}",
              file=sys.stderr)  # fmt: skip
        return signals.exit_code(exc.signum)
    except KeyboardInterrupt:
        print("quad-ctrl: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if installed and restore_handlers:
            signals.restore()


def _main(argv: list[str] | None) -> int:
    from quad_ctrl import signals
    from quad_ctrl.errors import FolderLocked, escape_text

    parser = _parser()
    if not (sys.argv[1:] if argv is None else argv):
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    try:
        args = parser.parse_args(argv)
        quiet_before = progress.is_quiet()
        progress.set_quiet(quiet_before or args.quiet)
        handler = {
            "run": _cmd_run,
            "plot": _cmd_plot,
            "sweep": _cmd_sweep,
            "analyze": _cmd_analyze,
            "list": _cmd_list,
            "validate": _cmd_validate,
            "bench": _cmd_bench,
        }
        from quad_ctrl import mjlog, outputs

        mjlog.install()  # MuJoCo's warnings into our messages, never MUJOCO_LOG.TXT
        since = outputs.generation()
        try:
            code = handler[args.cmd](args)
        finally:
            progress.set_quiet(quiet_before)
            outputs.close_all(since)  # a folder not committed: temporaries gone, lock released
        signals.raise_if_requested()  # a signal during the last step still ends 130 / 143
        return code
    except ConfigError as exc:
        for message in exc.messages or (str(exc),):  # every error of a file, one per line
            print(f"quad-ctrl: error: {escape_text(message)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except FolderLocked as exc:
        print(f"quad-ctrl: error: {escape_text(exc)}", file=sys.stderr)
        return EXIT_LOCKED
    except QuadCtrlError as exc:  # OutputError and the rest
        print(f"quad-ctrl: error: {escape_text(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    entry()
