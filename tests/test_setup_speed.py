"""A sweep's set-up is flat in the number of runs: what is solved, read and compiled, counted.

No wall-clock: each test counts the calls of the expensive step (scipy's CARE, the tuning, the
vehicle files, the model reads) and checks that the cached answers equal fresh ones.
"""

from __future__ import annotations

import copy
import dataclasses
import os
import warnings

import numpy as np
import pytest
import scipy.linalg
from conftest import ROOT

from quad_ctrl.controllers import gain_checks, tuning
from quad_ctrl.scenario import loading, scenario_from_data
from quad_ctrl.sim import configure
from quad_ctrl.studies.setup_speed import set_up_batches, setup_seconds
from quad_ctrl.studies.sweep.draws import draw, run_labels, run_scenarios, scenario_for
from quad_ctrl.studies.sweep.schema import load_sweep
from quad_ctrl.vehicle import inspection
from quad_ctrl.vehicle import resolve as vresolve

GUST_MC = ROOT / "sweeps" / "gust_mc.toml"
PAPER_MC = ROOT / "sweeps" / "paper_mc.toml"


def _clear_caches() -> None:
    gain_checks._CARE.clear()
    tuning._GAINS.clear()
    loading._PARAMS.clear()


def _sweep(path, runs, **update):
    sw = load_sweep(path)
    return dataclasses.replace(sw, file=sw.file.model_copy(update={"runs": runs, **update}))


@pytest.fixture
def care_calls(monkeypatch):
    """scipy's CARE solves, one entry each (caches emptied first; clear both to restart)."""
    calls = []
    real = scipy.linalg.solve_continuous_are

    def counted(*a, **k):
        calls.append(1)
        return real(*a, **k)

    _clear_caches()
    monkeypatch.setattr(scipy.linalg, "solve_continuous_are", counted)
    return calls


def test_a_sweep_of_composite_solves_no_riccati_equation(care_calls):
    sw = _sweep(GUST_MC, 16, controllers=("composite",))
    _clear_caches()  # loading the base solved its lqr entry's problem: forgotten
    care_calls.clear()
    assert run_labels(sw) == {"composite"}
    scs, _, invalid = run_scenarios(sw, list(range(16)), draw(sw))
    assert len(scs) == 16 and not invalid
    assert all([c.label for c in sc.controllers] == ["composite"] for sc in scs)
    set_up_batches([(sc, "composite") for sc in scs])
    assert len(care_calls) == 0  # gust.toml's lqr entry is neither tuned nor validated


def test_each_distinct_lqr_problem_is_solved_once_per_sweep(care_calls):
    # 16 runs of gust_mc (inertia, rotor lag and gust drawn): lqr's tuned gains follow the
    # vehicle's nominal inertia, not the drawn plant, so all runs share one Riccati problem
    # (before: 3 solves per run at load, one more per run when its controller was built)
    sw = _sweep(GUST_MC, 16, controllers=("lqr",))
    _clear_caches()  # loading the base solved the problem once: forgotten
    care_calls.clear()
    scs, _, invalid = run_scenarios(sw, list(range(16)), draw(sw))
    assert not invalid
    set_up_batches([(sc, "lqr") for sc in scs])
    assert len(care_calls) == 1


def test_each_distinct_tuning_problem_is_resolved_once(monkeypatch):
    _clear_caches()
    calls = []
    real = tuning._resolve_gains
    monkeypatch.setattr(tuning, "_resolve_gains", lambda *a: calls.append(a[0]) or real(*a))
    sw = _sweep(GUST_MC, 24)
    run_scenarios(sw, list(range(24)), draw(sw))
    assert sorted(calls) == sorted(c.label for c in sw.base.controllers)  # once per label


def test_cached_scenarios_equal_scenarios_made_from_nothing():
    for path in (GUST_MC, PAPER_MC):
        sw = _sweep(path, 6)
        before = copy.deepcopy(sw.base.raw)
        params = draw(sw)
        cached = [scenario_for(sw, p) for p in params]
        assert sw.base.raw == before  # the base's data is shared, never changed
        for sc in cached:
            _clear_caches()
            fresh = scenario_from_data(copy.deepcopy(sc.raw), sc.source)
            assert fresh.to_json() == sc.to_json()
            for a, b in zip(fresh.controllers, sc.controllers, strict=True):
                assert a.params == b.params and a.tuning == b.tuning


def test_the_care_cache_returns_the_fresh_solution_bit_for_bit_and_a_copy():
    _clear_caches()
    args = ((0.0042, 0.0042, 0.0084), (1.0, 1.0, 1.0), (0.0124, 0.0124, 0.0124), (5.7, 5.7, 1.4))
    first = gain_checks.care_gain(*args)
    fresh = gain_checks._solve_care(np.asarray([x for a in args for x in a], dtype=float))
    assert first.tobytes() == fresh.tobytes()
    first[:] = 0.0  # the caller's copy
    assert gain_checks.care_gain(*args).tobytes() == fresh.tobytes()
    # what is kept solves the problem: J theta'' = u has the attitude gain sqrt(q_att / r)
    k = gain_checks.care_gain(*args)
    assert np.allclose(np.diag(k[:, :3]), 1.0 / np.sqrt(np.asarray(args[3])), rtol=1e-9)


def test_a_solve_that_warned_is_solved_again_each_time(monkeypatch):
    _clear_caches()
    calls = []

    def noisy(vals):
        calls.append(1)
        warnings.warn("ill-conditioned", RuntimeWarning, stacklevel=1)
        return np.ones((3, 6))

    monkeypatch.setattr(gain_checks, "_solve_care", noisy)
    args = ((1.0, 1.0, 1.0), (1.0, 1.0, 1.0), (1.0, 1.0, 1.0), (2.0, 2.0, 2.0))
    for _ in range(2):
        with pytest.warns(RuntimeWarning, match="ill-conditioned"):
            gain_checks.care_gain(*args)
    assert len(calls) == 4  # each call: probed, then solved again as the caller sees it
    assert not gain_checks._CARE


def test_a_chunk_reads_the_vehicle_files_once(monkeypatch):
    calls = []
    real = inspection.resolve_vehicle
    monkeypatch.setattr(inspection, "resolve_vehicle", lambda *a: calls.append(a) or real(*a))
    sw = _sweep(PAPER_MC, 10)
    calls.clear()  # loading the sweep read it too
    run_scenarios(sw, list(range(10)), draw(sw))
    assert len(calls) == 1
    run_scenarios(sw, list(range(3)), draw(sw))  # another chunk: read again
    assert len(calls) == 2


def test_a_batch_on_one_base_reads_its_model_once(monkeypatch):
    sw = _sweep(GUST_MC, 12, controllers=("pid",))
    scs = run_scenarios(sw, list(range(12)), draw(sw))[0]
    counts = []
    for n in (3, 12):
        calls = []
        real = configure.QuadModel.from_model

        def counted(m, calls=calls, real=real):
            calls.append(1)
            return real(m)

        monkeypatch.setattr(configure.QuadModel, "from_model", staticmethod(counted))
        (g,) = set_up_batches([(sc, "pid") for sc in scs[:n]])
        monkeypatch.undo()
        assert g.B == n
        counts.append(len(calls))
    # one shared base model: read a fixed number of times (the group's own view, then the
    # vehicles' configuration), whatever the batch size (before: twice more per vehicle)
    assert counts[0] == counts[1] <= 2


def test_a_hashed_vehicle_file_is_hashed_again_when_it_changes(tmp_path, monkeypatch):
    src = (ROOT / "models" / "quadrotor" / "quadrotor.xml").read_text()
    p = tmp_path / "v.xml"
    p.write_text(src)
    reads = []
    from quad_ctrl.vehicle import mjcf_files

    real = mjcf_files.read_mjcf
    monkeypatch.setattr(mjcf_files, "read_mjcf", lambda *a, **k: reads.append(1) or real(*a, **k))
    # a file written just now is never reused (a same-size rewrite in the same clock tick
    # would keep its mtime and ctime): every call reads it
    h1 = vresolve.model_sha256(p)
    p.write_text(src.replace("quad", "qaud", 1))  # same size, other text
    h2 = vresolve.model_sha256(p)
    assert h1 != h2 and len(reads) == 2
    # an old enough file is reused while its stat signature holds, read again once it changes
    monkeypatch.setattr(vresolve, "_RACY_NS", -(10**18))
    vresolve.model_sha256(p)
    vresolve.model_sha256(p)
    assert len(reads) == 3
    p.write_text(src + " ")
    h3 = vresolve.model_sha256(p)
    assert len(reads) == 4 and h3 not in (h1, h2)
    os.utime(p, ns=(1, 1))  # mtime changed (content not): the signature differs, read again
    assert vresolve.model_sha256(p) == h3 and len(reads) == 5


def test_a_label_a_parameter_names_is_kept():
    sw = _sweep(GUST_MC, 2, controllers=("composite",))
    extra = sw.file.parameters[0].model_copy(update={"key": "controllers.lqr.bandwidth"})
    sw = dataclasses.replace(
        sw, file=sw.file.model_copy(update={"parameters": (*sw.file.parameters, extra)})
    )
    assert run_labels(sw) == {"composite", "lqr"}


def test_setup_seconds_covers_every_run_of_the_first_controller():
    res = setup_seconds(PAPER_MC, 6)
    assert res["controller"] == "hinf" and res["runs"] == 6 and res["invalid"] == 0
    assert res["wall"] > 0 and res["cpu"] >= 0
