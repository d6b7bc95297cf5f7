"""A large sweep measured end to end: total time against stepping time, set-up, fill, memory.

Usage::

    PYTHONPATH=. nice -n 10 python benchmarks/sweep_total.py [--sweep sweeps/gust_mc.toml]
        [--runs 4096] [--duration 0.5] [--label LABEL] [--path cli|api] [--out DIR]

It runs ``--runs`` runs of one controller (``--label``, default the sweep's first) of the sweep
file with each run's duration set to ``--duration`` seconds (the sweep file's ``duration``
key), through a user's path, in this process:

* ``cli`` (default): ``quad-ctrl sweep -q SWEEP.toml --out DIR`` (:func:`quad_ctrl.cli.main`),
  on a copy of the sweep file with ``runs``, ``controllers`` and ``duration`` replaced: chunks
  of the file's ``chunk`` runs (256 for the shipped sweeps), parquet chunks, ``runs.parquet``,
  ``summary.json`` and the figures written into ``--out`` (default: a temporary folder,
  removed afterwards);
* ``api``: the Python API, every run's scenario built (``draw``, ``run_scenarios``), then one
  :func:`quad_ctrl.batch.run_many` call for all of them (one batch, split only by the law's
  memory budget); nothing written.

It prints one JSON object (on stdout; the command's own output goes to stderr), every time a
wall-clock (``time.perf_counter``) interval in seconds:

* ``total_s``: from this script's first line to the end (imports, load, set-up, loop,
  outputs), i.e. the command from start to exit less the interpreter's own start (~0.05 s;
  ``/usr/bin/time -v`` gives the process's elapsed and maximum resident set size);
* ``stepping_s``: inside the window drivers (:func:`quad_ctrl.sim.shards.run_window` for a
  batch's shards, side by side on their threads, and ``drive_single`` for a batch of one), as
  the main thread waits for them; ``total_over_stepping`` = ``total_s / stepping_s``;
* ``batch_s``: the batch's own time, ``setup_s + loop_s`` (what the issue's "total time of
  the batch" counts: no imports, file loading or outputs); ``batch_over_stepping`` =
  ``batch_s / stepping_s``;
* ``fill_s``: the disturbance and reference track fill on the main thread
  (:func:`quad_ctrl.sim.tracks.fill_window`), ``fill_share`` = ``fill_s / total_s``, ``fills``
  its calls (a fill spans whole windows, :func:`quad_ctrl.sim.configure.fill_steps`;
  ``stepping_calls`` windows in all); ``loop_s``: every group's ``run`` (stepping, fill,
  polls, outcomes);
* ``setup_s``: the parameter draw, each run's scenario (``run_scenarios``), each run's loop
  member and every group's construction (models, shards, configuration, ``mj_forward``);
  ``setup_s_per_run`` = ``setup_s / runs``. Unlike ``bench --setup`` it includes the first
  chunk's one-off costs (the base model's compile, numba's cache loads);
* ``outputs_s`` (cli): the table and summary statistics and the figures (``collect``,
  ``stage_figures``); ``import_s``: importing quad_ctrl's loop and sweep modules;
* ``cpu_s``: this process's CPU time, user and system, all threads (``getrusage``: against
  ``total_s`` it shows the share of the cores the process got); ``peak_rss_mb``: its maximum
  resident set size (MiB);
* ``load_1min``: the 1-minute load average before and after (``os.getloadavg``).

The timers wrap the shared functions by name for this process only; what runs and every result
are unchanged.
"""

from __future__ import annotations

import time

T_START = time.perf_counter()

import argparse  # noqa: E402
import contextlib  # noqa: E402
import functools  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import re  # noqa: E402
import resource  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

from quad_ctrl.sim import drivers  # noqa: E402
from quad_ctrl.sim import group as GROUP  # noqa: E402
from quad_ctrl.sim import loop as LOOP  # noqa: E402
from quad_ctrl.studies.sweep import plotting, table  # noqa: E402
from quad_ctrl.studies.sweep import run as SWEEP_RUN  # noqa: E402
from quad_ctrl.studies.sweep.draws import draw, run_scenarios  # noqa: E402
from quad_ctrl.studies.sweep.schema import load_sweep  # noqa: E402

T_IMPORTED = time.perf_counter()

#: accumulated seconds and calls of each timed step
SECONDS: dict[str, float] = {}
CALLS: dict[str, int] = {}


def _timed(key: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` with its wall time added to ``SECONDS[key]`` (and a call to ``CALLS[key]``)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            SECONDS[key] = SECONDS.get(key, 0.0) + time.perf_counter() - t0
            CALLS[key] = CALLS.get(key, 0) + 1

    return wrapper


def _instrument() -> None:
    """Wrap the shared steps by name (module globals the loop and the sweep look up)."""
    LOOP.run_window = _timed("stepping", LOOP.run_window)
    drivers.drive_single = _timed("stepping_single", drivers.drive_single)
    GROUP.fill_window = _timed("fill", GROUP.fill_window)  # Group._fill_window calls it
    LOOP.member = _timed("setup_member", LOOP.member)
    LOOP._Group.__init__ = _timed("setup_group", LOOP._Group.__init__)
    LOOP._Group.run = _timed("loop", LOOP._Group.run)
    SWEEP_RUN.draw = _timed("setup_draw", SWEEP_RUN.draw)
    SWEEP_RUN.run_scenarios = _timed("setup_scenarios", SWEEP_RUN.run_scenarios)
    table.collect = _timed("outputs_table", table.collect)
    plotting.stage_figures = _timed("outputs_figures", plotting.stage_figures)


def _sweep_copy(src: Path, runs: int, label: str, duration: float, folder: Path) -> Path:
    """The sweep file with ``runs``, ``controllers`` and ``duration`` replaced, in ``folder``."""
    text = src.read_text(encoding="utf-8")
    top, sep, rest = text.partition("\n[")  # the top-level keys come before the first table
    top = re.sub(r"(?m)^(runs|controllers|duration|base)\s*=.*\n?", "", top).rstrip("\n")
    base = load_sweep(src).base.source  # the resolved base file (a path works from anywhere)
    top += (
        f"\nbase = {json.dumps(str(base))}\nruns = {runs}\ncontrollers = [{json.dumps(label)}]"
        f"\nduration = {duration!r}\n"
    )
    out = folder / src.name
    out.write_text(top + sep + rest, encoding="utf-8")
    return out


def _run_cli(sweep_file: Path, out: Path) -> int:
    from quad_ctrl.cli import main

    with contextlib.redirect_stdout(sys.stderr):
        return main(["sweep", "-q", str(sweep_file), "--out", str(out), "--force"])


def _run_api(sweep_file: Path, label: str) -> int:
    from quad_ctrl.batch import run_many

    sweep = load_sweep(sweep_file)
    params = _timed("setup_draw", draw)(sweep)
    scenarios, _, invalid = _timed("setup_scenarios", run_scenarios)(
        sweep, list(range(len(params))), params
    )
    rows = run_many(scenarios, label)
    done = sum(r["termination"] == "completed" for r in rows)
    print(f"api: {len(rows)} runs, {done} completed, {len(invalid)} invalid", file=sys.stderr)
    return 0


def main() -> None:
    """Run the sweep and print the JSON object (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    here = Path(__file__).resolve().parent.parent
    ap.add_argument("--sweep", type=Path, default=here / "sweeps" / "gust_mc.toml")
    ap.add_argument("--runs", type=int, default=4096, help="runs of the one controller")
    ap.add_argument("--duration", type=float, default=0.5, help="each run's duration [s]")
    ap.add_argument("--label", default=None, help="controller (default: the sweep's first)")
    ap.add_argument("--path", choices=("cli", "api"), default="cli")
    ap.add_argument("--out", type=Path, default=None, help="cli: sweep folder (default: temp)")
    args = ap.parse_args()
    if args.runs < 1 or not args.duration > 0:
        ap.error("--runs must be >= 1 and --duration > 0")
    load_before = os.getloadavg()[0]
    src = load_sweep(args.sweep)
    label = args.label or (src.file.controllers or [c.label for c in src.base.controllers])[0]
    _instrument()
    with tempfile.TemporaryDirectory(prefix="sweep_total_") as tmp:
        sweep_file = _sweep_copy(args.sweep, args.runs, label, args.duration, Path(tmp))
        if args.path == "cli":
            code = _run_cli(sweep_file, args.out or Path(tmp) / "out")
        else:
            code = _run_api(sweep_file, label)
    total = time.perf_counter() - T_START
    s = SECONDS
    stepping = s.get("stepping", 0.0) + s.get("stepping_single", 0.0)
    setup = sum(v for k, v in s.items() if k.startswith("setup_"))
    n_steps = round(args.duration / src.base.file.physics.timestep)
    ru = resource.getrusage(resource.RUSAGE_SELF)
    print(
        json.dumps(
            {
                "path": args.path,
                "exit_code": code,
                "sweep": str(args.sweep),
                "controller": label,
                "runs": args.runs,
                "duration_s": args.duration,
                "vehicle_steps": args.runs * n_steps,
                "total_s": round(total, 3),
                "stepping_s": round(stepping, 3),
                "total_over_stepping": round(total / stepping, 3) if stepping > 0 else None,
                "vehicle_steps_per_stepping_s": round(args.runs * n_steps / stepping)
                if stepping > 0
                else None,
                "batch_s": round(setup + s.get("loop", 0.0), 3),
                "batch_over_stepping": round((setup + s.get("loop", 0.0)) / stepping, 3)
                if stepping > 0
                else None,
                "fill_s": round(s.get("fill", 0.0), 3),
                "fill_share": round(s.get("fill", 0.0) / total, 4),
                "fills": CALLS.get("fill", 0),
                "stepping_calls": CALLS.get("stepping", 0) + CALLS.get("stepping_single", 0),
                "loop_s": round(s.get("loop", 0.0), 3),
                "groups": CALLS.get("loop", 0),
                "setup_s": round(setup, 3),
                "setup_s_per_run": round(setup / args.runs, 6),
                "setup_parts_s": {
                    k.removeprefix("setup_"): round(v, 3)
                    for k, v in sorted(s.items())
                    if k.startswith("setup_")
                },
                "outputs_s": round(s.get("outputs_table", 0.0) + s.get("outputs_figures", 0.0), 3),
                "import_s": round(T_IMPORTED - T_START, 3),
                "cpu_s": round(ru.ru_utime + ru.ru_stime, 3),
                "peak_rss_mb": round(ru.ru_maxrss / 1024, 1),
                "load_1min": {
                    "before": round(load_before, 2),
                    "after": round(os.getloadavg()[0], 2),
                },
            }
        )
    )
    sys.exit(code)


if __name__ == "__main__":
    main()
