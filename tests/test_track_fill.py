"""A batch's track fill spans whole windows: fewer fills, the same numbers."""

from __future__ import annotations

import copy

import numpy as np
from conftest import SCENARIOS

from quad_ctrl import load_scenario
from quad_ctrl.scenario import scenario_from_data
from quad_ctrl.sim import group, loop
from quad_ctrl.sim import layout as LY
from quad_ctrl.sim.configure import fill_steps


def test_a_fill_is_whole_windows_within_the_slot_step_budget():
    # 4,096 gust runs of 0.5 s in two shards: 8-step windows, 256-step fills (2^20 slot-steps)
    assert LY.FILL_SLOT_STEPS == 2**20
    assert fill_steps(8, 4096, 501) == 256
    # a 256-run chunk (128-step windows): as many windows as the 501 steps need, 4
    assert fill_steps(128, 256, 501) == 512
    assert fill_steps(128, 256, 5001) == LY.WINDOW_STEPS  # at most WINDOW_STEPS
    assert fill_steps(LY.WINDOW_STEPS_SINGLE, 1, 5001) == LY.WINDOW_STEPS_SINGLE  # one window
    assert fill_steps(64, 2**14, 501) == 64  # the budget below one window: one window
    for window in (2, 8, 16, 128, 2048):
        for slots in (1, 3, 256, 4096, 2**15):
            for n in (1, 7, 501, 5001):
                f = fill_steps(window, slots, n)
                assert f % window == 0 and f >= window
                assert f <= max(window, LY.WINDOW_STEPS)
                assert slots * f <= max(slots * window, LY.FILL_SLOT_STEPS)
                assert f - window < n  # never a window more than the run needs


def _gusts(n: int) -> list:
    """gust.toml for 0.3 s with the gust from 0.05 s, one speed per run (n distinct tracks)."""
    sc = load_scenario(SCENARIOS / "gust.toml")
    out = []
    for j in range(n):
        raw = copy.deepcopy(sc.raw)
        raw["duration"] = 0.3
        raw["disturbances"][0].update(t_start=0.05, duration=0.2, speed=3.0 + 0.5 * j)
        out.append(scenario_from_data(raw, sc.source))
    return out


def test_a_fill_of_many_windows_steps_the_same_numbers_as_one_fill_per_window(monkeypatch):
    # 8 vehicles in two shards of 4 with 64 vehicle-steps a shard's window: 16-step windows;
    # the default budget fills the 301 steps at once, a budget of 1 once per window
    monkeypatch.setattr(LY, "WINDOW_VEHICLE_STEPS", 64)
    fills: list[tuple[int, int]] = []
    real = group.fill_window

    def counting(g, i0, i_end, **kw):
        fills.append((i0, i_end))
        return real(g, i0, i_end, **kw)

    monkeypatch.setattr(group, "fill_window", counting)
    runs = [(sc, "composite") for sc in _gusts(8)]
    spanned = loop.run_loop(runs, record=True, nthread=2)
    assert fills == [(0, 301)]
    fills.clear()
    monkeypatch.setattr(LY, "FILL_SLOT_STEPS", 1)
    per_window = loop.run_loop(runs, record=True, nthread=2)
    assert fills == [(i, min(i + 16, 301)) for i in range(0, 301, 16)]
    single = loop.run_loop(runs[::3], record=True, batch=False)  # one 16,384-step window
    for a, b in zip(spanned, per_window, strict=True):
        assert a.termination == b.termination == "completed"
        np.testing.assert_array_equal(a.log, b.log)  # bit-identical, not merely close
    for a, s in zip(spanned[::3], single, strict=True):
        np.testing.assert_array_equal(a.log, s.log)
    # the gusts acted, each with its own speed: every run's disturbance torque is its own
    peaks = [float(np.abs(o.log[:, LY.LG_D : LY.LG_D + 3]).max()) for o in spanned]
    assert min(peaks) > 0.0 and len(set(peaks)) == len(runs)
