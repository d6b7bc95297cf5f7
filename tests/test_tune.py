"""Gain design (``quad-ctrl tune``, quad_ctrl.studies.tune): optimum, determinism, constraints."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import finish, scenario_text, wait_until
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from quad_ctrl import (
    ConfigError,
    load_scenario,
)
from quad_ctrl.cli import main
from quad_ctrl.studies.analysis.linear import hinf_norm, linear_axis_gain
from quad_ctrl.studies.tune import load_tune, tune
from quad_ctrl.studies.tune.schema import Objective
from quad_ctrl.studies.tune.score import statistic

ROOT = Path(__file__).resolve().parents[1]


def _write(tmp: Path, name: str, text: str) -> Path:
    p = tmp / name
    p.write_text(text)
    return p


#: the quadrotor's roll inertia on the stand [kg m^2] (checked against the plant below)
J_X = 0.0042
WN = 10.0  # rad/s


def _pd_stand(kd: float) -> str:
    """Ideal torque on the stand, no latency, a 0.05 rad roll start; raw pid gains, no integral."""
    kp = J_X * WN**2
    return scenario_text(
        controllers=f"""
[controllers.pid]
kp = [{kp}, {kp}, {2 * kp}]
ki = [0.0, 0.0, 0.0]
kd = [{kd}, {kd}, {2 * kd}]
""",
        duration=3.0,
        initial="euler_zyx = [0.0, 0.0, 0.05]",
        name="pd_stand",
        sections='[sensors]\nlatency = "none"',
    )


PD_STAND = _pd_stand(2 * 0.5 * WN * J_X)


def _itae_optimal_damping(wn: float, theta0: float, t_end: float) -> float:
    """Independent: argmin over zeta of int t |theta| dt of theta'' + 2 zeta wn theta' + wn^2
    theta = 0, theta(0) = theta0 (scipy, no quad_ctrl)."""
    t = np.linspace(0.0, t_end, 30001)

    def itae(z: float) -> float:
        sol = solve_ivp(
            lambda _t, y: [y[1], -2 * z * wn * y[1] - wn**2 * y[0]],
            (0.0, t_end), [theta0, 0.0], t_eval=t, rtol=1e-10, atol=1e-13,
        )  # fmt: skip
        return float(np.trapezoid(t * np.abs(sol.y[0]), t))

    return float(minimize_scalar(itae, bounds=(0.3, 1.2), method="bounded",
                                 options={"xatol": 1e-5}).x)  # fmt: skip


@pytest.mark.slow
def test_damping_for_minimum_itae_matches_the_linear_optimum(tmp_path):
    """A PD law's damping for minimum ITAE on the linear stand, against the closed loop's ODE.

    The stand with ideal torque, no latency, a 0.05 rad roll start: to first order the roll
    axis is J theta'' = -J wn^2 theta - 2 zeta wn J theta' (pid with integral_ratio = 0). The
    sampled loop (1 ms ZOH, RK4) shifts the optimum by O(wn h) = 1 %: tolerance 0.02 in zeta.
    """
    from quad_ctrl.studies.analysis.report import plant_inertia

    sc = _write(tmp_path, "pd_stand.toml", PD_STAND)
    assert plant_inertia(load_scenario(sc))[0] == pytest.approx(J_X, rel=1e-9)
    kd_lo, kd_hi = 2 * 0.3 * WN * J_X, 2 * 1.2 * WN * J_X
    tf = _write(
        tmp_path,
        "t.toml",
        f"""
name = "itae_damping"
base = "{sc}"
controller = "pid"
seed = 3
[parameters.kd]
low = {kd_lo}
high = {kd_hi}
tie = true
[draws]
n_train = 1
n_test = 1
[objective]
metric = "itae"
[constraints]
min_success = 0.0
[search]
population = 6
generations = 14
sigma = 0.3
""",
    )
    res = tune(tf, tmp_path / "out", progress=False)
    want = _itae_optimal_damping(WN, 0.05, 3.0)
    assert 0.6 < want < 0.8  # the textbook ITAE damping is about 0.7
    assert res.best[0] / (2 * WN * J_X) == pytest.approx(want, abs=0.02)
    assert res.best_train.objective <= res.initial_train.objective


def _small_tune(tmp: Path, extra: str = "", search: str = "") -> Path:
    sc = _write(tmp, "pd_stand.toml", PD_STAND)
    return _write(
        tmp,
        "small.toml",
        f"""
name = "small"
base = "{sc}"
controller = "pid"
seed = 11
[parameters.kp]
low = 0.01
high = 0.3
log = true
tie = true
[parameters.kd]
low = 0.002
high = 0.05
log = true
[draws]
n_train = 3
n_test = 2
[[draws.parameters]]
key = "plant.inertia_scale"
dist = "uniform"
low = 0.8
high = 1.4
[objective]
metric = "iae"
statistic = "cvar"
alpha = 0.5
{extra}
[search]
population = 4
generations = 3
{search}
""",
    )


def _comparable(out: Path) -> dict:
    d = json.loads((out / "tune.json").read_text())
    for k in ("versions", "timing", "tune"):
        d.pop(k)
    d["search"].pop("generations_resumed")
    for g in d["history"]:
        for k in ("wall_s", "batch_s", "outside_batch_share", "vehicle_steps_per_s", "resumed"):
            g.pop(k)
    return d


@pytest.mark.slow
def test_same_file_same_result_and_resume_after_an_interrupt(tmp_path, monkeypatch):
    """Bit for bit: twice from scratch, and interrupted in generation 3 then resumed."""
    from quad_ctrl import signals
    from quad_ctrl.studies.tune import evaluate

    tf = _small_tune(tmp_path)
    a = tune(tf, tmp_path / "a", progress=False)
    b = tune(tf, tmp_path / "b", progress=False)
    assert a.best == b.best
    assert _comparable(tmp_path / "a") == _comparable(tmp_path / "b")
    ha = pq.read_table(tmp_path / "a" / "history.parquet")
    assert ha.equals(pq.read_table(tmp_path / "b" / "history.parquet"))
    assert ha.num_rows == 4 * 3

    real = evaluate.Evaluator.run
    calls = {"n": 0}

    def interrupted(self, params):
        calls["n"] += 1
        if calls["n"] == 3:  # generation 3's batch
            raise signals.Interrupted(2)
        return real(self, params)

    monkeypatch.setattr(evaluate.Evaluator, "run", interrupted)
    with pytest.raises(signals.Interrupted):
        tune(tf, tmp_path / "c", progress=False)
    assert sorted(p.name for p in (tmp_path / "c" / ".chunks").iterdir()) == [
        "gen-00000.parquet", "gen-00001.parquet"
    ]  # fmt: skip
    assert not (tmp_path / "c" / "tune.json").exists()
    monkeypatch.setattr(evaluate.Evaluator, "run", real)
    c = tune(tf, tmp_path / "c", resume=True, progress=False)
    assert c.best == a.best
    assert _comparable(tmp_path / "c") == _comparable(tmp_path / "a")
    assert (
        json.loads((tmp_path / "c" / "tune.json").read_text())["search"]["generations_resumed"] == 2
    )
    # the tuned file flies as is, with the tuned gains
    best = load_scenario(tmp_path / "c" / "best.toml")
    assert best.controller("pid").params.kp == (a.best[0],) * 3
    assert best.controller("pid").params.kd == tuple(a.best[1:4])


@pytest.mark.slow
def test_resume_refuses_another_tune_and_random_search_is_seeded(tmp_path):
    tf = _small_tune(tmp_path, search='method = "random"')
    a = tune(tf, tmp_path / "a", progress=False)
    h = pq.read_table(tmp_path / "a" / "history.parquet").to_pydict()
    assert h["param:kp"][0] == pytest.approx(a.initial[0])  # generation 0 starts at the initial
    tf2 = _small_tune(tmp_path, search='method = "random"\nsigma = 0.5')
    assert main(["tune", str(tf2), "--out", str(tmp_path / "a"), "--resume"]) == 2


@pytest.mark.slow
def test_hinf_constraint_uses_the_closed_form_norm(tmp_path):
    """Every candidate's linear_hinf_norm is the closed-form peak of |z/d| (worst axis)."""
    base = load_scenario(ROOT / "scenarios" / "paper.toml")
    tf = _write(
        tmp_path,
        "p.toml",
        f"""
name = "paper_small"
base = "{ROOT / "scenarios" / "paper.toml"}"
controller = "hinf"
seed = 0
[parameters.a]
low = 0.5
high = 6.0
log = true
[parameters.b]
low = 0.5
high = 6.0
log = true
[draws]
n_train = 2
n_test = 1
[objective]
metric = "iae"
statistic = "max"
[constraints]
min_success = 0.0
max_linear_hinf_norm = "gamma"
[search]
population = 4
generations = 2
""",
    )
    res = tune(tf, tmp_path / "o", progress=False)
    h = pq.read_table(tmp_path / "o" / "history.parquet").to_pydict()
    j = np.asarray(base.file.plant.scale3()) * np.array([0.0042, 0.0042, 0.0084])
    gamma = math.sqrt(2.0)
    for a, b, g, v, valid in zip(h["param:a"], h["param:b"], h["linear_hinf_norm"],
                                 h["violation"], h["gains_valid"], strict=True):  # fmt: skip
        if not valid:  # refused by the law's own gain condition a c > b^2 J_max
            assert g is None and v == pytest.approx(1.0 + 1.0)
            continue
        want = max(
            hinf_norm(lambda f, a=a, b=b, jj=jj: linear_axis_gain(a, b, jj, 2 * np.pi * f),
                      1e-4, 1e3)[0]
            for jj in j
        )  # fmt: skip
        assert g == pytest.approx(want, rel=1e-3)
        assert v == pytest.approx(max(0.0, (g - gamma) / gamma), abs=1e-9)
    assert res.best_train.feasible == (res.best_train.violation == 0.0)


@pytest.mark.slow
def test_a_broken_or_refused_candidate_is_infeasible_not_a_crash(tmp_path):
    """test_gain: k > 5 refused by its Params, c > 0.5 raises in compute: both infeasible."""
    sc = _write(tmp_path, "g.toml", scenario_text(
        controllers="[controllers.g]\ncontroller = \"test_gain\"\nk = 0.2\nc = 0.02",
        duration=0.5, initial="euler_zyx = [0.0, 0.0, 0.05]", extra='name = "g"',
    ))  # fmt: skip
    tf = _write(
        tmp_path,
        "t.toml",
        f"""
name = "broken"
base = "{sc}"
controller = "g"
seed = 5
[parameters.k]
low = 0.05
high = 10.0
log = true
[parameters.c]
low = 0.005
high = 2.0
log = true
[draws]
n_train = 2
n_test = 1
[objective]
metric = "iae"
[search]
method = "random"
population = 16
generations = 2
""",
    )
    res = tune(tf, tmp_path / "o", progress=False)
    h = pq.read_table(tmp_path / "o" / "history.parquet").to_pydict()
    for k, c, feas, valid, share in zip(h["param:k"], h["param:c"], h["feasible"],
                                        h["gains_valid"], h["success_share"], strict=True):  # fmt: skip
        assert valid == (k <= 5.0)
        if k > 5.0 or c > 0.5:
            assert not feas and share == 0.0
    assert any(k > 5.0 for k in h["param:k"]) and any(c > 0.5 for c in h["param:c"])
    assert res.best[0] <= 5.0 and res.best[1] <= 0.5
    runs = pq.read_table(tmp_path / "o" / ".chunks" / "gen-00000.parquet").to_pydict()
    terms = set(runs["termination"])
    assert "controller_error" in terms and "invalid_parameters" in terms


def test_statistics_against_their_definitions():
    rng = np.random.default_rng(0)
    c = list(rng.exponential(size=20))
    mk = lambda **kw: Objective(metric="iae", **kw)  # noqa: E731
    assert statistic(mk(statistic="max"), c) == max(c)
    assert statistic(mk(statistic="mean"), c) == pytest.approx(sum(c) / 20)
    assert statistic(mk(statistic="quantile", q=0.9), c) == pytest.approx(np.quantile(c, 0.9))
    # CVaR at 0.8 of 20 values: the mean of the worst 4 (alpha n whole)
    assert statistic(mk(statistic="cvar", alpha=0.8), c) == pytest.approx(np.mean(sorted(c)[-4:]))


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ("[parameters.kp]\nlow = 2.0\nhigh = 1.0", "parameters.kp.low"),
        ("[parameters.nope]\nlow = 0.1\nhigh = 1.0", "no numeric key 'nope'"),
        (
            "[parameters.kp]\nlow = 0.1\nhigh = 1.0\n[parameters.damping]\nlow = 0.5\nhigh = 1.0",
            "cannot be designed together",
        ),
        ("[parameters.kp]\nlow = 0.1\nhigh = 1.0\n[objective2]\nx = 1", "objective2"),
    ],
)
def test_bad_tune_files_exit_2_naming_the_key(tmp_path, capsys, body, needle):
    sc = _write(tmp_path, "pd_stand.toml", PD_STAND)
    text = f'name = "bad"\nbase = "{sc}"\ncontroller = "pid"\nseed = 0\n{body}\n'
    text += '[draws]\nn_train = 1\nn_test = 1\n[objective]\nmetric = "iae"\n'
    tf = _write(tmp_path, "bad.toml", text)
    assert main(["tune", str(tf), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert needle in err and "bad.toml" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_quantile_without_q_and_hinf_bound_on_a_plugin_are_refused(tmp_path):
    sc = _write(tmp_path, "g.toml", scenario_text(
        controllers="[controllers.g]\ncontroller = \"test_gain\"\nk = 0.2\nc = 0.02",
        extra='name = "g"',
    ))  # fmt: skip
    common = f'name = "x"\nbase = "{sc}"\ncontroller = "g"\nseed = 0\n'
    common += "[parameters.k]\nlow = 0.1\nhigh = 1.0\n[draws]\nn_train = 1\nn_test = 1\n"
    t1 = _write(
        tmp_path, "q.toml", common + '[objective]\nmetric = "iae"\nstatistic = "quantile"\n'
    )
    assert main(["tune", str(t1)]) == 2
    t2 = _write(tmp_path, "h.toml", common + '[objective]\nmetric = "iae"\n[constraints]\n'
                "max_linear_hinf_norm = 2.0\n")  # fmt: skip
    from quad_ctrl.studies.tune.run import prepare

    tune2 = load_tune(t2)
    with pytest.raises(ConfigError, match="has no linearisation"):
        prepare(tune2)


@pytest.mark.slow
def test_on_a_local_dask_cluster_the_result_is_the_same(tmp_path):
    tf = _small_tune(tmp_path, search="chunk = 5")
    assert main(["tune", str(tf), "--out", str(tmp_path / "here")]) == 0
    assert main(["tune", str(tf), "--out", str(tmp_path / "dask"), "--scheduler", "local"]) == 0
    assert _comparable(tmp_path / "dask") == _comparable(tmp_path / "here")
    for g in range(3):
        name = f".chunks/gen-{g:05d}.parquet"
        assert pq.read_table(tmp_path / "dask" / name).equals(
            pq.read_table(tmp_path / "here" / name)
        )


@pytest.mark.slow
def test_sigint_leaves_a_folder_that_resumes_to_the_same_result(tmp_path):
    """A real SIGINT after generation 1's chunk: exit 130, then --resume equals a fresh run."""
    import os
    import signal
    import subprocess
    import sys

    tf = _small_tune(tmp_path, search="")
    text = tf.read_text().replace("generations = 3", "generations = 6")
    tf.write_text(text)
    out = tmp_path / "o"
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "quad_ctrl.cli", "tune", str(tf), "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    try:
        wait_until(
            lambda: proc.poll() is not None or (out / ".chunks" / "gen-00001.parquet").exists(),
            "generation 1's chunk or the tune's end",
        )
        assert proc.poll() is None, finish(proc)[1]
        proc.send_signal(signal.SIGINT)
        _, err = finish(proc)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert not (out / "tune.json").exists()
    assert not [p for p in out.rglob("*") if ".partial" in p.name or p.name == ".quad_ctrl.lock"]
    assert main(["tune", str(tf), "--out", str(out), "--resume"]) == 0
    assert main(["tune", str(tf), "--out", str(tmp_path / "fresh")]) == 0
    assert _comparable(out) == _comparable(tmp_path / "fresh")


def test_criteria_on_a_batch_row_equal_the_criteria_on_the_recorded_run():
    """evaluate_row (what tune judges) against evaluate (what quad-ctrl run prints)."""
    from quad_ctrl.batch import run_many
    from quad_ctrl.sim.runner import run
    from quad_ctrl.studies.acceptance import evaluate, evaluate_row

    sc = load_scenario(ROOT / "scenarios" / "rotor_fault.toml")
    row = run_many([sc], "pid")[0]
    rec = evaluate(sc, run(sc, "pid"))
    got = evaluate_row(sc.file.acceptance, row)
    assert set(got) == set(rec) == {
        "max_att_err", "max_final_error", "max_altitude_error"
    }  # fmt: skip
    for k in rec:
        assert got[k]["pass"] == rec[k]["pass"], k
        assert got[k]["value"] == pytest.approx(rec[k]["value"], rel=1e-9, abs=1e-12), k


@pytest.mark.slow
def test_the_tuned_gains_get_the_full_worst_case_search(tmp_path):
    """With the H-infinity bound, analyze's L2-gain search runs on the tuned gains."""
    tf = _write(
        tmp_path,
        "p.toml",
        f"""
name = "paper_wc"
base = "{ROOT / "scenarios" / "paper.toml"}"
controller = "hinf"
seed = 0
[parameters.a]
low = 1.0
high = 4.0
[draws]
n_train = 1
n_test = 1
[objective]
metric = "iae"
[constraints]
min_success = 0.0
max_linear_hinf_norm = "gamma"
[search]
population = 2
generations = 1
""",
    )
    tune(tf, tmp_path / "o", progress=False)
    wc = json.loads((tmp_path / "o" / "tune.json").read_text())["best_worst_case_l2"]
    assert wc["worst_gain"] > 0 and wc["gamma"] == pytest.approx(math.sqrt(2.0))
    assert "lower bound" in wc["worst_gain_kind"]
    assert wc["search_below_gamma"] == (wc["worst_gain"] < wc["gamma"])


def test_a_tune_on_another_vehicle_flies_and_writes_that_vehicle():
    """tune's ``vehicle`` reaches every run and best.toml (Scenario.raw carries the override)."""
    from quad_ctrl.studies.sweep.draws import scenario_for
    from quad_ctrl.studies.tune.run import best_scenario_raw, prepare

    tr = prepare(load_tune(ROOT / "tunes" / "micro_rotor_fault.toml"))
    assert tr.space.base.vehicle_info.model == "micro"
    keys = tr.space.scenario_keys(tr.space.values(tr.space.initial_unit()))
    run = scenario_for(tr.evaluator.sweep, {**tr.train[0], **keys})
    assert run.vehicle_info.model == "micro"
    assert (
        best_scenario_raw(tr, tuple(tr.space.values(tr.space.initial_unit())))["vehicle"]["model"]
        == "micro"
    )


@pytest.mark.parametrize(("n", "pop"), [(1, 2), (1, 6), (3, 4)])
def test_cmaes_in_the_unit_box_finds_a_quadratic_minimum_and_replays(n, pop):
    """The search alone: a quadratic's minimum inside the box, and a replay asks the same."""
    from quad_ctrl.studies.tune.search import CMAES

    target = np.linspace(0.2, 0.8, n)

    def drive(s, gens):
        asked = []
        for g in range(gens):
            x = s.ask(g)
            asked.append(x.copy())
            s.tell(x, [float(np.sum((v - target) ** 2)) for v in x])
        return asked

    a = CMAES(np.full(n, 0.5), 0.25, pop, 7)
    asked = drive(a, 100)
    assert np.allclose(a.es.mean, target, atol=2e-3)
    assert all(np.all((x >= 0) & (x <= 1)) for x in asked)
    b = CMAES(np.full(n, 0.5), 0.25, pop, 7)
    assert all(np.array_equal(x, y) for x, y in zip(asked, drive(b, 100), strict=True))


@pytest.mark.slow
def test_an_interrupted_rerun_keeps_the_finished_tunes_chunks_for_resume(tmp_path, monkeypatch):
    """A rerun (no --resume) of a finished tune killed in its second generation: the finished
    tune's outputs and its three chunks stay, and --resume replays them (they were deleted at
    the rerun's start, so --resume ran every generation again)."""
    from quad_ctrl import signals
    from quad_ctrl.studies.tune import evaluate

    tf = _small_tune(tmp_path)
    out = tmp_path / "a"
    a = tune(tf, out, progress=False)
    before = {p.name: p.read_bytes() for p in (out / ".chunks").iterdir()}
    assert sorted(before) == [f"gen-0000{g}.parquet" for g in range(3)]
    real = evaluate.Evaluator.run
    calls = {"n": 0}

    def interrupted(self, params):
        calls["n"] += 1
        if calls["n"] == 2:
            raise signals.Interrupted(15)
        return real(self, params)

    monkeypatch.setattr(evaluate.Evaluator, "run", interrupted)
    with pytest.raises(signals.Interrupted):
        tune(tf, out, progress=False)
    after = {p.name: p.read_bytes() for p in (out / ".chunks").iterdir()}
    assert after == before  # generation 0 was rewritten with the same bytes, 1 and 2 kept
    monkeypatch.setattr(evaluate.Evaluator, "run", real)
    c = tune(tf, out, resume=True, progress=False)
    assert c.best == a.best
    # all three generations replayed from the kept chunks, none searched again
    assert json.loads((out / "tune.json").read_text())["search"]["generations_resumed"] == 3


@pytest.mark.slow
def test_resume_with_more_generations_extends_a_finished_tune(tmp_path):
    """generations is not the tune's identity: 3 then --resume with 4 equals 4 from scratch."""
    tf = _small_tune(tmp_path)
    assert main(["tune", str(tf), "--out", str(tmp_path / "a")]) == 0
    tf.write_text(tf.read_text().replace("generations = 3", "generations = 4"))
    assert main(["tune", str(tf), "--out", str(tmp_path / "a"), "--resume"]) == 0
    assert main(["tune", str(tf), "--out", str(tmp_path / "b")]) == 0
    assert _comparable(tmp_path / "a") == _comparable(tmp_path / "b")
    assert (
        json.loads((tmp_path / "a" / "tune.json").read_text())["search"]["generations_resumed"] == 3
    )
    tf.write_text(tf.read_text().replace("population = 4", "population = 5"))
    assert main(["tune", str(tf), "--out", str(tmp_path / "a"), "--resume"]) == 2  # another tune


def test_tune_prints_each_success_share_as_a_count_with_its_interval(tmp_path, capsys):
    from quad_ctrl.stats import success_text

    tf = _small_tune(tmp_path, search="generations = 1")
    tf.write_text(tf.read_text().replace("generations = 3\n", ""))
    assert main(["tune", str(tf), "--out", str(tmp_path / "o")]) == 0
    printed = capsys.readouterr().out
    doc = json.loads((tmp_path / "o" / "tune.json").read_text())
    for name, key in (("initial", "initial"), ("tuned", "best")):
        for part, n in (("train", 3), ("test", 2)):
            share = doc[key][part]["success_share"]
            k = round(share * n)
            assert k == pytest.approx(share * n)  # a share of n draws: a whole count
            assert f"success {name} {part}: {success_text(k, n)}" in printed
