"""Paper-style PNG figures of a run (attitude, control effort, rates, disturbance, rotors).

Works from in-memory results (``quad-ctrl run --plots DIR``) or from a finished run's folder
(``quad-ctrl plot RUN_DIR``, reading its summary.json and CSVs), so both give the same figures.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from quad_ctrl.errors import OutputError
from quad_ctrl.rotations import geodesic_angle, quat_to_rpy
from quad_ctrl.runner import RunResult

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
        "att_err": geodesic_angle(r.quat_wxyz)[:, None],
        "omega": r.omega_body,
        "tau": r.torque_body,
        "d": r.dist_body,
        "dhat": r.dhat_body,
        "f": r.rotor_thrust,
    }


def series_from_csv(path: Path) -> Series:
    """The plotted series from a run's ``<label>.csv``."""
    try:
        with path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as exc:
        raise OutputError(f"{path}: cannot read: {exc.strerror}") from None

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
    """Series per controller and the summary of a finished run folder."""
    summary_path = run_dir / "summary.json"
    if not summary_path.is_file():
        raise OutputError(f"{run_dir}: no summary.json (not a finished quad-ctrl run folder)")
    try:
        summary = json.loads(summary_path.read_text("utf-8"))
        runs = summary["runs"]
    except (OSError, ValueError, KeyError) as exc:
        raise OutputError(f"{summary_path}: unreadable summary ({exc})") from None
    return {lab: series_from_csv(run_dir / info["csv"]) for lab, info in runs.items()}, summary


def _figure(
    name: str, series: dict[str, Series], limits: tuple[float, float] | None
) -> plt.Figure | None:
    title, panels = FIGURES[name]
    if name == "rotors.png" and not any(s["f"] is not None for s in series.values()):
        return None
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(9, 2.2 * len(panels) + 0.6), sharex=True, squeeze=False
    )
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (ylabel, key, comp) in zip(axes[:, 0], panels, strict=True):
        true_drawn = False
        for k, (label, s) in enumerate(series.items()):
            data = s[key]
            if data is None or s["t"] is None:
                continue
            t = s["t"]
            if key == "d":
                if not true_drawn:
                    ax.plot(t, data[:, comp], color="black", lw=1.2, ls="--", label="true d")
                    true_drawn = True
                if s["dhat"] is not None:
                    ax.plot(
                        t,
                        s["dhat"][:, comp],
                        color=colors[k % len(colors)],
                        lw=1.2,
                        label=f"{label} $\\hat d$",
                    )
                continue
            ax.plot(t, data[:, comp], color=colors[k % len(colors)], lw=1.2, label=label)
        if key == "f" and limits is not None:
            for lim in limits:
                ax.axhline(lim, color="grey", lw=0.8, ls=":")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def write_figures(
    out_dir: str | Path,
    series: dict[str, Series],
    *,
    rotor_limits: tuple[float, float] | None = (0.0, 4.0),
    staging: Any = None,
) -> list[str]:
    """Write the PNG figures into ``out_dir``; returns the file names written.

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
