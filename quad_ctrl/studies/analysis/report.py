"""Everything ``quad-ctrl analyze`` reports per controller, its one-line summary and figures."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from quad_ctrl.scenario import Scenario
from quad_ctrl.studies.analysis.hji import hji_not_applicable, hji_region
from quad_ctrl.studies.analysis.l2gain import GainSearch, l2_gain_search, planned_runs
from quad_ctrl.studies.analysis.linear import discrete_axis_gain, hinf_norm
from quad_ctrl.studies.analysis.roa import DEFAULT_ALTITUDE_LOSS_M, region_of_attraction
from quad_ctrl.studies.analysis.variants import sensor_age

__all__ = ["analyze", "figures", "plant_inertia", "summary_line"]


def plant_inertia(sc: Scenario) -> np.ndarray:
    """Diagonal inertia of the simulated plant [kg m^2] (payload not included)."""
    p = sc.file.plant
    if p.inertia is not None:
        return np.asarray(p.inertia, dtype=np.float64)
    from quad_ctrl.sim.vehicle import base_inertia

    return np.asarray(base_inertia()) * np.asarray(p.scale3())


def _linear_reference(sc: Scenario, name: str, params: Any, f_lo: float, f_hi: float) -> dict:
    """Closed-form H-infinity norm of the linearised sampled ``hinf`` loop, where it exists."""
    sf = sc.file
    why = None
    if name != "hinf":
        why = f"closed form only for the hinf law (this is {name!r})"
    elif sf.vehicle.actuation != "torque":
        why = "closed form only for ideal torque actuation (rotors add lag and saturation)"
    elif sc.n_sub != 1:
        why = "closed form only when the control period equals the physics step"
    if why is not None:
        return {"linear_hinf_norm": None, "linear_hinf_norm_reason": why}
    j = plant_inertia(sc)
    lat = sensor_age(sc)
    h = sf.physics.timestep
    per_axis = [
        hinf_norm(
            lambda f, jj=jj: discrete_axis_gain(params.a, params.b, jj, h, lat, f), f_lo, f_hi
        )
        for jj in j
    ]
    k = int(np.argmax([g for g, _ in per_axis]))
    return {
        "linear_hinf_norm": per_axis[k][0],
        "linear_hinf_frequency_hz": per_axis[k][1],
        "linear_hinf_axis": "xyz"[k],
        "linear_hinf_note": (
            f"small-angle linearisation with the plant inertia, sampled at {h} s with the torque "
            f"and disturbance held (ZOH) and a measurement {lat} step(s) old, over the searched "
            "frequency range; the nonlinear loop at larger amplitudes can differ"
        ),
    }


def analyze(
    sc: Scenario,
    labels: list[str],
    *,
    search: GainSearch | None = None,
    roa_samples: int = 100,
    seed: int = 0,
    hji_axes: int = 400,
    altitude_loss_limit: float = DEFAULT_ALTITUDE_LOSS_M,
    progress: bool = True,
) -> dict[str, Any]:
    """Worst-case L2 gain, region of attraction and (``hinf`` only) the HJI region, per label.

    Args:
        sc: the scenario.
        labels: controller labels to analyse (any controller).
        search: L2-gain search settings (default :class:`GainSearch`).
        roa_samples: initial attitudes for the region of attraction.
        seed: seed of the random phases and of the initial attitudes.
        hji_axes: rotation axes sampled on the sphere for the HJI region.
        altitude_loss_limit: free-flight success limit on the altitude loss [m].
        progress: show a progress bar on stderr.

    Returns:
        JSON-ready dict ``{"scenario", "controllers": {label: {...}}, "wall_time_s"}``.
    """
    from quad_ctrl.progress import progress as make_progress

    t0 = time.perf_counter()
    search = search or GainSearch()
    total = len(labels) * (planned_runs(search) + roa_samples)
    out: dict[str, Any] = {"scenario": sc.source, "controllers": {}}
    with make_progress(total, f"analyze {sc.name}", unit="run", enabled=progress) as bar:
        for lab in labels:
            spec = sc.controller(lab)
            params = spec.params
            entry: dict[str, Any] = {"controller": spec.name}
            l2 = l2_gain_search(sc, lab, search, seed=seed, bar=bar)
            gamma = getattr(params, "gamma", None)
            l2["gamma"] = gamma
            if gamma is None:
                l2["below_gamma"] = None
                l2["below_gamma_reason"] = f"controller {spec.name!r} has no gamma"
            elif l2["worst_gain"] is None:
                l2["below_gamma"] = None
                l2["below_gamma_reason"] = l2["worst_gain_reason"]
            else:
                l2["below_gamma"] = bool(l2["worst_gain"] < gamma)
            f_lo, f_hi = l2["search"]["frequency_range_hz"]
            l2.update(_linear_reference(sc, spec.name, params, f_lo, f_hi))
            entry["l2_gain"] = l2
            entry["region_of_attraction"] = region_of_attraction(
                sc, lab, roa_samples, seed, altitude_loss_limit=altitude_loss_limit, bar=bar
            )
            if spec.name == "hinf":
                entry["hji"] = hji_region(
                    params, params.inertia_nominal, plant_inertia(sc), n_axes=hji_axes
                )
            else:
                entry["hji"] = hji_not_applicable(spec.name)
            out["controllers"][lab] = entry
    out["wall_time_s"] = time.perf_counter() - t0
    return out


def _fmt(v: float | None, spec: str) -> str:
    return "n/a" if v is None else format(v, spec)


def summary_line(label: str, e: dict[str, Any]) -> str:
    """One readable line per controller for the terminal."""
    l2 = e["l2_gain"]
    if l2["worst_gain"] is None:
        gain = f"L2 gain n/a ({l2['worst_gain_reason']})"
    else:
        d = ", ".join(f"{x:.2f}" for x in l2["worst_direction"])
        gain = (
            f"L2 gain {l2['worst_gain']:.3f} at {l2['worst_frequency_hz']:.3g} Hz, "
            f"|d| {l2['worst_amplitude']:.3g} N m along ({d})"
        )
        if l2["on_search_bound"]:
            gain += f" [on search bound: {', '.join(l2['search_bounds_hit'])}]"
        if l2["gamma"] is not None:
            gain += f", gamma {l2['gamma']:.3f} (below: {l2['below_gamma']})"
    roa = e["region_of_attraction"]
    text = f"{label:<12} {gain}; RoA success {roa['success_rate']:.3f}"
    h = e["hji"]
    if h["applies"]:
        n, p = h["nominal"], h["plant"]
        ax = "/".join(f"{n['holds_up_to_deg_per_axis'][a]:.1f}" for a in "xyz")
        if n["holds_up_to_deg"] < 1e-6:
            text += f"; HJI fails at every attitude error ({n['failure']})"
        else:
            text += (
                f"; HJI holds to {n['holds_up_to_deg']:.1f} deg (x/y/z {ax}, nominal J), "
                f"{p['holds_up_to_deg']:.1f} deg (plant J)"
            )
    else:
        text += "; HJI: does not apply"
    return text


def figures(out_dir: Path | str, result: dict[str, Any]) -> list[str]:
    """l2_gain.png, roa.png and (if any law is certified) hji.png in ``out_dir``."""
    import quad_ctrl.outputs.figstyle as figstyle

    plt = figstyle.plt
    out = Path(out_dir)
    written = []
    ctrl = result["controllers"]
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for k, (lab, e) in enumerate(ctrl.items()):
        l2 = e["l2_gain"]
        st = figstyle.controller_style(k)
        g = l2["grid"]
        f = np.array(g["frequencies_hz"])
        worst = [max((x for x in row if x is not None), default=np.nan) for row in g["gain"]]
        ax.semilogx(f, worst, label=f"{lab}: grid (worst over axes, amplitudes)", **st)
        ev = [x for x in l2["evaluations"] if x["stage"] != "grid" and x["gain"] is not None]
        if ev:
            ax.semilogx(
                [x["frequency_hz"] for x in ev],
                [x["gain"] for x in ev],
                ls="none",
                marker=".",
                color=st["color"],
                alpha=0.5,
                label=f"{lab}: refinement",
            )
        if l2["worst_gain"] is not None:
            ax.semilogx(
                [l2["worst_frequency_hz"]],
                [l2["worst_gain"]],
                marker="*",
                ms=14,
                ls="none",
                color=st["color"],
                label=f"{lab}: worst {l2['worst_gain']:.3f} at {l2['worst_frequency_hz']:.3g} Hz",
            )
        if l2.get("gamma") is not None:
            ax.axhline(l2["gamma"], color=st["color"], ls=":", lw=0.8)
    ax.set_xlabel("disturbance frequency [Hz]")
    ax.set_ylabel("||z||2 / ||d||2 from rest [-]")
    ax.set_title("Empirical L2 gain, z = [Y; omega; u] (dotted: gamma)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    figstyle.check_units(fig)
    fig.savefig(out / "l2_gain.png", dpi=110)
    plt.close(fig)
    written.append("l2_gain.png")
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for k, (lab, e) in enumerate(ctrl.items()):
        roa = e["region_of_attraction"]
        edges = np.array(roa["angle_bins_rad"])
        centers = np.degrees(0.5 * (edges[:-1] + edges[1:]))
        rate = [np.nan if v is None else v for v in roa["success_by_angle"]]
        st = dict(figstyle.controller_style(k), markevery=1)
        ax.plot(centers, rate, label=f"{lab} (overall {roa['success_rate']:.2f})", **st)
    ax.set_xlabel("initial rotation angle from the reference [deg] (uniform on SO(3))")
    ax.set_ylabel("success rate [-]")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Region of attraction (from rest)")
    fig.tight_layout()
    figstyle.check_units(fig)
    fig.savefig(out / "roa.png", dpi=110)
    plt.close(fig)
    written.append("roa.png")
    certified = [(lab, e["hji"]) for lab, e in ctrl.items() if e["hji"]["applies"]]
    if certified:
        fig, ax = plt.subplots(figsize=(7.5, 4.2))
        width = 0.8 / (2 * len(certified))
        for k, (lab, h) in enumerate(certified):
            for m, which in enumerate(("nominal", "plant")):
                r = h[which]
                vals = [r["holds_up_to_deg_per_axis"][a] for a in "xyz"] + [r["holds_up_to_deg"]]
                pos = np.arange(4) + (2 * k + m - len(certified) + 0.5) * width
                bars = ax.bar(
                    pos,
                    vals,
                    width,
                    label=f"{lab}, {which} J",
                    color=figstyle.controller_style(2 * k + m)["color"],
                )
                ax.bar_label(bars, fmt="%.1f", fontsize=7)
        ax.set_xticks(np.arange(4), ["x axis", "y axis", "z axis", "worst axis (sphere)"])
        ax.set_xlabel("rotation axis [-]")
        ax.set_ylabel("largest attitude error with sup_omega H <= 0 [deg]")
        ax.set_title("HJI inequality (8) of the hinf law, h(x) = [Y; omega], exact in omega")
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(fontsize=8, loc="lower center")
        fig.tight_layout()
        figstyle.check_units(fig)
        fig.savefig(out / "hji.png", dpi=110)
        plt.close(fig)
        written.append("hji.png")
    return written
