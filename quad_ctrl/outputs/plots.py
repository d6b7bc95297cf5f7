"""Paper-style PNG figures of a run (attitude, control effort, rates, disturbance, rotors).

Works from in-memory results (``quad-ctrl run --plots DIR``) or from a finished run's folder
(``quad-ctrl plot RUN_DIR``, reading its summary.json and CSVs), so both give the same figures.
"""

from __future__ import annotations

import csv
import json
import os
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from quad_ctrl import signals
from quad_ctrl.errors import OutputError
from quad_ctrl.outputs import figstyle
from quad_ctrl.outputs.figrange import bulk_ylim_with_inset
from quad_ctrl.rotations import quat_to_rpy
from quad_ctrl.sim.runner import RunResult

__all__ = ["FIGURES", "series_from_csv", "series_from_result", "write_figures"]

Series = dict[str, NDArray[np.float64] | None]

#: figure file -> (title, [(panel y-label, series key, component index)])
FIGURES: dict[str, tuple[str, list[tuple[str, str, int]]]] = {
    "attitude.png": (
        "Attitude (ZYX Euler angles) and geodesic error",
        [
            ("roll $\\phi$ [rad]", "rpy", 0),
            ("pitch $\\theta$ [rad]", "rpy", 1),
            ("yaw $\\psi$ [rad]", "rpy", 2),
            ("attitude error [rad]", "att_err", 0),
        ],
    ),
    "control.png": (
        "Control effort (applied body torque)",
        [
            ("$\\tau_x$ [N m]", "tau", 0),
            ("$\\tau_y$ [N m]", "tau", 1),
            ("$\\tau_z$ [N m]", "tau", 2),
        ],
    ),
    "rates.png": (
        "Angular velocity (body frame)",
        [
            ("$\\omega_x$ [rad/s]", "omega", 0),
            ("$\\omega_y$ [rad/s]", "omega", 1),
            ("$\\omega_z$ [rad/s]", "omega", 2),
        ],
    ),
    "disturbance.png": (
        "Disturbance: true d against observer estimate $\\hat d$ (body frame)",
        [("$d_x$ [N m]", "d", 0), ("$d_y$ [N m]", "d", 1), ("$d_z$ [N m]", "d", 2)],
    ),
    "rotors.png": (
        "Rotor thrusts",
        [
            ("$f_1$ [N]", "f", 0),
            ("$f_2$ [N]", "f", 1),
            ("$f_3$ [N]", "f", 2),
            ("$f_4$ [N]", "f", 3),
        ],
    ),
}


def series_from_result(r: RunResult) -> Series:
    """The plotted series of one run."""
    return {
        "t": r.t,
        "rpy": quat_to_rpy(r.quat_wxyz) if len(r.t) else np.zeros((0, 3)),
        "att_err": r.att_err[:, None],  # to the run's reference
        "omega": r.omega_body,
        "tau": r.torque_body,
        "d": r.dist_body,
        "dhat": r.dhat_body,
        "f": r.rotor_thrust,
        "settling_band": np.array([r.metrics.settling_band]),
    }


#: most bytes of one CSV row quad-ctrl writes (58 columns of at most 20 characters and commas)
_MAX_ROW_BYTES = 1300
_MAX_SUMMARY_BYTES = 64 << 20
_MAX_ROWS = 10**8


def _read_checked_csv(path: Path, expected_rows: int | None) -> list[dict[str, str]]:
    """Rows of a run CSV, read only if it passes every check (else OutputError).

    It must be a regular file of plausible size, complete, with quad-ctrl's header and (if
    given) exactly ``expected_rows`` rows.
    """
    from quad_ctrl.errors import ConfigError, escape_text
    from quad_ctrl.outputs.csvfile import CSV_COLUMNS, ROTOR_COLUMNS
    from quad_ctrl.resources import read_regular

    shown = escape_text(path)
    cap = 4096 + _MAX_ROW_BYTES * (expected_rows if expected_rows is not None else _MAX_ROWS)
    try:
        blob = read_regular(path, "run CSV", cap)
    except ConfigError as exc:
        raise OutputError(str(exc)) from None
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError:
        raise OutputError(f"{shown}: not UTF-8 text; not a quad-ctrl run CSV") from None
    if not text.endswith("\n"):
        raise OutputError(f"{shown}: truncated (the last line is incomplete)")
    lines = text.split("\n")[:-1]
    header = lines[0].split(",") if lines else []
    plain, rotors = list(CSV_COLUMNS), list(CSV_COLUMNS) + list(ROTOR_COLUMNS)
    old = [c for c in plain if not c.startswith("quat_nom_")]  # before quat_nom_* (0.x)
    if header not in (plain, rotors, old, old + list(ROTOR_COLUMNS)):
        raise OutputError(f"{shown}: not a quad-ctrl run CSV (unexpected header)")
    n = len(lines) - 1
    if expected_rows is not None and n != expected_rows:
        raise OutputError(
            f"{shown}: holds {n} data rows but summary.json says {expected_rows} (truncated or "
            "replaced); not plotted"
        )
    if n == 0:
        raise OutputError(f"{shown}: has a header but no data rows; nothing to plot")
    for k, line in enumerate(lines[1:], start=2):
        if line.count(",") != len(header) - 1:
            raise OutputError(f"{shown}:{k}: {line.count(',') + 1} fields, expected {len(header)}")
    return list(csv.DictReader(lines))


def series_from_csv(path: Path, expected_rows: int | None = None) -> Series:
    """The plotted series from a run's ``<label>.csv`` (checked: see :func:`load_run_dir`)."""
    rows = _read_checked_csv(Path(path), expected_rows)

    def cols(*names: str) -> NDArray[np.float64]:
        return np.array([[float(row[n]) for n in names] for row in rows]).reshape(
            len(rows), len(names)
        )

    try:
        has_dhat = bool(rows) and rows[0].get("dhat_x", "") != ""
        has_f = bool(rows) and "f1" in rows[0]
        return {
            "t": cols("t")[:, 0],
            "rpy": cols("roll", "pitch", "yaw"),
            "att_err": cols("att_err"),
            "omega": cols("omega_x", "omega_y", "omega_z"),
            "tau": cols("tau_x", "tau_y", "tau_z"),
            "d": cols("d_x", "d_y", "d_z"),
            "dhat": cols("dhat_x", "dhat_y", "dhat_z") if has_dhat else None,
            "f": cols("f1", "f2", "f3", "f4") if has_f else None,
        }
    except (KeyError, ValueError) as exc:
        raise OutputError(f"{path}: not a quad-ctrl run CSV ({exc})") from None


def load_run_dir(run_dir: Path) -> tuple[dict[str, Series], dict[str, Any]]:
    """Series per controller and the summary of a finished run folder.

    Reads only regular files inside ``run_dir`` (summary.json of at most 64 MiB; each CSV a
    plain file name listed by the summary, no path, no symlink out of the folder), each CSV at
    most the size its row count allows, complete, with quad-ctrl's header and exactly the rows
    summary.json gives.
    """
    from quad_ctrl.errors import ConfigError, escape_text
    from quad_ctrl.resources import read_regular

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise OutputError(f"{escape_text(run_dir)}: not a folder (a finished quad-ctrl run)")
    summary_path = run_dir / "summary.json"
    if not summary_path.is_file():
        raise OutputError(
            f"{escape_text(run_dir)}: no summary.json (not a finished quad-ctrl run folder)"
        )
    try:
        summary = json.loads(read_regular(summary_path, "summary.json", _MAX_SUMMARY_BYTES))
        runs = summary["runs"]
        if not isinstance(runs, dict) or not runs:
            raise ValueError("no runs")
    except ConfigError as exc:
        raise OutputError(str(exc)) from None
    except RecursionError:
        raise OutputError(
            f"{escape_text(summary_path)}: unreadable summary (nested too deep)"
        ) from None
    except (ValueError, KeyError, TypeError) as exc:
        raise OutputError(
            f"{escape_text(summary_path)}: unreadable summary ({escape_text(exc)})"
        ) from None
    root = run_dir.resolve()
    files: dict[str, tuple[Path, int]] = {}
    for lab, info in runs.items():
        name = info.get("csv") if isinstance(info, dict) else None
        rows = info.get("rows") if isinstance(info, dict) else None
        shown = escape_text(name)
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.-]{1,200}\.csv", name):
            raise OutputError(
                f"{escape_text(summary_path)}: runs.{escape_text(lab)}.csv = {shown!r} is not a "
                "plain file name inside the run folder; not read"
            )
        target = run_dir / name
        if target.resolve().parent != root:
            raise OutputError(
                f"{escape_text(summary_path)}: runs.{escape_text(lab)}.csv = {shown!r} leads "
                "outside the run folder; not read"
            )
        if not isinstance(rows, int) or isinstance(rows, bool) or not 0 <= rows <= _MAX_ROWS:
            raise OutputError(
                f"{escape_text(summary_path)}: runs.{escape_text(lab)}.rows = "
                f"{escape_text(rows)!r} is not a row count 0-{_MAX_ROWS:.0e}"
            )
        files[lab] = (target, rows)
    series = {lab: series_from_csv(path, rows) for lab, (path, rows) in files.items()}
    for lab, info in runs.items():
        metrics = info.get("metrics") if isinstance(info, dict) else None
        band = metrics.get("settling_band") if isinstance(metrics, dict) else None
        if isinstance(band, int | float) and not isinstance(band, bool) and 0 < band <= np.pi:
            series[lab]["settling_band"] = np.array([float(band)])  # else: no band drawn
    return series, summary


def _panel_curves(
    series: dict[str, Series], key: str, comp: int
) -> list[tuple[str, NDArray[np.float64], NDArray[np.float64], dict[str, Any]]]:
    """(label, t, y, plot keywords) of every curve of one panel, in drawing order."""
    curves = []
    true_drawn = False
    for k, (label, s) in enumerate(series.items()):
        data, t = s.get(key), s.get("t")
        if data is None or t is None:
            continue
        style = figstyle.controller_style(k)
        if key == "d":
            if not true_drawn:  # wide and faint underneath: an estimate on top of it still shows
                true_kw = {"color": "black", "linewidth": 3.4, "alpha": 0.35, "zorder": 1.5}
                curves.append(("true d", t, data[:, comp], true_kw))
                true_drawn = True
            if s.get("dhat") is not None:
                curves.append((f"{label} $\\hat d$", t, s["dhat"][:, comp], style))
            continue
        curves.append((label, t, data[:, comp], style))
    return curves


def _settling_band(series: dict[str, Series]) -> float | None:
    """The runs' settling band [rad] (the first one given; all runs of a scenario share it)."""
    for s in series.values():
        band = s.get("settling_band")
        if band is not None and np.size(band) and np.isfinite(np.ravel(band)[0]):
            return float(np.ravel(band)[0])
    return None


def _figure(
    name: str,
    series: dict[str, Series],
    limits: tuple[float, float] | None,
    *,
    settling_band: float | None = None,
) -> plt.Figure | None:
    """One figure (see :mod:`quad_ctrl.outputs.figstyle` for the rules it follows), or None.

    Args:
        name: a key of :data:`FIGURES`.
        series: label -> plotted series.
        limits: rotor thrust limits [N] drawn on the rotor panels (None: not drawn).
        settling_band: the attitude-error band [rad] drawn on the error panel (default: the
            series' own ``settling_band``).
    """
    title, panels = FIGURES[name]
    if name == "rotors.png" and not any(s.get("f") is not None for s in series.values()):
        return None
    band = settling_band if settling_band is not None else _settling_band(series)
    fig, axes = plt.subplots(
        len(panels),
        1,
        figsize=(10.5, 2.5 * len(panels) + 0.6),
        sharex=True,
        squeeze=False,
        layout="constrained",
    )
    for ax, (ylabel, key, comp) in zip(axes[:, 0], panels, strict=True):
        curves = _panel_curves(series, key, comp)
        for label, t, y, kw in curves:
            ax.plot(t, y, label=label, **kw)
        include: list[float] = []
        if key == "f" and limits is not None:
            for lim in limits:
                ax.axhline(lim, color="grey", lw=0.8, ls=":")
            include += list(limits)
        if key == "att_err" and band is not None:
            ax.axhline(band, color="tab:green", lw=1.0, ls="--", zorder=1.8,
                       label=f"settling band {band:g} rad")  # fmt: skip
            include.append(band)
        bulk_ylim_with_inset(ax, [(t, y, kw) for _, t, y, kw in curves], include=include)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        figstyle.note_equal_curves(
            ax,
            {lab: (t, y) for lab, t, y, _ in curves},
            loc="upper left",
            bbox_to_anchor=(1.005, 1.0),
            fontsize=7,
        )
    axes[-1, 0].set_xlabel("time t [s]")
    fig.suptitle(title)
    fig.align_ylabels(axes[:, 0])
    figstyle.check_units(fig)
    return fig


def write_figures(
    out_dir: str | Path,
    series: dict[str, Series],
    *,
    rotor_limits: tuple[float, float] | None = (0.0, 4.0),
    staging: Any = None,
    only: Iterable[str] | None = None,
) -> list[str]:
    """Write the PNG figures into ``out_dir``; returns the file names written.

    ``only``: the names (keys of :data:`FIGURES`) to draw, of those that apply (default: all).

    Each figure goes to a temporary name; with ``staging`` (an :class:`outputs.Staging`) the
    renames wait for the caller's commit, otherwise each is renamed when complete.
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"--plots {out}: cannot create folder: {exc.strerror}") from None
    written = []
    for name in FIGURES:
        if only is not None and name not in only:
            continue
        signals.raise_if_requested()  # per figure
        fig = _figure(name, series, rotor_limits)
        if fig is None:
            continue
        if staging is not None:
            tmp = staging.temp_for(out / name)
        else:
            tmp = out / f".{Path(name).stem}.{os.getpid()}.partial.png"
        try:
            fig.savefig(tmp, dpi=110)
            if staging is None:
                os.replace(tmp, out / name)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        finally:
            plt.close(fig)
        written.append(name)
    return written
