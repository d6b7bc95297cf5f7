"""Robustness analysis end to end: ``quad-ctrl analyze`` on the paper, any controller, free flight."""

import json

import numpy as np
import pytest
from conftest import PAPER, SCENARIOS

from quad_ctrl import load_scenario, parse_scenario
from quad_ctrl.analysis import linear_axis_gain, region_of_attraction
from quad_ctrl.cli import main

QUICK = ["--nfreq", "3", "--fmin", "1", "--fmax", "50", "--cycles", "2", "--namp", "2",
         "--roa-samples", "6", "--hji-axes", "20"]  # fmt: skip


def test_analyze_command_on_the_paper(tmp_path, capsys):
    short = tmp_path / "p.toml"
    short.write_text(PAPER.read_text().replace("duration = 10.0", "duration = 3.0"))
    out = tmp_path / "an"
    assert main(["analyze", str(short), "--out", str(out), *QUICK]) == 0
    res = json.loads((out / "analysis.json").read_text())
    for lab in ("hinf", "composite"):
        l2 = res["controllers"][lab]["l2_gain"]
        assert l2["gamma"] == pytest.approx(np.sqrt(2))
        assert l2["below_gamma"] == (l2["worst_gain"] < np.sqrt(2))
        for key in ("worst_gain", "worst_frequency_hz", "worst_axis", "worst_direction",
                    "worst_amplitude", "on_search_bound"):  # fmt: skip
            assert l2[key] is not None, key
        assert abs(np.linalg.norm(l2["worst_direction"]) - 1.0) < 1e-9
        assert l2["search"]["frequency_range_hz"] == [1.0, 50.0]
        assert l2["search"]["amplitude_range_nm"] == pytest.approx([0.05, 0.5])
        assert 1.0 <= l2["worst_gain"] < 1.3  # DC gain sqrt(1 + 1/b^2) = 1.118 and above
        roa = res["controllers"][lab]["region_of_attraction"]
        assert 0 <= roa["success_rate"] <= 1 and roa["samples"] == 6
    hinf = res["controllers"]["hinf"]["hji"]
    assert hinf["applies"] and 60 < hinf["holds_up_to_deg"] < 64
    assert set(hinf["holds_up_to_deg_per_axis"]) == {"x", "y", "z"}
    assert hinf["plant"]["inertia"] == pytest.approx([0.0042 * 1.4, 0.0042 * 1.4, 0.0084 * 1.4])
    comp = res["controllers"]["composite"]["hji"]
    assert comp["applies"] is False and comp["holds_up_to_deg"] is None
    assert "does not apply" in comp["holds_up_to_deg_reason"]
    assert {p.name for p in out.glob("*.png")} == {"l2_gain.png", "roa.png", "hji.png"}
    text = capsys.readouterr().out
    assert "HJI holds to" in text and "HJI: does not apply" in text and "default search" in text
    assert main(["analyze", str(short), "--controller", "nope", "--out", str(tmp_path / "x")]) == 2
    assert main(["analyze", str(short), "--fmax", "600", "--out", str(tmp_path / "y")]) == 2
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_analyze_any_controller_in_free_flight(tmp_path, capsys):
    short = tmp_path / "g.toml"
    short.write_text(
        (SCENARIOS / "gust.toml").read_text().replace("duration = 5.0", "duration = 2.0")
    )
    out = tmp_path / "an"
    assert main(["analyze", str(short), "--controller", "lqr", "--out", str(out), *QUICK]) == 0
    e = json.loads((out / "analysis.json").read_text())["controllers"]["lqr"]
    assert e["l2_gain"]["worst_gain"] is not None and e["l2_gain"]["gamma"] is None
    assert e["l2_gain"]["below_gamma"] is None and "no gamma" in e["l2_gain"]["below_gamma_reason"]
    assert e["hji"]["applies"] is False
    assert "altitude loss" in e["region_of_attraction"]["criterion"]
    assert {p.name for p in out.glob("*.png")} == {"l2_gain.png", "roa.png"}


def test_free_flight_roa_counts_altitude_loss():
    sc = load_scenario(SCENARIOS / "gust.toml")
    raw = dict(sc.raw, duration=2.0)
    from quad_ctrl.scenario import scenario_from_data

    sc = scenario_from_data(raw, "gust.toml")
    strict = region_of_attraction(sc, "hinf", 8, 0, altitude_loss_limit=1e-3)
    loose = region_of_attraction(sc, "hinf", 8, 0, altitude_loss_limit=50.0)
    losses = np.array(loose["altitude_loss_m"], dtype=float)
    assert np.all(losses >= 0) and losses.max() > 1e-3  # recovering from a large tilt costs height
    # the same runs: a sample that fails the strict limit lost more than 1 mm
    for s, lo, loss in zip(strict["success"], loose["success"], losses, strict=True):
        assert s == (lo and loss <= 1e-3)
    assert strict["success_rate"] <= loose["success_rate"]


def test_stand_roa_succeeds_from_every_attitude_below_90_deg():
    # the hinf law on the stand: a geometric PD law, almost global (all but 180 deg rotations)
    text = PAPER.read_text().replace("duration = 10.0", "duration = 6.0")
    res = region_of_attraction(parse_scenario(text, "p.toml"), "hinf", 40, 1)
    ang = np.degrees(res["initial_angle_rad"])
    ok = np.array(res["success"])
    assert ok[ang < 90].all() and res["all_succeed_below_deg"] >= 90.0
    assert res["success_rate"] == pytest.approx(ok.mean())
    assert sum(res["terminations"].values()) == 40


def test_continuous_closed_form_is_the_small_step_limit_of_the_sampled_one():
    from quad_ctrl.analysis import discrete_axis_gain

    f = np.array([0.1, 1.0, 5.0, 20.0])  # far below 0.1 x a 100 kHz rate
    cont = linear_axis_gain(2.1708, 2.0, 0.0056, 2 * np.pi * f)
    np.testing.assert_allclose(discrete_axis_gain(2.1708, 2.0, 0.0056, 1e-5, 0, f), cont, rtol=1e-3)
    # the DC gain of z = [Y; omega; u] is sqrt(1 + 1/b^2)
    assert linear_axis_gain(2.1708, 2.0, 0.0056, np.array([1e-6]))[0] == pytest.approx(
        np.sqrt(1 + 1 / 4), rel=1e-6
    )
