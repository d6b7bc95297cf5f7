"""A sweep's figures: success rate against each swept parameter, metric distributions."""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
from numpy.typing import NDArray

from quad_ctrl import signals
from quad_ctrl.studies.sweep.schema import Sweep

__all__ = ["SuccessBin", "figures", "stage_figures", "success_bins"]

#: number of bins of equal run count of a success_vs_* figure
N_BINS = 10
#: confidence level of the per-bin interval of a success_vs_* figure
LEVEL = 0.95


@dataclass(frozen=True)
class SuccessBin:
    """One bin of a success_vs_* curve: its edges, runs, successes and 95 % interval.

    Attributes:
        low, high: the bin's edges [unit of the swept key] (a run at an inner edge belongs
            to the bin above it; the last bin includes its upper edge).
        n: runs in the bin; k: successful runs among them.
        rate: k / n [-]; ci: the Clopper-Pearson interval of the success probability at
            :data:`LEVEL` (:func:`quad_ctrl.stats.clopper_pearson`) [-].
    """

    low: float
    high: float
    n: int
    k: int
    rate: float
    ci: tuple[float, float]


def success_bins(
    x: NDArray[np.float64], success: NDArray[np.float64], edges: NDArray[np.float64]
) -> list[SuccessBin]:
    """The non-empty bins of one controller's runs (x: the swept value; success 0 or 1).

    Each run falls in exactly one bin: ``edges[j] <= x < edges[j + 1]``, the last bin closed;
    runs without a finite value are left out.
    """
    from quad_ctrl.stats import clopper_pearson

    ok = np.isfinite(x)
    idx = np.searchsorted(edges[1:-1], x[ok], side="right")
    out = []
    for j in range(len(edges) - 1):
        m = idx == j
        n = int(m.sum())
        if n == 0:
            continue
        k = int(np.round(success[ok][m].sum()))
        out.append(SuccessBin(float(edges[j]), float(edges[j + 1]), n, k, k / n,
                              clopper_pearson(k, n, LEVEL)))  # fmt: skip
    return out


def _success_figure(
    x: NDArray[np.float64],
    ctrl: NDArray[Any],
    success: NDArray[np.float64],
    labels: list[str],
    key: str,
    sweep: Sweep,
) -> Any:
    """success_vs_<key>: the rate per bin of equal run count, with its 95 % interval per bin.

    Markers sit at the bins' centres, dodged sideways per controller by a few % of the bin
    width so intervals of different controllers do not hide each other; controllers whose
    rates are identical in every bin are named in a note under the axes.
    """
    import matplotlib.pyplot as plt

    from quad_ctrl.outputs import figstyle
    from quad_ctrl.outputs.figkeys import key_unit

    fig, ax = plt.subplots(figsize=(9.5, 4.4), layout="constrained")
    fin = x[np.isfinite(x)]
    edges = np.quantile(fin, np.linspace(0, 1, N_BINS + 1)) if fin.size else np.array([0.0, 1.0])
    per_lab: dict[str, list[SuccessBin]] = {}
    for k, lab in enumerate(labels):
        sel = ctrl == lab
        bins = success_bins(x[sel], success[sel], edges)
        per_lab[lab] = bins
        dodge = (k - 0.5 * (len(labels) - 1)) * 0.04
        centers = np.array([0.5 * b.low + 0.5 * b.high + dodge * (b.high - b.low) for b in bins])
        rates = np.array([b.rate for b in bins])
        lo = np.array([b.rate - b.ci[0] for b in bins])
        hi = np.array([b.ci[1] - b.rate for b in bins])
        style = figstyle.controller_style(k)
        ax.errorbar(centers, rates, yerr=np.vstack([lo, hi]) if bins else None, capsize=3,
                    elinewidth=1.0, label=f"{lab} (bars: {100 * LEVEL:g} % Clopper-Pearson)",
                    **style)  # fmt: skip
    unit = key_unit(key, sweep.base) or "unit not documented"
    ax.set_xlabel(f"{key} [{unit}] ({N_BINS} bins of equal run count; markers at bin centres)")
    ax.set_ylabel("success rate [-]")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    same = [
        (a, b)
        for i, a in enumerate(labels)
        for b in labels[i + 1 :]
        if per_lab[a]
        and [(s.low, s.rate) for s in per_lab[a]] == [(s.low, s.rate) for s in per_lab[b]]
    ]
    if same:
        note = "; ".join(f"{a} and {b}" for a, b in same)
        text = f"coinciding curves: {note}: identical success rates in every bin (drawn on top)"
        fig.text(0.01, 0.005, text, fontsize=8, ha="left", va="bottom")
        fig.get_layout_engine().set(rect=(0, 0.05, 1, 0.95))
    ax.set_title(f"{sweep.file.name}: success against {key}")
    figstyle.check_units(fig)
    return fig


def stage_figures(sweep: Sweep, out: Any) -> list[str]:
    """Draw :func:`figures` into a staging folder and stage them as ``figures/*.png``.

    The figures are renamed into place by the caller's commit, so an interrupt never leaves a
    half-written figure under its final name. Needs runs.parquet staged (:func:`collect`).
    """
    tmpdir = out.stage_dir()
    src = out.stage("runs.parquet")
    try:
        os.link(src, tmpdir / "runs.parquet")
    except OSError:
        shutil.copyfile(src, tmpdir / "runs.parquet")
    names = figures(tmpdir, sweep)
    return out.adopt_dir(tmpdir, names)


def figures(out_dir: Path, sweep: Sweep) -> list[str]:
    """Success rate against each swept parameter, metric distributions per controller.

    Follows :mod:`quad_ctrl.outputs.figstyle`: one line style per controller, units on every
    axis (read from the scenario schema), readable names (``success_vs_disturbance0_rate.png``),
    a 95 % Clopper-Pearson interval per bin of the success curves (:func:`success_bins`), a
    note when two controllers' curves coincide, legends outside the data, and histograms on
    bins shared by all controllers (values beyond the pooled 1st-99th percentiles are counted
    in the end bins, and the legend says how many).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    from quad_ctrl.outputs import figstyle
    from quad_ctrl.outputs.figkeys import slug

    t = pq.read_table(out_dir / "runs.parquet").to_pydict()
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    labels = list(dict.fromkeys(t["controller"]))
    ctrl = np.array(t["controller"])
    success = np.array(t["success"], dtype=float)
    written = []
    for col in [c for c in t if c.startswith("param:")]:
        signals.raise_if_requested()  # per figure
        x = np.array([np.nan if v is None else v for v in t[col]], dtype=float)
        key = col[6:]
        fig = _success_figure(x, ctrl, success, labels, key, sweep)
        name = f"success_vs_{slug(key)}.png"
        fig.savefig(fig_dir / name, dpi=100)
        plt.close(fig)
        written.append(f"figures/{name}")
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), layout="constrained")
    for ax, m, unit in zip(
        axes, ["iae", "peak_error", "final_error"], ["rad s", "rad", "rad"], strict=True
    ):
        per_lab = {
            lab: np.array(
                [np.nan if v is None else v for v, c in zip(t[m], t["controller"], strict=True)
                 if c == lab],
                dtype=float,
            )
            for lab in labels
        }  # fmt: skip
        bins, _, _ = figstyle.shared_bin_edges([v[np.isfinite(v)] for v in per_lab.values()])
        for k, (lab, v) in enumerate(per_lab.items()):
            ok = v[np.isfinite(v)]
            below, above = int((ok < bins[0]).sum()), int((ok > bins[-1]).sum())
            counts, _ = np.histogram(np.clip(ok, bins[0], bins[-1]), bins=bins)
            style = figstyle.controller_style(k)
            notes = [f"{n} {side} counted in the {end} bin"
                     for n, side, end in ((below, f"< {bins[0]:.3g}", "first"),
                                          (above, f"> {bins[-1]:.3g}", "last")) if n]  # fmt: skip
            if v.size - ok.size:
                notes.append(f"{v.size - ok.size} without a value")
            ax.stairs(counts, bins, label=f"{lab}" + (f" ({'; '.join(notes)})" if notes else ""),
                      color=style["color"], linestyle=style["linestyle"],
                      linewidth=style["linewidth"], zorder=style["zorder"])  # fmt: skip
        ax.set_xlabel(f"{m} [{unit}]")
        ax.set_ylabel("runs [-]")
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # counts: whole-number ticks
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2))  # below the axes
    fig.suptitle(f"{sweep.file.name}: metric distributions (bins shared by the controllers)")
    figstyle.check_units(fig)
    fig.savefig(fig_dir / "metrics.png", dpi=100)
    plt.close(fig)
    written.append("figures/metrics.png")
    return written
