"""``quad-ctrl plot``: the paper-style figures of a finished run folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from quad_ctrl.cli.exits import EXIT_OK
from quad_ctrl.errors import OutputError, escape_text


def _cmd_plot(args: argparse.Namespace) -> int:
    from quad_ctrl.outputs import OutputDir
    from quad_ctrl.outputs.figrun import facts_from_summary
    from quad_ctrl.outputs.plots import FIGURES, load_run_dir, write_figures

    run_dir = Path(args.run_dir)
    series, summary = load_run_dir(run_dir)  # regular files inside RUN_DIR only, checked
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
        fig_dir,
        series,
        rotor_limits=(0.0, 4.0) if rotors else None,
        staging=dest,
        facts=facts_from_summary(summary),  # None (read off the series) if it lacks them
    )
    dest.commit()
    print(f"wrote {len(names)} figure(s) to {fig_dir}: {', '.join(names)}")
    return EXIT_OK
