"""Figure rules (quad_ctrl.outputs.fig*), checked on the matplotlib objects of the produced figures."""

import dataclasses
import re

import matplotlib.figure
import matplotlib.pyplot as plt
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from conftest import PAPER

from quad_ctrl import load_scenario, run_scenario
from quad_ctrl.cli import main
from quad_ctrl.outputs import figkeys, figrange, figstyle
from quad_ctrl.outputs.plots import FIGURES, _figure, load_run_dir, series_from_result
from quad_ctrl.studies.sweep.chunks import _schema
from quad_ctrl.studies.sweep.plotting import figures
from quad_ctrl.studies.sweep.schema import METRICS, load_sweep

UNIT = re.compile(r"\[[^\[\]]+\]")


def _series(t, tau, att_err=None, band=0.02):
    n = len(t)
    e = np.abs(tau[:, :1]) if att_err is None else att_err
    return {
        "t": t,
        "rpy": np.zeros((n, 3)),
        "att_err": e,
        "omega": tau.copy(),
        "tau": tau,
        "d": -tau,
        "dhat": None,
        "f": None,
        "settling_band": np.array([band]),
    }


@pytest.fixture(scope="module")
def paper_series():
    sc = load_scenario(PAPER)
    sc = dataclasses.replace(sc, file=sc.file.model_copy(update={"duration": 2.0}))
    res = run_scenario(sc)
    return sc, res, {k: series_from_result(v) for k, v in res.items()}


def _line_key(ln):
    return (str(ln.get_linestyle()), ln.get_linewidth(), ln.get_marker())


def test_coinciding_controllers_differ_in_style_and_the_legend_says_they_are_equal():
    t = np.linspace(0.0, 5.0, 2001)
    a = np.column_stack([np.exp(-t), np.sin(t), 0.1 * t])
    c = a.copy()
    c[:, 0] += 0.2  # clearly different on the x panel only
    series = {"one": _series(t, a), "two": _series(t, a.copy()), "three": _series(t, c)}
    fig = _figure("control.png", series, None)
    for ax in fig.axes:
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        keys = [_line_key(lines[k]) for k in ("one", "two", "three")]
        assert len(set(keys)) == 3  # dash pattern, width and marker all differ
        assert len({lines[k].get_color() for k in lines}) == 3
        # the first is widest (underneath): a coinciding curve on top leaves it visible
        assert lines["one"].get_linewidth() > lines["two"].get_linewidth()
        assert lines["one"].get_zorder() < lines["two"].get_zorder()
    texts = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes]
    assert any("one = two" in s for s in texts[0])  # equal within 1e-3 of the axis range
    assert not any("three" in s and "=" in s for s in texts[0])  # 0.2 apart: not equal
    assert any("one = two = three" in s for s in texts[1])  # the pairs form one group
    plt.close(fig)


def test_equal_groups_join_pairs_transitively_and_notes_are_capped():
    from quad_ctrl.outputs.figstyle import MAX_EQUAL_NOTES, equal_groups

    assert equal_groups(list("abcde"), [("a", "c"), ("c", "e")]) == [["a", "c", "e"]]
    assert equal_groups(list("abcd"), [("a", "b"), ("c", "d")]) == [["a", "b"], ["c", "d"]]
    assert equal_groups(list("ab"), []) == []
    t = np.linspace(0.0, 1.0, 11)
    flat = np.zeros((11, 3))
    # ten pairs of equal curves: at most MAX_EQUAL_NOTES notes and a count of the rest
    series = {}
    for k in range(10):
        y = flat + k
        series[f"a{k}"], series[f"b{k}"] = _series(t, y), _series(t, y.copy())
    fig = _figure("control.png", series, None)
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    notes = [s for s in texts if " = " in s]
    assert len(notes) == MAX_EQUAL_NOTES
    assert any("more groups of equal curves" in s for s in texts)
    # named once: the panels below carry the notes but not the curves' entries again
    below = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert "a0" not in below and any(" = " in s for s in below)
    plt.close(fig)


def test_equal_curves_tolerance_is_a_thousandth_of_the_axis_range():
    x = np.linspace(0.0, 1.0, 101)
    y = np.sin(x)
    assert figstyle.equal_curves({"a": (x, y), "b": (x, y + 0.9e-3)}, 1.0) == [("a", "b")]
    assert figstyle.equal_curves({"a": (x, y), "b": (x, y + 1.1e-3)}, 1.0) == []
    x2 = np.linspace(0.0, 1.0, 37)  # another grid: compared by interpolation
    assert figstyle.equal_curves({"a": (x, y), "b": (x2, np.sin(x2))}, 1.0) == [("a", "b")]


def test_y_range_follows_the_bulk_and_the_transient_is_in_an_inset():
    t = np.linspace(0.0, 10.0, 10001)
    tau = np.column_stack([-np.exp(-t)] * 3)
    tau[t < 0.02, 0] = -25.0  # a short initial spike, 0.2 % of the samples
    series = {"a": _series(t, tau), "b": _series(t, tau * 1.01)}
    fig = _figure("control.png", series, None)
    ax = fig.axes[0]
    ys = np.concatenate([ln.get_ydata() for ln in ax.get_lines()])
    p1, p99 = np.percentile(ys, [1, 99])
    lo, hi = ax.get_ylim()
    span = p99 - p1
    assert lo <= p1 and hi >= p99  # the bulk is in view
    reach = (figrange.REACH + 2 * figrange.MARGIN) * span
    assert lo >= p1 - reach and hi <= p99 + reach  # and sets the range: the spike does not
    assert ys.min() < lo  # the spike is beyond the main range...
    (inset,) = ax.child_axes  # ...and drawn at full range in the inset
    assert figrange.is_inset(inset)
    ilo, ihi = inset.get_ylim()
    assert ilo <= ys.min() and ihi >= ys.max()
    assert inset.get_xlim()[1] < 1.0  # the initial window, not the whole run
    assert "full range" in inset.get_title() and "[" not in inset.get_title()
    # a panel without outliers: no inset, and the whole curve is in view
    ax_y = fig.axes[1]
    assert ax_y.child_axes == []
    y1 = np.concatenate([ln.get_ydata() for ln in ax_y.get_lines()])
    assert ax_y.get_ylim()[0] <= y1.min() and ax_y.get_ylim()[1] >= y1.max()
    plt.close(fig)


def test_settling_band_is_drawn_on_the_attitude_error_panel(paper_series):
    _, res, series = paper_series
    band = res["hinf"].metrics.settling_band
    fig = _figure("attitude.png", series, None)
    err_ax = fig.axes[-1]
    bands = [ln for ln in err_ax.get_lines() if ln.get_label().startswith("settling band")]
    assert len(bands) == 1
    np.testing.assert_array_equal(bands[0].get_ydata(), [band, band])
    lo, hi = err_ax.get_ylim()
    assert lo < band < hi
    e = err_ax.get_lines()[0].get_ydata()
    np.testing.assert_array_equal(e, res["hinf"].att_err)  # the error to the reference
    assert not any(ln.get_label().startswith("settling") for ax in fig.axes[:-1]
                   for ln in ax.get_lines())  # fmt: skip
    plt.close(fig)


def test_band_from_a_run_folder_and_every_axis_has_a_unit(tmp_path):
    short = tmp_path / "s.toml"
    text = PAPER.read_text().replace("duration = 10.0", "duration = 0.3")
    short.write_text(text.replace("settling_band = 0.02", "settling_band = 0.05"))
    assert main(["run", str(short), "--out", str(tmp_path / "run")]) == 0
    series, _ = load_run_dir(tmp_path / "run")
    for name in FIGURES:
        fig = _figure(name, series, None)
        if fig is None:
            continue
        for ax in fig.axes:
            assert UNIT.search(ax.get_ylabel()), (name, ax.get_ylabel())
        assert UNIT.search(fig.axes[-1].get_xlabel())
        if name == "attitude.png":
            band = [ln for ln in fig.axes[-1].get_lines() if "settling band" in ln.get_label()]
            np.testing.assert_array_equal(band[0].get_ydata(), [0.05, 0.05])
        plt.close(fig)
    fig, ax = plt.subplots()
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("success rate")
    with pytest.raises(ValueError, match="success rate"):
        figstyle.check_units(fig)
    plt.close(fig)


SWEEP = """
name = "figs"
base = "{base}"
seed = 1
runs = 40
[[parameters]]
key = "disturbances[0].rate"
dist = "loguniform"
low = 0.3
high = 3.0
[[parameters]]
key = "plant.inertia_scale"
dist = "uniform"
low = 1.0
high = 1.8
[[parameters]]
key = "initial.omega_body[1]"
dist = "normal"
mean = 0.0
std = 1.0
"""


def _fake_runs(path, keys, n=40):
    """A runs.parquet as the sweep writes it: two controllers on different metric ranges."""
    rng = np.random.default_rng(0)
    rows = []
    for lab, scale in (("hinf", 1.0), ("composite", 3.0)):
        for i in range(n):
            row = {"run": i, "controller": lab}
            row |= {f"param:{k}": float(rng.uniform(0.3, 3.0)) for k in keys}
            row |= {m: float(scale * rng.lognormal()) for m in METRICS}
            if lab == "composite" and i == 0:
                row["iae"] = None  # a failed run: no value
            row |= {"termination": "completed", "termination_time": None, "message": "",
                    "success": bool(i % 3)}  # fmt: skip
            rows.append(row)
    pq.write_table(pa.Table.from_pylist(rows, schema=_schema(keys)), path)


@pytest.mark.slow
def test_sweep_figures_share_bins_have_units_and_readable_names(tmp_path, monkeypatch):
    p = tmp_path / "s.toml"
    p.write_text(SWEEP.format(base=PAPER))
    sweep = load_sweep(p)
    keys = ["disturbances[0].rate", "initial.omega_body[1]", "plant.inertia_scale"]
    _fake_runs(tmp_path / "runs.parquet", keys)
    saved = {}
    orig = matplotlib.figure.Figure.savefig

    def capture(self, fname, *a, **kw):
        saved[str(fname).rsplit("/", 1)[-1]] = self
        return orig(self, fname, *a, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", capture)
    names = figures(tmp_path, sweep)
    assert sorted(names) == sorted([
        "figures/success_vs_disturbance0_rate.png",
        "figures/success_vs_initial_omega_body1.png",
        "figures/success_vs_plant_inertia_scale.png",
        "figures/metrics.png",
    ])  # fmt: skip
    for n in names:
        assert re.fullmatch(r"figures/(success_vs_[a-z0-9]+(_[a-z0-9]+)*|metrics)\.png", n)
        assert (tmp_path / n).stat().st_size > 5_000
    units = {
        "success_vs_disturbance0_rate.png": "[1/s]",
        "success_vs_initial_omega_body1.png": "[rad/s]",
        "success_vs_plant_inertia_scale.png": "[-]",
    }
    for name, unit in units.items():
        ax = saved[name].axes[0]
        assert unit in ax.get_xlabel() and ax.get_ylabel() == "success rate [-]"
        keys_ = {_line_key(ln) for ln in ax.get_lines() if ln.get_marker() != "_"}  # no caps
        assert len(keys_) == 2  # the two controllers' lines differ in style
    fig = saved["metrics.png"]
    for ax in fig.axes:
        steps = [p for p in ax.patches if hasattr(p, "get_data")]
        assert len(steps) == 2
        e0, e1 = steps[0].get_data().edges, steps[1].get_data().edges
        np.testing.assert_array_equal(e0, e1)  # the same bins for both controllers
        assert UNIT.search(ax.get_xlabel()) and ax.get_ylabel() == "runs [-]"
        # every finite value is counted (the tails in the end bins, and the legend says so)
        counts = sum(s.get_data().values.sum() for s in steps)
        assert counts == 80 - (1 if ax.get_xlabel().startswith("iae") else 0)
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any("1 without a value" in s for s in legend)
    assert any("counted in the last bin" in s for s in legend)
    for f in saved.values():
        plt.close(f)


def test_slug_keeps_the_entry_index():
    assert figkeys.slug("disturbances[0].rate") == "disturbance0_rate"
    assert figkeys.slug("plant.inertia_scale[2]") == "plant_inertia_scale2"
    assert figkeys.slug("faults[1].t") == "fault1_t"


@pytest.mark.slow
def test_success_curves_carry_clopper_pearson_intervals_and_a_note_when_they_coincide(
    tmp_path, monkeypatch
):
    from quad_ctrl.stats import clopper_pearson
    from quad_ctrl.studies.sweep.plotting import N_BINS

    p = tmp_path / "s.toml"
    p.write_text(SWEEP.format(base=PAPER))
    sweep = load_sweep(p)
    keys = ["disturbances[0].rate", "initial.omega_body[1]", "plant.inertia_scale"]
    rng = np.random.default_rng(3)
    rows = []
    n = 60
    xs = rng.uniform(0.3, 3.0, n)
    ok = rng.uniform(size=n) < 0.3 + 0.2 * xs  # success more likely at larger x
    for lab in ("hinf", "composite", "pid"):  # composite copies hinf: coinciding curves
        for i in range(n):
            row = {"run": i, "controller": lab} | {f"param:{k}": float(xs[i]) for k in keys}
            row |= {m: 1.0 + i for m in METRICS}
            win = bool(ok[i]) if lab != "pid" else bool(i % 2)
            row |= {"termination": "completed", "termination_time": None, "message": "",
                    "success": win}  # fmt: skip
            rows.append(row)
    pq.write_table(pa.Table.from_pylist(rows, schema=_schema(keys)), tmp_path / "runs.parquet")
    saved = {}
    orig = matplotlib.figure.Figure.savefig

    def capture(self, fname, *a, **kw):
        saved[str(fname).rsplit("/", 1)[-1]] = self
        return orig(self, fname, *a, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", capture)
    figures(tmp_path, sweep)
    fig = saved["success_vs_plant_inertia_scale.png"]
    ax = fig.axes[0]
    bars = [c for c in ax.containers if hasattr(c, "has_yerr") and c.has_yerr]
    assert len(bars) == 3
    # independent binning: N_BINS bins of equal run count, each run in exactly one bin
    edges = np.quantile(xs, np.linspace(0, 1, N_BINS + 1))
    j = np.clip(np.searchsorted(edges, xs, side="right") - 1, 0, N_BINS - 1)
    segs = bars[0].lines[2][0].get_segments()  # hinf: one vertical bar per bin
    assert len(segs) == N_BINS
    for b in (0, N_BINS // 2, N_BINS - 1):
        k, m = int(ok[j == b].sum()), int((j == b).sum())
        lo, hi = clopper_pearson(k, m)
        (x0, y0), (x1, y1) = segs[b]
        assert x0 == x1 and edges[b] <= x0 <= edges[b + 1]
        np.testing.assert_allclose([y0, y1], [lo, hi], rtol=0, atol=1e-12)
        rate = bars[0].lines[0].get_ydata()[b]
        assert rate == k / m and lo <= rate <= hi
    assert sum(int((j == b).sum()) for b in range(N_BINS)) == n  # no run counted twice
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert all("95 % Clopper-Pearson" in s for s in legend)
    notes = [t.get_text() for t in fig.texts]
    assert any("hinf and composite" in s and "identical" in s for s in notes)
    assert not any("pid" in s for s in notes)
    # legends outside the data: beside the success axes, below each histogram
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    r = FigureCanvasAgg(fig).get_renderer()  # the figure was closed after saving
    fig.draw(r)
    assert ax.get_legend().get_window_extent(r).x0 >= ax.get_window_extent(r).x1
    mfig = saved["metrics.png"]
    r = FigureCanvasAgg(mfig).get_renderer()
    mfig.draw(r)
    for hax in mfig.axes:
        assert hax.get_legend().get_window_extent(r).y1 <= hax.get_window_extent(r).y0
    for f in saved.values():
        plt.close(f)
