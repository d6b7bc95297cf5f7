"""Run figures per scenario kind: which files are written, and the data their panels hold.

Checked on the matplotlib objects (Line2D data, axis limits), against the run's CSV or an
independent computation, never on pixels.
"""

import csv
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from conftest import PAPER, SCENARIOS

from quad_ctrl.cli import main
from quad_ctrl.outputs import figrange, figrun
from quad_ctrl.outputs.plots import FIGURES, _figure, load_run_dir

FREE = ["attitude.png", "control.png", "rates.png", "rotors.png", "position.png", "path.png"]


def circle_text(duration: float = 3.0) -> str:
    """The shipped figure-eight scenario flying a 0.8 m circle centred on the start."""
    src = (SCENARIOS / "figure_eight.toml").read_text()
    src = src.replace('type = "figure_eight"', 'type = "circle"')
    src = src.replace("radius = 1.0 ", "radius = 0.8 ")
    return src.replace("duration = 20.0", f"duration = {duration}")


def _csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) if r[k] else np.nan for r in rows]) for k in rows[0]}


@pytest.fixture(scope="module")
def circle_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("circle")
    p = d / "circle.toml"
    p.write_text(circle_text())
    out = d / "run"
    rc = main(["run", str(p), "--out", str(out), "--controller", "hinf", "--plots",
               str(out / "figures")])  # fmt: skip
    assert rc == 0
    return out


def _lines(ax):
    return {ln.get_label(): ln for ln in ax.get_lines()}


@pytest.mark.slow
def test_free_flight_writes_position_and_path_and_no_disturbance_figure(circle_run, capsys):
    figs = sorted(p.name for p in (circle_run / "figures").glob("*.png"))
    assert figs == sorted(FREE)  # no disturbance and no observer: no disturbance.png
    # the plot command from the folder (facts from summary.json) writes the same set
    assert main(["plot", str(circle_run), "--out", str(circle_run / "again")]) == 0
    assert sorted(p.name for p in (circle_run / "again").glob("*.png")) == sorted(FREE)
    assert "position.png, path.png" in capsys.readouterr().out


@pytest.mark.slow
def test_position_panels_hold_the_csv_positions_references_and_error(circle_run):
    series, summary = load_run_dir(circle_run)
    facts = figrun.facts_from_summary(summary)
    assert facts == figrun.RunFacts(True, True, False, False, True)
    col = _csv(circle_run / "hinf.csv")
    fig = _figure("position.png", series, None, facts=facts)
    for ax, axis in zip(fig.axes[:3], "xyz", strict=True):
        lines = _lines(ax)
        np.testing.assert_array_equal(lines["hinf"].get_ydata(), col[f"pos_{axis}"])
        np.testing.assert_array_equal(
            lines["reference pos_ref"].get_ydata(), col[f"pos_ref_{axis}"]
        )
        np.testing.assert_array_equal(lines["hinf"].get_xdata(), col["t"])
        lo, hi = ax.get_ylim()  # the reference is in view
        assert lo <= col[f"pos_ref_{axis}"].min() and hi >= col[f"pos_ref_{axis}"].max()
    err = _lines(fig.axes[3])["hinf |p - p_ref|"].get_ydata()
    p = np.column_stack([col[f"pos_{a}"] for a in "xyz"])
    pr = np.column_stack([col[f"pos_ref_{a}"] for a in "xyz"])
    np.testing.assert_allclose(err, np.sqrt(((p - pr) ** 2).sum(axis=1)), rtol=1e-12, atol=0)
    assert fig.axes[3].get_ylabel() == "tracking error [m]"
    # the circle starts at center + (r, 0, 0) and so does the vehicle (initial.position default)
    np.testing.assert_allclose(pr[0], [0.8, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(p[0], [0.8, 0.0, 1.0], atol=1e-12)
    assert err.max() < 0.25  # the shipped acceptance bound on the peak
    plt.close(fig)


def test_path_figure_is_the_xy_path_on_equal_axes(circle_run):
    series, summary = load_run_dir(circle_run)
    col = _csv(circle_run / "hinf.csv")
    fig = _figure("path.png", series, None, facts=figrun.facts_from_summary(summary))
    (ax,) = fig.axes
    lines = _lines(ax)
    np.testing.assert_array_equal(lines["hinf (CoM)"].get_xdata(), col["pos_x"])
    np.testing.assert_array_equal(lines["hinf (CoM)"].get_ydata(), col["pos_y"])
    ref = lines["reference path (pos_ref)"]
    np.testing.assert_array_equal(ref.get_xdata(), col["pos_ref_x"])
    r = np.hypot(ref.get_xdata() - 0.0, ref.get_ydata() - 0.0)
    np.testing.assert_allclose(r, 0.8, atol=1e-12)  # a circle of 0.8 m about the centre
    assert ax.get_aspect() == 1.0  # equal axes
    assert "[m]" in ax.get_xlabel() and "[m]" in ax.get_ylabel()
    plt.close(fig)


def test_noisy_attitude_error_has_a_moving_rms_with_its_window_in_the_legend(circle_run):
    series, summary = load_run_dir(circle_run)
    fig = _figure("attitude.png", series, None, facts=figrun.facts_from_summary(summary))
    lines = _lines(fig.axes[3])
    raw = lines["hinf raw"]
    rms = lines["hinf moving RMS (0.1 s centred window)"]
    t, e = raw.get_xdata(), raw.get_ydata()
    assert raw.get_alpha() < 0.5 and raw.get_linewidth() < rms.get_linewidth()  # faint
    for k in (0, 1, len(t) // 2, len(t) - 1):  # brute force: the samples within +-0.05 s
        sel = np.abs(t - t[k]) <= 0.05 + 1e-12
        np.testing.assert_allclose(rms.get_ydata()[k], np.sqrt(np.mean(e[sel] ** 2)), rtol=1e-12)
    assert rms.get_ydata().std() < e.std()  # smoother than the raw trace
    plt.close(fig)


@pytest.mark.slow
def test_stand_run_has_no_position_figures_and_keeps_its_disturbance_figure(tmp_path):
    short = tmp_path / "s.toml"
    short.write_text(PAPER.read_text().replace("duration = 10.0", "duration = 0.3"))
    assert main(["run", str(short), "--out", str(tmp_path / "run"), "--plots",
                 str(tmp_path / "run" / "figures")]) == 0  # fmt: skip
    figs = sorted(p.name for p in (tmp_path / "run" / "figures").glob("*.png"))
    assert figs == sorted(["attitude.png", "control.png", "rates.png", "disturbance.png"])


def _series(n=2001, dhat=False, pos=True):
    t = np.linspace(0.0, 4.0, n)
    z = np.zeros((n, 3))
    p = np.column_stack([0.1 * t, 0.05 * t, 1.0 + 0.02 * np.sin(t)])
    return {
        "t": t,
        "rpy": z,
        "att_err": np.abs(np.sin(t))[:, None] * 0.01,
        "omega": z,
        "tau": z,
        "d": z,
        "dhat": z.copy() if dhat else None,
        "f": None,
        "pos": p if pos else None,
        "pos_ref": np.tile([0.0, 0.0, 1.0], (n, 1)) if pos else None,
    }


def test_disturbance_figure_only_with_a_disturbance_or_an_observer():
    calm = figrun.RunFacts(free_flight=True, altitude_hold=True, disturbed=False)
    assert _figure("disturbance.png", {"a": _series()}, None, facts=calm) is None
    fig = _figure("disturbance.png", {"a": _series(dhat=True)}, None, facts=calm)
    assert fig is not None  # an observer's estimate is shown
    plt.close(fig)
    windy = figrun.RunFacts(free_flight=True, altitude_hold=True, disturbed=True)
    fig = _figure("disturbance.png", {"a": _series()}, None, facts=windy)
    assert fig is not None
    plt.close(fig)
    stand = figrun.RunFacts(free_flight=False)
    assert _figure("position.png", {"a": _series()}, None, facts=stand) is None
    assert _figure("path.png", {"a": _series()}, None, facts=stand) is None


def test_altitude_hold_error_is_the_height_error_and_xy_are_marked_not_flown():
    s = _series()
    facts = figrun.RunFacts(free_flight=True, altitude_hold=True, disturbed=False)
    fig = _figure("position.png", {"a": s}, None, facts=facts)
    assert "start (x, y not flown)" in _lines(fig.axes[0])
    assert "z_ref (altitude hold)" in _lines(fig.axes[2])
    err = _lines(fig.axes[3])["a |z - z_ref|"].get_ydata()
    np.testing.assert_allclose(err, np.abs(s["pos"][:, 2] - 1.0), rtol=1e-12, atol=0)
    plt.close(fig)
    fig = _figure("path.png", {"a": s}, None, facts=facts)
    labels = list(_lines(fig.axes[0]))
    assert "reference path (pos_ref)" not in labels and "reference start" in labels
    plt.close(fig)


def test_an_inset_covers_samples_not_an_empty_span():
    """One outlier at t = 0 (the tau_y of control.png): the inset still shows data."""
    s = _series()
    s["tau"] = np.column_stack([np.zeros(len(s["t"]))] * 3) + 0.001 * np.sin(s["t"])[:, None]
    s["tau"][0, 1] = 0.5  # a lone first sample far outside the bulk
    fig = _figure("control.png", {"a": s}, None, facts=figrun.RunFacts(free_flight=False))
    (inset,) = fig.axes[1].child_axes
    x0, x1 = inset.get_xlim()
    t = s["t"]
    inside = np.count_nonzero((t >= x0) & (t <= x1))
    assert inside >= figrange.INSET_MIN_SAMPLES + 1
    assert x1 - x0 >= figrange.INSET_MIN_SAMPLES * (t[1] - t[0]) * (1 - 1e-9)
    assert all(len(ln.get_xdata()) >= figrange.INSET_MIN_SAMPLES for ln in inset.get_lines())
    assert "first 0.04 s" in inset.get_title()  # 20 samples of 2 ms, not 2.5e-10 s
    plt.close(fig)


def test_every_figure_name_is_claimed_by_run():
    assert set(FREE) | {"disturbance.png"} == set(FIGURES)
