"""``bode.png`` and ``nyquist.png``: the loop gain at the plant input, per axis, per controller.

Drawn from the ``margins`` block of ``analysis.json`` (its ``loop_response``), so every curve is
the stored response; the margins python-control computed are marked on them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from quad_ctrl.studies.margins.loop import AXES

__all__ = ["margin_figures"]


def _linearised(ctrl: dict[str, Any]) -> list[tuple[int, str, dict[str, Any]]]:
    out = []
    for k, (lab, e) in enumerate(ctrl.items()):
        m = e.get("margins")
        if m and m.get("linearised") and "loop_response" in m:
            out.append((k, lab, m))
    return out


def _period(items: list[tuple[int, str, dict[str, Any]]]) -> str:
    ts = sorted({m["control_period_s"] for _, _, m in items})
    return ", ".join(f"{t:g}" for t in ts)


def _bode(plt: Any, figstyle: Any, items: list[Any], path: Path) -> None:
    fig, axs = plt.subplots(2, 3, figsize=(11.0, 6.0), sharex="col")
    for k, lab, m in items:
        st = figstyle.controller_style(k)
        st = {key: st[key] for key in ("color", "linestyle", "linewidth")}
        resp = m["loop_response"]
        f = np.array(resp["frequency_hz"])
        for i, ax in enumerate(AXES):
            g = np.array(resp[ax]["re"]) + 1j * np.array(resp[ax]["im"])
            mag = 20.0 * np.log10(np.maximum(np.abs(g), 1e-300))
            ph = np.degrees(np.unwrap(np.angle(g)))
            ph -= 360.0 * np.ceil(ph[0] / 360.0)  # start in (-360, 0] deg: -90 per integrator
            a = m["axes"][ax]
            lbl = f"{lab}: GM {_fmt(a['gain_margin_db'], '.3g')} dB, PM "
            lbl += f"{_fmt(a['phase_margin_deg'], '.3g')} deg"
            axs[0, i].semilogx(f, mag, label=lbl, **st)
            axs[1, i].semilogx(f, ph, **st)
            if a["crossover_hz"] is not None:
                fc = a["crossover_hz"]
                axs[0, i].axvline(fc, color=st["color"], ls=":", lw=0.8)
                axs[1, i].axvline(fc, color=st["color"], ls=":", lw=0.8)
                ph_c = np.interp(np.log(fc), np.log(f), ph)
                axs[1, i].plot([fc, fc], [ph_c, ph_c - a["phase_margin_deg"]], color=st["color"])
    for i, ax in enumerate(AXES):
        axs[0, i].axhline(0.0, color="k", lw=0.6)
        axs[1, i].axhline(-180.0, color="k", lw=0.6)
        for r in range(2):
            axs[r, i].grid(True, which="both", alpha=0.3)
        axs[0, i].set_title(f"{ax} axis broken at the plant input", fontsize=9)
        axs[1, i].set_xlabel("frequency [Hz]")
        axs[0, i].legend(fontsize=6)
        axs[0, i].set_ylabel("|L| [dB]")
        axs[1, i].set_ylabel("arg L [deg]")
    fig.suptitle(
        f"Loop gain L at the plant input (torque), other axes closed; discrete time at T = "
        f"{_period(items)} s\ndotted: gain crossover; bar: phase margin to -180 deg",
        fontsize=9,
    )
    fig.tight_layout()
    figstyle.check_units(fig)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _nyquist(plt: Any, figstyle: Any, items: list[Any], path: Path) -> None:
    fig, axs = plt.subplots(1, 3, figsize=(11.0, 4.0))
    circ = np.exp(1j * np.linspace(0.0, 2.0 * np.pi, 200))
    for k, lab, m in items:
        st = figstyle.controller_style(k)
        st = {key: st[key] for key in ("color", "linestyle", "linewidth")}
        resp = m["loop_response"]
        for i, ax in enumerate(AXES):
            g = np.array(resp[ax]["re"]) + 1j * np.array(resp[ax]["im"])
            ms = m["axes"][ax]["sensitivity_peak"]
            axs[i].plot(g.real, g.imag, label=f"{lab}: Ms {_fmt(ms, '.3g')}", **st)
            axs[i].plot(g.real, -g.imag, alpha=0.35, **st)
    for i, ax in enumerate(AXES):
        axs[i].plot(circ.real, circ.imag, color="0.6", lw=0.6)
        axs[i].plot([-1.0], [0.0], marker="+", color="r", ms=10, ls="none")
        axs[i].set_xlim(-3.0, 2.0)
        axs[i].set_ylim(-2.5, 2.5)
        axs[i].set_aspect("equal")
        axs[i].grid(True, alpha=0.3)
        axs[i].set_xlabel("Re L [-]")
        axs[i].set_title(f"{ax} axis", fontsize=9)
        axs[i].legend(fontsize=6, loc="lower right")
        axs[i].set_ylabel("Im L [-]")
    fig.suptitle(
        f"Nyquist plot of L at the plant input (torque), discrete time at T = {_period(items)} "
        "s, 0 to Nyquist (faint: mirror); +: the critical point -1; grey: unit circle",
        fontsize=9,
    )
    fig.tight_layout()
    figstyle.check_units(fig)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fmt(v: float | None, spec: str) -> str:
    return "n/a" if v is None else format(v, spec)


def margin_figures(
    out_dir: Path,
    ctrl: dict[str, Any],
    plt: Any,
    figstyle: Any,
    only: tuple[str, ...] = ("bode.png", "nyquist.png"),
) -> list[str]:
    """``bode.png`` and ``nyquist.png`` (those in ``only``) if any controller was linearised."""
    items = _linearised(ctrl)
    if not items:
        return []
    drawn = []
    for name, draw in (("bode.png", _bode), ("nyquist.png", _nyquist)):
        if name in only:
            draw(plt, figstyle, items, out_dir / name)
            drawn.append(name)
    return drawn
