"""The loop steps MuJoCo without its timer callback, bit-identically, and restores it after."""

from __future__ import annotations

import contextlib

import numpy as np
from conftest import SCENARIOS

from quad_ctrl import load_scenario
from quad_ctrl.sim import loop
from quad_ctrl.sim.loop import run_loop
from quad_ctrl.sim.untimed import timer_callback, untimed


def test_the_timer_callback_is_off_inside_and_restored_after_even_when_nested() -> None:
    before = timer_callback()
    assert before is not None  # import mujoco installs one (the reason for the module)
    with untimed():
        assert timer_callback() is None
        with untimed():
            assert timer_callback() is None
        assert timer_callback() is None  # the outer block still runs untimed
    assert timer_callback() == before


def test_a_run_without_the_timer_is_bit_identical_to_one_with_it(monkeypatch) -> None:
    # gust: rotors, lag, delay, noise, the estimator, drag, free flight; single and batched
    sc = load_scenario(SCENARIOS / "gust.toml")
    runs = [(sc, "composite"), (sc, "pid")]
    untimed_single = run_loop(runs, record=True, batch=False)
    untimed_batch = run_loop(runs, record=True)
    monkeypatch.setattr(loop, "untimed", contextlib.nullcontext)
    timed_single = run_loop(runs, record=True, batch=False)
    timed_batch = run_loop(runs, record=True)
    for a, b in zip(untimed_single + untimed_batch, timed_single + timed_batch, strict=True):
        assert a.termination == b.termination == "completed"
        assert a.log is not None and b.log is not None
        np.testing.assert_array_equal(a.log, b.log)
        assert a.metrics == b.metrics
    assert timer_callback() is not None


def test_blas_runs_one_thread_inside_and_the_pools_are_scanned_once_per_module_set(
    monkeypatch,
) -> None:
    """The BLAS limit holds inside and is lifted after; the library scan is not repeated."""
    import sys
    import types

    import threadpoolctl

    from quad_ctrl.sim import untimed as U

    scans = []
    real = threadpoolctl.ThreadpoolController

    def counting() -> object:
        scans.append(1)
        return real()

    monkeypatch.setattr(threadpoolctl, "ThreadpoolController", counting)
    monkeypatch.setattr(U, "_POOLS", None)
    before = [p["num_threads"] for p in real().info()]
    for _ in range(3):
        with U.untimed():
            inside = real().info()
            assert inside and all(p["num_threads"] == 1 for p in inside)
    assert [p["num_threads"] for p in real().info()] == before
    assert len(scans) == 1
    monkeypatch.setitem(sys.modules, "quad_ctrl_test_new_module", types.ModuleType("m"))
    with U.untimed():
        pass
    assert len(scans) == 2  # a module came: its pools could have come with it
