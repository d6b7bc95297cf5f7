"""Robustness analysis of a scenario's H-infinity-family controllers (``quad-ctrl analyze``).

1. **Empirical L2 gain** from zero initial state: ||z||_2 / ||d||_2 with z = [Y; omega; u],
   for sinusoidal disturbances of a stated amplitude on each body axis across a frequency
   grid; the worst case is compared with gamma.
2. **Region of attraction**: success rate (completed, final error inside the settling band)
   over initial attitudes drawn uniformly on SO(3) (zero initial rate, the scenario's
   disturbances), binned by the initial rotation angle.
3. **HJI inequality (8)** with the scenario's gains, c, J (the controller's) and h(x) =
   [Y; omega], evaluated over sampled states (attitude angle, axis, body rate):
   H = V_x f + (1/gamma^2 - 1) |V_x g|^2 / 2 + |h|^2 / 2 <= 0, where V is eq. (9),
   V_x g = (a omega - b Y)^T J^-1 J = (a omega - b Y)^T and
   V_x f = (c Y - b J omega) . Ydot + (a omega - b Y) . (-(omega x J omega)) with
   Ydot = vee(-(S(omega) R^T) - R S(omega)). It cannot hold globally (every 180 deg rotation
   at rest is an equilibrium), so the report gives the attitude range where it holds.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from quad_ctrl.batch import run_many
from quad_ctrl.rotations import quat_to_matrix, vee_y
from quad_ctrl.scenario import Scenario, scenario_from_data

__all__ = ["hji_check", "l2_gain_search", "linear_axis_gain", "region_of_attraction"]

F64 = NDArray[np.float64]


def _variant(
    sc: Scenario,
    *,
    duration: float | None = None,
    euler: tuple[float, ...] | None = None,
    omega_zero: bool = False,
    disturbances: list[dict[str, Any]] | None = None,
) -> Scenario:
    import copy

    raw = copy.deepcopy(sc.raw)
    if duration is not None:
        raw["duration"] = duration
    ini = raw.setdefault("initial", {})
    if euler is not None:
        ini["euler_zyx"] = [float(v) for v in euler]
    if omega_zero:
        ini.pop("euler_rates_zyx", None)
        ini["omega_body"] = [0.0, 0.0, 0.0]
    if disturbances is not None:
        raw["disturbances"] = disturbances
        if not disturbances:
            raw.pop("disturbances")
    return scenario_from_data(raw, sc.source)


def l2_gain_search(
    sc: Scenario, label: str, freqs: F64, amplitude: float, duration: float
) -> dict[str, Any]:
    """Empirical L2 gain from zero state per frequency (worst axis) and the overall worst case."""
    runs, keys = [], []
    for f in freqs:
        for axis in range(3):
            amp = [0.0, 0.0, 0.0]
            amp[axis] = amplitude
            d = [{"type": "sinusoid", "frame": "body", "amplitude": amp, "frequency": float(f)}]
            runs.append(
                _variant(
                    sc, duration=duration, euler=(0.0, 0.0, 0.0), omega_zero=True, disturbances=d
                )
            )
            keys.append((float(f), axis))
    res = run_many(runs, label)
    gains = np.full((len(freqs), 3), np.nan)
    for (f, axis), r in zip(keys, res, strict=True):
        if r["termination"] == "completed" and r["l2_ratio"] is not None:
            gains[list(freqs).index(f), axis] = r["l2_ratio"]
    worst = np.nanmax(gains, axis=1)
    k = int(np.nanargmax(worst))
    return {
        "amplitude": amplitude,
        "duration": duration,
        "frequencies_hz": [float(f) for f in freqs],
        "gain_per_axis": gains.tolist(),
        "gain": worst.tolist(),
        "worst_gain": float(worst[k]),
        "worst_frequency_hz": float(freqs[k]),
        "worst_axis": "xyz"[int(np.nanargmax(gains[k]))],
    }


def linear_axis_gain(a: float, b: float, j: float, omega: F64) -> F64:
    """|z/d|(j omega) of one axis of the linearised closed loop (small angles, Y = -2 theta).

    J theta'' = -2 b theta - a theta' + d;  z = [Y; omega; u] = [-2, s, -(2 b + a s)] theta.
    """
    s = 1j * omega
    return np.sqrt(4.0 + omega**2 + np.abs(2 * b + a * s) ** 2) / np.abs(j * s**2 + a * s + 2 * b)


def region_of_attraction(sc: Scenario, label: str, samples: int, seed: int) -> dict[str, Any]:
    """Success rate over initial attitudes uniform on SO(3) (zero initial rate)."""
    rots = Rotation.random(samples, random_state=np.random.default_rng(seed))
    eul = rots.as_euler("ZYX")
    angles = rots.magnitude()
    runs = [_variant(sc, euler=tuple(e), omega_zero=True) for e in eul]
    res = run_many(runs, label)
    band = sc.file.metrics.settling_band
    ok = np.array(
        [
            r["termination"] == "completed"
            and r["final_error"] is not None
            and r["final_error"] <= band
            for r in res
        ]
    )
    edges = np.linspace(0, np.pi, 10)
    rate = []
    for lo, hi in itertools.pairwise(edges):
        m = (angles >= lo) & (angles < hi)
        rate.append(float(ok[m].mean()) if m.any() else None)
    return {
        "samples": samples,
        "success_rate": float(ok.mean()),
        "angle_bins_rad": edges.tolist(),
        "success_by_angle": rate,
        "initial_angle_rad": angles.tolist(),
        "success": ok.tolist(),
    }


def hji_value(params: Any, j: F64, quat: F64, omega: F64) -> F64:
    """H of inequality (8) at states (quat (N, 4), omega (N, 3)) for the H-infinity family."""
    a, b, c, gamma = params.a, params.b, params.c_effective, params.gamma
    r = quat_to_matrix(quat)
    y = vee_y(r)
    w = omega
    sw = np.zeros((len(w), 3, 3))
    sw[:, 0, 1], sw[:, 0, 2], sw[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    sw[:, 1, 0], sw[:, 2, 0], sw[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    ydot = vee_y(r @ sw)  # Y is linear in R and Rdot = R S(omega)
    jw = w * j
    vxg = a * w - b * y
    vxf = np.sum((c * y - b * jw) * ydot, axis=1) + np.sum(vxg * (-np.cross(w, jw)), axis=1)
    h2 = np.sum(y * y, axis=1) + np.sum(w * w, axis=1)
    return vxf + 0.5 * (1.0 / gamma**2 - 1.0) * np.sum(vxg * vxg, axis=1) + 0.5 * h2


def hji_check(params: Any, j: F64, samples: int, seed: int, omega_max: float) -> dict[str, Any]:
    """Where inequality (8) holds over sampled states.

    Reports the fraction per attitude-angle bin and the largest angle up to which every sample
    satisfies it.
    """
    rng = np.random.default_rng(seed)
    angles = rng.uniform(0, np.pi, samples)
    axes = rng.normal(size=(samples, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    quat = np.column_stack([np.cos(angles / 2), np.sin(angles / 2)[:, None] * axes])
    w_dir = rng.normal(size=(samples, 3))
    w_dir /= np.linalg.norm(w_dir, axis=1, keepdims=True)
    omega = w_dir * rng.uniform(0, omega_max, samples)[:, None]
    hv = hji_value(params, j, quat, omega)
    holds = hv <= 1e-12
    order = np.argsort(angles)
    bad = np.nonzero(~holds[order])[0]
    limit = float(angles[order][bad[0]]) if bad.size else float(np.pi)
    edges = np.linspace(0, np.pi, 13)
    frac = []
    for lo, hi in itertools.pairwise(edges):
        m = (angles >= lo) & (angles < hi)
        frac.append(float(holds[m].mean()) if m.any() else None)
    return {
        "c": float(params.c_effective),
        "samples": samples,
        "omega_max": omega_max,
        "holds_up_to_rad": limit,
        "holds_up_to_deg": float(np.degrees(limit)),
        "angle_bins_rad": edges.tolist(),
        "fraction_holding": frac,
        "fraction_holding_all": float(holds.mean()),
    }


def analyze(sc: Scenario, labels: list[str], *, amplitude: float, freqs: F64, duration: float,
            roa_samples: int, hji_samples: int, seed: int) -> dict[str, Any]:  # fmt: skip
    """Everything ``quad-ctrl analyze`` reports, per controller."""
    out: dict[str, Any] = {"scenario": sc.source, "controllers": {}}
    for lab in labels:
        spec = sc.controller(lab)
        params = spec.params
        gamma = getattr(params, "gamma", None)
        entry: dict[str, Any] = {"controller": spec.name}
        l2 = l2_gain_search(sc, lab, freqs, amplitude, duration)
        l2["gamma"] = gamma
        l2["below_gamma"] = None if gamma is None else bool(l2["worst_gain"] < gamma)
        entry["l2_gain"] = l2
        entry["region_of_attraction"] = region_of_attraction(sc, lab, roa_samples, seed)
        if hasattr(params, "c_effective"):
            j = np.asarray(params.inertia_nominal)
            entry["hji"] = hji_check(params, j, hji_samples, seed, omega_max=2.0)
        out["controllers"][lab] = entry
    return out


def figures(out_dir: Any, result: dict[str, Any]) -> list[str]:
    """l2_gain.png, roa.png, hji.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    fig, ax = plt.subplots(figsize=(7, 4))
    for lab, e in result["controllers"].items():
        l2 = e["l2_gain"]
        ax.semilogx(
            l2["frequencies_hz"],
            l2["gain"],
            marker="o",
            label=f"{lab} (worst {l2['worst_gain']:.2f})",
        )
        if l2["gamma"] is not None:
            ax.axhline(l2["gamma"], color="grey", ls="--", lw=0.8)
    ax.set_xlabel("disturbance frequency [Hz]")
    ax.set_ylabel("||z||2 / ||d||2 [-]")
    amp = next(iter(result["controllers"].values()))["l2_gain"]["amplitude"]
    ax.set_title(f"Empirical L2 gain from zero state (dashed: gamma), |d| = {amp} N m")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out_dir / "l2_gain.png", dpi=100)
    plt.close(fig)
    written.append("l2_gain.png")
    fig, ax = plt.subplots(figsize=(7, 4))
    for lab, e in result["controllers"].items():
        roa = e["region_of_attraction"]
        edges = np.array(roa["angle_bins_rad"])
        centers = np.degrees(0.5 * (edges[:-1] + edges[1:]))
        ax.plot(
            centers,
            [np.nan if v is None else v for v in roa["success_by_angle"]],
            marker="o",
            label=lab,
        )
    ax.set_xlabel("initial rotation angle [deg] (uniform on SO(3))")
    ax.set_ylabel("success rate [-]")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title("Region of attraction")
    fig.tight_layout()
    fig.savefig(out_dir / "roa.png", dpi=100)
    plt.close(fig)
    written.append("roa.png")
    fig, ax = plt.subplots(figsize=(7, 4))
    for lab, e in result["controllers"].items():
        if "hji" not in e:
            continue
        h = e["hji"]
        edges = np.array(h["angle_bins_rad"])
        centers = np.degrees(0.5 * (edges[:-1] + edges[1:]))
        ax.plot(centers, [np.nan if v is None else v for v in h["fraction_holding"]], marker="o",
                label=f"{lab} (holds to {h['holds_up_to_deg']:.0f} deg)")  # fmt: skip
    ax.set_xlabel("attitude error [deg]")
    ax.set_ylabel("fraction of sampled states with H <= 0")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title("HJI inequality (8), h(x) = [Y; omega]")
    fig.tight_layout()
    fig.savefig(out_dir / "hji.png", dpi=100)
    plt.close(fig)
    written.append("hji.png")
    return written
