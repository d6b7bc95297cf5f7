"""The argument parser of ``quad-ctrl``: every command, option and value check."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from quad_ctrl.cli.exits import EXIT_BAD_INPUT
from quad_ctrl.errors import escape_text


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
    _set_option(r)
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
    _study_options(
        sw, "sweeps", "finish an interrupted sweep (the same sweep only; does not imply --force)"
    )
    sw.add_argument("--csv", action="store_true", help="also write runs.csv")
    _set_option(sw)
    tu = sub.add_parser(
        "tune", help="gain design: a controller's gains across a Monte Carlo set (TUNE.toml)"
    )
    tu.add_argument("tune", metavar="TUNE.toml")
    _study_options(
        tu, "tunes", "continue from the last complete generation (the same tune only; does not "
        "imply --force)",
    )  # fmt: skip
    _set_option(tu)
    cp = sub.add_parser("compare", help="finished run folders side by side: a table and figures")
    cp.add_argument("run_dir", nargs="+", metavar="RUN_DIR", help="run folders (1-64)")
    cp.add_argument("--out", metavar="DIR", help="output folder (default: runs/compare/)")
    cp.add_argument("--force", action="store_true", help="write into a folder holding other files")
    rp = sub.add_parser(
        "report", help="scenarios x vehicles x controllers into report.md/.html/.json (SUITE.toml)"
    )
    rp.add_argument("suite", metavar="SUITE.toml", help="a suite file or a shipped name (baseline)")
    _study_options(
        rp, "reports", "reuse every finished scenario x vehicle folder of the same suite, "
        "finish interrupted sweeps (does not imply --force)",
    )  # fmt: skip
    rp.add_argument(
        "--strict",
        action="store_true",
        help="exit 1 when a cell fails its acceptance criteria (default: 0, the report says so)",
    )
    an = sub.add_parser(
        "analyze", help="worst-case L2 gain, region of attraction and HJI region (any controller)"
    )
    an.add_argument("scenario")
    _set_option(an)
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
        "--roa-samples", type=_bounded("--roa-samples", 1, 100000, integer=True), default=100,
        help="initial attitudes on SO(3), 1-100000 (default 100)",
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
    _set_option(v)
    v.add_argument(
        "--max-memory",
        type=_byte_size,
        metavar="SIZE",
        help="memory cap the run would be held to, 64M-1P (default: as for run)",
    )
    b = sub.add_parser("bench", help="closed-loop speed against bare mj_step")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.add_argument("--scenario", default="paper", help="scenario (default: paper)")
    _set_option(b)
    b.add_argument(
        "--repeats", type=_bounded("--repeats", 1, 100, integer=True), default=5,
        help="interleaved repetitions (the median of the per-repeat ratios), 1-100",
    )  # fmt: skip
    b.add_argument(
        "--duration", type=_bounded("--duration", 0.01, 600), default=5.0,
        help="simulated seconds per repetition, 0.01-600",
    )  # fmt: skip
    b.add_argument(
        "--controller",
        default="composite",
        metavar="LABEL",
        help="the scenario's controller label of the single-run figures (default: composite)",
    )
    b.add_argument("--loop-only", action="store_true", help="skip the recording/render figures")
    b.add_argument(
        "--scaling",
        action="store_true",
        help="also the scaling table: vehicle-steps/s at B = 1, 64, 256, 1024, 4096 on the paper "
        "and gust scenarios (0.5 s runs) beside bare batched MuJoCo (several minutes)",
    )
    b.add_argument(
        "--setup", action="store_true", help="also setup_s_per_run at 4,096 runs (~15 s more)"
    )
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
        if "out of range" not in str(exc):
            raise argparse.ArgumentTypeError(f"--max-memory: {exc}") from None
        v = 0
    if not 64 * 2**20 <= v <= 2**50:  # the range --help states
        raise argparse.ArgumentTypeError(f"--max-memory must be 64M-1P, got {escape_text(text)!r}")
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


def _study_options(p: argparse.ArgumentParser, folder: str, resume_help: str) -> None:
    """The options every batched study (``sweep``, ``tune``) takes, with the same meaning."""
    p.add_argument("--out", metavar="DIR", help=f"output folder (default: runs/{folder}/<name>/)")
    p.add_argument("--resume", action="store_true", help=resume_help)
    p.add_argument("--force", action="store_true", help="write into a folder holding other files")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler: tcp://HOST:PORT, tls://HOST:PORT or 'local' (10 s to connect)",
    )
    p.add_argument(
        "--worker-wait",
        type=_bounded("--worker-wait", 1, 3600),
        default=30.0,
        metavar="SECONDS",
        help="with --scheduler: seconds to wait while the scheduler has no worker (none joined, "
        "or all died) before giving up with exit 2, 1-3600 (default: 30)",
    )
    p.add_argument(
        "--max-memory",
        type=_byte_size,
        metavar="SIZE",
        help="memory cap of each batch's estimate, 64M-1P (default: 4G or the machine's "
        "available memory, whichever is smaller)",
    )


def _set_option(p: argparse.ArgumentParser) -> None:
    """``--set KEY=VALUE`` (repeatable): the scenario (a sweep's base) with that key changed."""
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        dest="overrides",
        help="set a scenario key before validation (repeatable; the file's dotted keys, a TOML "
        "value, e.g. --set plant.inertia_scale=1.2 --set controllers.hinf.a=3.0; recorded "
        "in summary.json overrides)",
    )
