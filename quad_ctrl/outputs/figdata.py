"""The plotted series of a run: from in-memory results or from a finished run's folder.

``quad-ctrl run --plots DIR`` draws from the :class:`~quad_ctrl.sim.runner.RunResult`
(:func:`series_from_result`), ``quad-ctrl plot RUN_DIR`` from the folder's summary.json and
CSVs (:func:`load_run_dir`, every file checked first), so both give the same figures.
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quad_ctrl.errors import OutputError
from quad_ctrl.rotations import quat_to_rpy
from quad_ctrl.sim.runner import RunResult

__all__ = ["Series", "load_run_dir", "series_from_csv", "series_from_result"]

Series = dict[str, NDArray[np.float64] | None]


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
        "pos": r.pos_world,
        "pos_ref": r.pos_ref_world,
        "settling_band": np.array([r.metrics.settling_band]),
    }


#: most bytes of one CSV row quad-ctrl writes (58 columns of at most 20 characters and commas)
_MAX_ROW_BYTES = 1300
#: and of a controller's extra signals (extra_<name>: at most 16, %.17g of at most 24 characters)
_MAX_EXTRA_ROW_BYTES = 16 * 25
_MAX_SUMMARY_BYTES = 64 << 20
_MAX_ROWS = 10**8


def _read_checked_csv(path: Path, expected_rows: int | None) -> list[dict[str, str]]:
    """Rows of a run CSV, read only if it passes every check (else OutputError).

    It must be a regular file of plausible size, complete, with quad-ctrl's header and (if
    given) exactly ``expected_rows`` rows.
    """
    from quad_ctrl.errors import ConfigError, escape_text
    from quad_ctrl.outputs.csvfile import BATTERY_COLUMNS, CSV_COLUMNS, ROTOR_COLUMNS, is_extra
    from quad_ctrl.resources import read_regular

    shown = escape_text(path)
    row_cap = _MAX_ROW_BYTES + _MAX_EXTRA_ROW_BYTES
    cap = 4096 + row_cap * (expected_rows if expected_rows is not None else _MAX_ROWS)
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
    batt = rotors + list(BATTERY_COLUMNS)
    n_extra = 0  # the controller's own signals, last (quad_ctrl.outputs.csvfile.EXTRA_COLUMNS)
    while n_extra < len(header) and is_extra(header[len(header) - 1 - n_extra]):
        n_extra += 1
    fixed = header[: len(header) - n_extra]
    if fixed not in (plain, rotors, batt, old, old + list(ROTOR_COLUMNS)):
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
            "pos": cols("pos_x", "pos_y", "pos_z"),
            "pos_ref": cols("pos_ref_x", "pos_ref_y", "pos_ref_z"),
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
        if isinstance(summary, dict) and "runs" not in summary and "sweep" in summary:
            raise OutputError(
                f"{escape_text(run_dir)}: a sweep folder (quad-ctrl sweep's summary.json), not "
                "a run folder; this command reads the folder of one `quad-ctrl run` (a sweep "
                "writes its table and figures itself)"
            )
        runs = summary["runs"]
        if not isinstance(runs, dict) or not runs:
            raise ValueError("no runs")
    except OutputError:
        raise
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
