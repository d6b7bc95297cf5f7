"""Worst-case L2 gain: the closed-form H-infinity norm of a linear case, the search's parts."""

import json
import math

import numpy as np
import pytest
from conftest import SCENARIOS, scenario_text

from quad_ctrl import load_scenario, parse_scenario
from quad_ctrl.batch import run_many
from quad_ctrl.studies.analysis.directions import m_directions, m_from_gains, top_direction
from quad_ctrl.studies.analysis.l2gain import GainSearch, l2_gain_search
from quad_ctrl.studies.analysis.linear import discrete_axis_gain, hinf_norm
from quad_ctrl.studies.analysis.variants import Probe, gain_scenario, probe_timing, sensor_age

# a lightly damped hinf loop (zeta ~ 0.2-0.3) with a resonance at 4-6 Hz; plant = nominal J
HINF_H = (
    '[controllers.h]\ncontroller = "hinf"\na = 0.1\nb = 2.0\nc = 100.0\n'
    "inertia_nominal = [0.006, 0.003, 0.004]"
)


def _linear(latency: str, law: str = HINF_H) -> str:
    """The linear case's scenario text: sensor ``latency``, controller ``h`` given by ``law``."""
    return scenario_text(
        controllers=law, seed=0,
        sections=f'[plant]\ninertia = [0.006, 0.003, 0.004]\n[sensors]\nlatency = "{latency}"',
    )  # fmt: skip


J = (0.006, 0.003, 0.004)


def _closed_form(latency_steps, f_lo, f_hi):
    """Per axis (peak gain, peak frequency) of the sampled linear loop."""
    return [
        hinf_norm(
            lambda f, j=j: discrete_axis_gain(0.1, 2.0, j, 0.001, latency_steps, f), f_lo, f_hi
        )
        for j in J
    ]


@pytest.mark.slow
def test_worst_gain_matches_the_discrete_closed_form_hinf_norm_to_1_percent():
    sc = parse_scenario(_linear("one_step"), "linear.toml")
    assert sensor_age(sc) == 1
    cfg = GainSearch(f_min_hz=2.0, f_max_hz=10.0, n_freq=6, amp_min=1e-3, amp_max=1e-3, n_amp=1,
                     cycles=40.0, golden_iters=6)  # fmt: skip
    res = l2_gain_search(sc, "h", cfg, seed=1)
    ref = _closed_form(1, 2.0, 10.0)
    norm = max(g for g, _ in ref)
    # every measured ratio is a lower bound of the norm; the search gets within 1 % of it
    assert norm * 0.99 <= res["worst_gain"] <= norm * 1.002
    ax = "xyz".index(res["worst_axis"])
    assert res["worst_frequency_hz"] == pytest.approx(ref[ax][1], rel=0.03)
    assert res["worst_direction"][ax] > 0.99  # decoupled at small angles: one axis
    assert res["on_search_bound"] is False and res["search_bounds_hit"] == []
    assert res["worst_amplitude"] == pytest.approx(1e-3)
    json.dumps(res, allow_nan=False)


@pytest.mark.parametrize(("latency", "steps"), [("none", 0), ("one_step", 1)])
def test_single_tests_match_the_sampled_closed_form_with_its_latency(latency, steps):
    # the closed form distinguishes the sensor latency: 5 % apart at this resonance
    sc = parse_scenario(_linear(latency), "linear.toml")
    probes = [Probe(f, 1e-3, (1, 0, 0), 0.4) for f in (4.125, 40.0)]
    rows = run_many([gain_scenario(sc, p, 16.0) for p in probes], "h")
    expect = discrete_axis_gain(0.1, 2.0, J[0], 0.001, steps, [4.125, 40.0])
    other = discrete_axis_gain(0.1, 2.0, J[0], 0.001, 1 - steps, [4.125])
    got = np.array([r["l2_ratio"] for r in rows])
    np.testing.assert_allclose(got, expect, rtol=0.005)
    assert abs(got[0] - other[0]) > 0.03 * other[0]


def test_gram_matrix_is_rebuilt_from_nine_gains():
    rng = np.random.default_rng(3)
    g = rng.normal(size=(9, 3)) + 1j * rng.normal(size=(9, 3))  # a 9 x 3 frequency response
    m = g.conj().T @ g
    gains = [math.sqrt(float(np.real(v.conj() @ m @ v))) for v in m_directions()]
    np.testing.assert_allclose(m_from_gains(gains), m, atol=1e-12)
    v = top_direction(m)
    _, _, vh = np.linalg.svd(g)
    assert abs(np.vdot(vh[0].conj(), v)) == pytest.approx(1.0, abs=1e-12)  # top right sing. vec.
    assert m_from_gains([*gains[:8], None]) is None


def test_probe_timing_gives_whole_cycles_in_whole_periods():
    for f in (0.05, 0.07, 0.66, 4.11, 59.0, 399.0):
        f2, t = probe_timing(f, 0.002, 20.0, 2.0, 20.0)
        assert round(t / 0.002) * 0.002 == pytest.approx(t)
        assert f2 * t == pytest.approx(round(f2 * t)) and round(f2 * t) >= 1
        assert f2 < 250.0 and 2.0 <= t <= 20.0
    assert probe_timing(0.05, 0.001, 20.0, 2.0, 20.0) == (0.05, 20.0)


def test_gain_scenario_keeps_the_loop_and_drops_noise_and_other_inputs():
    sc = load_scenario(SCENARIOS / "sensor_noise.toml")
    p = Probe(3.0, 0.2, (0.6, 0.8j, 0.0), 0.3)
    g = gain_scenario(sc, p, 2.0)
    s = g.file.sensors
    assert s.gyro_noise_std == 0 and s.attitude_noise_std == 0 and s.accel_noise_std == 0
    assert s.gyro_bias == (0.0, 0.0, 0.0) and s.gyro_bias_std == 0
    assert s.estimator == sc.file.sensors.estimator and s.delay == sc.file.sensors.delay
    assert g.file.vehicle == sc.file.vehicle and g.file.duration == 2.0
    assert g.file.initial.omega_body == (0.0, 0.0, 0.0) and not g.file.faults
    # the two summed entries are the half-sine-windowed sinusoid, exactly
    t = np.arange(2000) * 0.001
    body, world = g.disturbance_tracks(t, np.random.default_rng(0))
    win = np.sin(np.pi * t / 2.0)[:, None]
    psi = 0.3 + np.angle(np.array([0.6, 0.8j, 0.0]))
    expect = 0.2 * np.array([0.6, 0.8, 0.0]) * win * np.sin(2 * np.pi * 3.0 * t[:, None] + psi)
    np.testing.assert_allclose(body, expect, atol=1e-12)
    assert not world.any()
    # mean square over whole cycles: A^2 / 4 (window and carrier each give 1/2)
    assert np.mean(np.sum(body**2, 1)) == pytest.approx(0.2**2 / 4, rel=1e-9)


def test_a_loop_that_never_completes_gives_null_with_a_reason_never_nan():
    # a (Python) law that commands NaN from 0.2 s on: no test completes, and no NaN leaks out
    text = _linear("none", law='[controllers.h]\ncontroller = "test_scripted"\nnan_after = 0.2')
    sc = parse_scenario(text, "nan.toml")
    cfg = GainSearch(f_min_hz=0.5, f_max_hz=20.0, n_freq=3, n_amp=1, t_min=1.0, t_max=1.0)
    res = l2_gain_search(sc, "h", cfg)
    assert res["worst_gain"] is None and "no test run completed" in res["worst_gain_reason"]
    assert "controller_nonfinite" in res["worst_gain_reason"]
    assert res["on_search_bound"] is None and res["failed_runs"] == res["runs"] == 9
    json.dumps(res, allow_nan=False)


def test_rotor_free_flight_gain_is_finite_json():
    # was: "Out of range float values are not JSON compliant: nan" on every rotor scenario
    sc = load_scenario(SCENARIOS / "gust.toml")
    cfg = GainSearch(f_min_hz=0.5, f_max_hz=20.0, n_freq=3, n_amp=2, golden_iters=2,
                     t_min=2.0, t_max=2.0)  # fmt: skip
    res = l2_gain_search(sc, "hinf", cfg)
    assert res["worst_gain"] is not None and 0.1 < res["worst_gain"] < 100.0
    lo, hi = res["search"]["amplitude_range_nm"]
    assert hi == pytest.approx(10 * lo) and 0.01 < hi < 0.5  # half the smallest rotor authority
    assert "rotor torque authority" in res["search"]["amplitude_rule"]
    json.dumps(res, allow_nan=False)


@pytest.mark.slow
def test_full_search_measures_nine_directions_at_every_grid_amplitude():
    sc = parse_scenario(_linear("none"), "linear.toml")
    cfg = GainSearch.exhaustive(f_min_hz=3.0, f_max_hz=6.0, n_freq=2, n_amp=2, golden_iters=2,
                                direction_rounds=1, t_min=2.0, t_max=2.0)  # fmt: skip
    assert cfg.full
    res = l2_gain_search(sc, "h", cfg)
    grid = res["grid"]
    assert len(grid["amplitudes_nm"]) == 2
    assert all(len(d) == 9 for per_f in grid["gain_per_direction"] for d in per_f)
    stages = {e["stage"] for e in res["evaluations"]}
    assert stages == {"grid", "direction", "frequency", "amplitude"}
    # the worst case is at least the best single measurement on the grid
    best_grid = max(x for per_f in grid["gain_per_direction"] for d in per_f for x in d)
    assert res["worst_gain"] >= best_grid
