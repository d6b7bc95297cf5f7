"""``quad-ctrl run``: run a scenario, write its CSVs, summary, figures, recording, video."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
from pathlib import Path

from quad_ctrl.cli.exits import EXIT_OK, EXIT_RUN_FAILED
from quad_ctrl.errors import ConfigError, OutputError, escape_text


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


def print_vehicle_notes(sc: object) -> None:
    """The vehicle's warnings, rotor layout as read (a file not shipped) and drag notice.

    Also notes a duration that is not a whole number of control periods
    (:meth:`~quad_ctrl.scenario.Scenario.duration_note`), and warns when a position reference
    starts away from ``initial.position``
    (:func:`quad_ctrl.sim.initial.start_warning`).
    """
    if getattr(sc, "file", None) is not None:
        from quad_ctrl.sim.initial import start_warning

        note = sc.duration_note()  # type: ignore[attr-defined]
        if note is not None:
            print(f"quad-ctrl: note: {note}", file=sys.stderr)

        start = start_warning(sc)  # a position reference starting away from the vehicle
        if start is not None:
            print(f"quad-ctrl: warning: {start}", file=sys.stderr)
    info = getattr(sc, "vehicle_info", None)
    if info is None:
        return
    for warning in info.warnings:
        print(f"quad-ctrl: warning: vehicle {info.model}: {warning}", file=sys.stderr)
    if not info.shipped:
        print(f"quad-ctrl: vehicle {info.model}: {info.layout_text()}", file=sys.stderr)
    drag = getattr(sc, "drag", None)
    if drag is not None and drag.notice is not None:  # which drag the run flies, when the
        print(f"quad-ctrl: note: {drag.notice}", file=sys.stderr)  # file had a say (once)


def _cmd_run(args: argparse.Namespace) -> int:
    from quad_ctrl import mjlog, signals
    from quad_ctrl.outputs import OutputDir
    from quad_ctrl.outputs.csvfile import write_csvs
    from quad_ctrl.outputs.summary import write_summary
    from quad_ctrl.outputs.table import format_table
    from quad_ctrl.resources import check_run
    from quad_ctrl.scenario import load_scenario
    from quad_ctrl.sim.runner import Simulation

    sc = load_scenario(args.scenario, vehicle=args.vehicle, overrides=args.overrides)
    print_vehicle_notes(sc)
    if args.seed is not None:
        sc = dataclasses.replace(sc, file=sc.file.model_copy(update={"seed": args.seed}))
    labels = args.controller or [c.label for c in sc.controllers]
    seen: set[str] = set()
    for lab in labels:
        if lab in seen:
            raise ConfigError(f"--controller {escape_text(lab)}: given twice")
        seen.add(lab)
        sc.controller(lab)  # unknown label: ConfigError listing the valid ones
    from quad_ctrl.sim.dryrun import preflight

    out_path = Path(args.out or Path("runs") / sc.name)
    # memory and disk first (no set-up for a run that cannot fit), as validate does
    check_run(sc, len(labels), rrd=bool(args.rrd), max_memory=args.max_memory, out_dir=out_path)
    # compile, authority: what validate checks too, before any folder is made
    authority = preflight(sc, labels)
    rrd = _target_file("--rrd", args.rrd, (".rrd",)) if args.rrd else None
    video = _target_file("--video", args.video, (".mp4", ".gif")) if args.video else None
    # every output location is checked (and locked) before any simulation work
    with contextlib.ExitStack() as stack:
        out = stack.enter_context(OutputDir(out_path, force=args.force, command="run"))
        out.claim([f"{lab}.csv" for lab in labels] + ["summary.json"])
        plots = None
        fig_sub = ""  # --plots inside --out: the figures are the run's own (out's manifest)
        if args.plots:
            same = Path(args.plots).absolute() == out.path.absolute() or (
                Path(args.plots).exists() and Path(args.plots).resolve() == out.path.resolve()
            )
            inside = None if same else out.sub_key(args.plots)
            fig_sub = f"{inside}/" if inside is not None else ""
            plots = (
                out
                if same or inside is not None
                else stack.enter_context(
                    OutputDir(args.plots, force=args.force, command="run", option="--plots")
                )
            )
            from quad_ctrl.outputs.plots import FIGURES

            plots.claim([fig_sub + n for n in FIGURES])
        rrd_tmp = out.stage_external(rrd, "--rrd") if rrd is not None else None
        video_tmp = out.stage_external(video, "--video") if video is not None else None
        from quad_ctrl.studies.acceptance import evaluate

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
            results[lab] = Simulation(sc, sc.controller(lab), max_memory=args.max_memory).run()
        signals.raise_if_requested()
        acceptance = {lab: evaluate(sc, r) for lab, r in results.items()}
        written = write_csvs(out, results)
        artifacts: dict[str, object] = {}
        if authority is not None:
            artifacts["authority"] = authority
        if any(acceptance.values()):
            artifacts["acceptance"] = acceptance
        if plots is not None:
            from quad_ctrl.outputs.figrun import facts_from_scenario
            from quad_ctrl.outputs.plots import series_from_result, write_figures

            series = {k: series_from_result(v) for k, v in results.items()}
            facts = facts_from_scenario(sc)
            fig_dir = out.prepare_dir(fig_sub[:-1]) if fig_sub else plots.path  # listed as ours
            plot_names = write_figures(fig_dir, series, staging=plots, facts=facts)
            artifacts["plots"] = [str(fig_dir / n) for n in plot_names]
            if plots is out:
                written += [fig_sub + n for n in plot_names]
        signals.raise_if_requested()
        if rrd is not None:
            from quad_ctrl.outputs.recording import write_rrd

            write_rrd(rrd_tmp, sc, results, atomic=False)
            artifacts["rrd"] = str(rrd)
        signals.raise_if_requested()
        if video is not None:
            from quad_ctrl.outputs.video import VideoSpec, write_video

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
