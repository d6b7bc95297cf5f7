"""Paper-style PNG figures of a run (attitude, control, rates, disturbance, rotors, position).

Works from in-memory results (``quad-ctrl run --plots DIR``) or from a finished run's folder
(``quad-ctrl plot RUN_DIR``, reading its summary.json and CSVs), so both give the same figures
(the series: :mod:`quad_ctrl.outputs.figdata`; which figures a run gets:
:mod:`quad_ctrl.outputs.figrun`).
"""

from __future__ import annotations

import os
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
from quad_ctrl.outputs import figrun, figstyle
from quad_ctrl.outputs.figdata import Series, load_run_dir, series_from_csv, series_from_result
from quad_ctrl.outputs.figrange import bulk_ylim_with_inset

__all__ = ["FIGURES", "load_run_dir", "series_from_csv", "series_from_result", "write_figures"]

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
    "position.png": (
        "Position (world): CoM pos_* against the reference pos_ref_*, and the tracking error",
        [
            ("x [m]", "pos", 0),
            ("y [m]", "pos", 1),
            ("z [m]", "pos", 2),
            ("tracking error [m]", "pos_err", 0),
        ],
    ),
    "path.png": ("Path seen from above (x-y, equal axes)", []),  # drawn by figrun.path_figure
}


def _reference_label(comp: int, facts: figrun.RunFacts) -> str:
    """Legend label of the position reference on panel ``comp`` (0 x, 1 y, 2 z)."""
    if facts.position_reference:
        return "reference pos_ref"
    if facts.altitude_hold:
        return "z_ref (altitude hold)" if comp == 2 else "start (x, y not flown)"
    return "start (not flown)"


def _panel_curves(
    series: dict[str, Series], key: str, comp: int, facts: figrun.RunFacts | None = None
) -> list[tuple[str, NDArray[np.float64], NDArray[np.float64], dict[str, Any]]]:
    """(label, t, y, plot keywords) of every curve of one panel, in drawing order.

    The true disturbance and the position reference are drawn once, wide and faint underneath
    (all runs of a scenario share them); with sensor noise (``facts.noisy``) the attitude error
    is drawn faint with its moving RMS (:func:`quad_ctrl.outputs.figrun.moving_rms`) on top.
    """
    facts = facts if facts is not None else figrun.facts_from_series(series)
    curves = []
    under_drawn = False
    under_kw = {"color": "black", "linewidth": 3.4, "alpha": 0.35, "zorder": 1.5}
    for k, (label, s) in enumerate(series.items()):
        data, t = s.get("pos" if key == "pos_err" else key), s.get("t")
        if data is None or t is None:
            continue
        style = figstyle.controller_style(k)
        if key == "d":
            if not under_drawn:  # wide and faint underneath: an estimate on top of it still shows
                curves.append(("true d", t, data[:, comp], under_kw))
                under_drawn = True
            if s.get("dhat") is not None:
                curves.append((f"{label} $\\hat d$", t, s["dhat"][:, comp], style))
            continue
        if key == "pos" and s.get("pos_ref") is not None and not under_drawn:
            curves.append((_reference_label(comp, facts), t, s["pos_ref"][:, comp], under_kw))
            under_drawn = True
        if key == "pos_err":
            if s.get("pos_ref") is None:
                continue
            err, what = figrun.position_error(data, s["pos_ref"], facts)
            curves.append((f"{label} {what}", t, err, style))
            continue
        if key == "att_err" and facts.noisy and len(t) > 1:
            raw = {"color": style["color"], "linewidth": 0.6, "alpha": 0.3, "zorder": 1.4}
            curves.append((f"{label} raw", t, data[:, comp], raw))
            rms = figrun.moving_rms(t, data[:, comp])
            win = figrun.RMS_WINDOW_S
            curves.append((f"{label} moving RMS ({win:g} s centred window)", t, rms, style))
            continue
        curves.append((label, t, data[:, comp], style))
    return curves


def _settling_bands(series: dict[str, Series]) -> list[float]:
    """The runs' distinct settling bands [rad], in order (one for the runs of one scenario)."""
    bands: list[float] = []
    for s in series.values():
        band = s.get("settling_band")
        if band is not None and np.size(band) and np.isfinite(np.ravel(band)[0]):
            b = float(np.ravel(band)[0])
            if b not in bands:
                bands.append(b)
    return bands


def _figure(
    name: str,
    series: dict[str, Series],
    limits: tuple[float, float] | None,
    *,
    settling_band: float | None = None,
    facts: figrun.RunFacts | None = None,
) -> plt.Figure | None:
    """One figure (see :mod:`quad_ctrl.outputs.figstyle` for the rules it follows), or None.

    Args:
        name: a key of :data:`FIGURES`.
        series: label -> plotted series.
        limits: rotor thrust limits [N] drawn on the rotor panels (None: not drawn).
        settling_band: the attitude-error band [rad] drawn on the error panel (default: the
            series' own ``settling_band``).
        facts: what the scenario holds (default: read off the series,
            :func:`quad_ctrl.outputs.figrun.facts_from_series`).

    Returns:
        The figure, or None when it does not apply to the run (:func:`figrun.applies`:
        ``position.png`` and ``path.png`` in free flight only, ``disturbance.png`` with a
        disturbance or an observer only, ``rotors.png`` with rotors only).
    """
    facts = facts if facts is not None else figrun.facts_from_series(series)
    if not figrun.applies(name, series, facts):
        return None
    if name == "path.png":
        return figrun.path_figure(series, facts)
    title, panels = FIGURES[name]
    bands = [settling_band] if settling_band is not None else _settling_bands(series)
    fig, axes = plt.subplots(
        len(panels),
        1,
        figsize=(10.5, 2.5 * len(panels) + 0.6),
        sharex=True,
        squeeze=False,
        layout="constrained",
    )
    for row, (ax, (ylabel, key, comp)) in enumerate(zip(axes[:, 0], panels, strict=True)):
        curves = _panel_curves(series, key, comp, facts)
        for label, t, y, kw in curves:
            ax.plot(t, y, label=label, **kw)
        include: list[float] = []
        if key == "f" and limits is not None:
            for lim in limits:
                ax.axhline(lim, color="grey", lw=0.8, ls=":")
            include += list(limits)
        if key == "att_err":
            differ = " (the runs' bands differ)" if len(bands) > 1 else ""
            for j, band in enumerate(bands):
                colour = ("tab:green", "tab:olive", "tab:cyan")[j % 3]
                ax.axhline(band, color=colour, lw=1.0, ls="--", zorder=1.8,
                           label=f"settling band {band:g} rad{differ}")  # fmt: skip
                include.append(band)
        bulk_ylim_with_inset(ax, [(t, y, kw) for _, t, y, kw in curves], include=include)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        figstyle.note_equal_curves(
            ax,
            {lab: (t, y) for lab, t, y, _ in curves},
            curve_entries=row == 0 or len(series) <= 3,  # many runs: named once, at the top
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
    facts: figrun.RunFacts | None = None,
    only: Iterable[str] | None = None,
) -> list[str]:
    """Write the PNG figures that apply to the run into ``out_dir``; returns their names.

    ``facts``: what the scenario holds (:class:`quad_ctrl.outputs.figrun.RunFacts`; default:
    read off the series), which decides the figures written (see :func:`_figure`).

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
        fig = _figure(name, series, rotor_limits, facts=facts)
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
