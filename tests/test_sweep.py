"""Batched runs equal sequential ones; sweeps are deterministic, resumable and validated."""

import dataclasses
import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import PAPER

from quad_ctrl import ConfigError, load_scenario
from quad_ctrl.batch import run_many
from quad_ctrl.cli import main
from quad_ctrl.rotations import geodesic_angle
from quad_ctrl.stats import clopper_pearson, success_text
from quad_ctrl.studies.sweep.run import run_sweep
from quad_ctrl.studies.sweep.schema import load_sweep

SWEEP = """
name = "t"
base = "{base}"
seed = 3
runs = 12
chunk = 5
duration = 1.5
[success]
rule = "completed"
[[parameters]]
key = "plant.inertia_scale"
dist = "uniform"
low = 1.0
high = 1.8
[[parameters]]
key = "disturbances[0].scale"
dist = "loguniform"
low = 0.5
high = 2.0
[[parameters]]
key = "initial.attitude"
dist = "so3_uniform"
[[parameters]]
key = "initial.omega_body[2]"
dist = "normal"
mean = 0.0
std = 1.0
"""


@pytest.fixture
def sweep_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SWEEP.format(base=PAPER))
    return p


def test_batch_equals_sequential_to_1e9_rad():
    sc = load_scenario(PAPER)
    rng = np.random.default_rng(2)
    runs = []
    for _ in range(6):
        f = sc.file.model_copy(
            update={
                "duration": 1.0,
                "plant": sc.file.plant.model_copy(
                    update={"inertia_scale": float(rng.uniform(1, 1.8))}
                ),
                "initial": sc.file.initial.model_copy(
                    update={"euler_zyx": tuple(rng.uniform(-1, 1, 3))}
                ),
            }
        )
        runs.append(dataclasses.replace(sc, file=f))
    for label in ("hinf", "composite"):
        batched = run_many(runs, label)
        for r, b in zip(runs, batched, strict=True):
            s = run_many([r], label, batch=False)[0]
            err = geodesic_angle(np.array(b["quat_final_wxyz"]), np.array(s["quat_final_wxyz"]))
            assert err < 1e-9
            for m in (
                "iae",
                "ise",
                "itae",
                "peak_error",
                "control_energy",
                "l2_ratio",
                "final_error",
                "peak_torque",
            ):
                assert b[m] == pytest.approx(s[m], rel=1e-9, abs=1e-15), m
            assert b["settling_time"] == s["settling_time"] and b["termination"] == s["termination"]


@pytest.mark.slow
def test_sweep_is_deterministic_and_resume_equals_uninterrupted(sweep_file, tmp_path):
    sw = load_sweep(sweep_file)
    a, b = tmp_path / "a", tmp_path / "b"
    run_sweep(sw, a, progress=False)
    info = run_sweep(sw, a, progress=False, resume=True)
    assert info["chunks_run"] == 0  # nothing left to do
    # interrupt: run, then lose two finished chunks, then resume
    run_sweep(sw, b, progress=False)
    chunks = sorted((b / ".chunks").glob("chunk-*.parquet"))
    for c in chunks[1:3]:
        c.unlink()
    info = run_sweep(sw, b, progress=False, resume=True)
    assert info["chunks_run"] == 2
    for c in sorted((a / ".chunks").glob("chunk-*.parquet")):
        ta, tb = pq.read_table(c), pq.read_table(b / ".chunks" / c.name)
        assert ta.equals(tb)


@pytest.mark.slow
def test_sweep_cli_outputs(sweep_file, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["sweep", str(sweep_file), "--out", str(out), "--csv"]) == 0
    printed = capsys.readouterr().out
    t = pq.read_table(out / "runs.parquet").to_pydict()
    assert len(t["run"]) == 24 and set(t["controller"]) == {"hinf", "composite"}
    assert {
        "param:plant.inertia_scale",
        "param:initial.yaw",
        "param:initial.omega_body[2]",
        "iae",
        "success",
    } <= set(t)
    assert (out / "runs.csv").read_text().count("\n") == 25
    s = json.loads((out / "summary.json").read_text())
    for lab in ("hinf", "composite"):
        st = s["controllers"][lab]
        assert st["runs"] == 12 and 0.0 <= st["success_rate"] <= 1.0
        q = st["quantiles"]["iae"]
        assert q["0.05"] <= q["0.5"] <= q["0.95"]
        ok = [su for su, c in zip(t["success"], t["controller"], strict=True) if c == lab]
        assert st["success_rate"] == pytest.approx(np.mean(ok))
        # the count and its exact interval beside the rate (the rate keeps its meaning)
        assert st["successes"] == sum(ok) and st["success_ci95"] == list(
            clopper_pearson(sum(ok), 12)
        )
        assert f"{lab:<14} runs     12  success {sum(ok)}/12 (" in printed
    assert "success: the run completed (no early termination)" in printed
    figs = {p.name for p in (out / "figures").glob("*.png")}
    assert "metrics.png" in figs and "success_vs_plant_inertia_scale.png" in figs
    # the same sweep file and seed give the same table
    out2 = tmp_path / "o2"
    assert main(["sweep", str(sweep_file), "--out", str(out2)]) == 0
    assert pq.read_table(out2 / "runs.parquet").equals(pq.read_table(out / "runs.parquet"))


@pytest.mark.parametrize(
    ("edit", "fragment"),
    [
        (("runs = 12", "runs = 0"), "runs"),
        (("seed = 3", "seed = 3\nbogus = 1"), "bogus: unknown key"),
        # an unknown key gets the close valid keys of its table (the file's and a swept key's)
        (("runs = 12", "run = 12"), r"run: unknown key \(value 12\); did you mean 'runs'\?"),
        (
            ('key = "plant.inertia_scale"', 'key = "plant.inertia_scal"'),
            "plant.inertia_scal: unknown key .*; did you mean 'inertia_scale' or 'inertia'\\?",
        ),
        (
            ('dist = "loguniform"\nlow = 0.5', 'dist = "loguniform"\nlow = -0.5'),
            "loguniform needs low > 0",
        ),
        (('key = "plant.inertia_scale"', 'key = "plant.inertia_scal"'), "unknown key"),
        (("low = 1.0\nhigh = 1.8", "low = 1.8\nhigh = 1.0"), "low < high"),
        # numpy draws low + (high - low) u: a range that overflows was numpy's traceback
        (("low = 1.0\nhigh = 1.8", "low = -1e308\nhigh = 1e308"), "finite range high - low"),
        (('dist = "so3_uniform"', 'dist = "uniform"'), "so3_uniform"),
    ],
)
def test_bad_sweep_files(tmp_path, capsys, edit, fragment):
    p = tmp_path / "s.toml"
    text = SWEEP.format(base=PAPER)
    assert edit[0] in text
    p.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(ConfigError, match=fragment.replace("^", "\\^")):
        load_sweep(p)
    assert main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 2
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.slow
def test_local_dask_cluster_table_equals_in_process(sweep_file, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["sweep", str(sweep_file), "--out", str(a)]) == 0
    assert main(["sweep", str(sweep_file), "--out", str(b), "--scheduler", "local"]) == 0
    assert pq.read_table(a / "runs.parquet").equals(pq.read_table(b / "runs.parquet"))


@pytest.mark.slow
def test_local_cluster_listens_on_loopback_only():
    from quad_ctrl.studies.sweep.scheduler import open_scheduler

    client, cluster = open_scheduler("local")
    try:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        assert client.dashboard_link.startswith("http://127.0.0.1:")
        for w in client.scheduler_info()["workers"]:
            assert w.startswith("tcp://127.0.0.1:")
    finally:
        client.close()
        cluster.close()


def test_unreachable_scheduler_is_bad_input(sweep_file, tmp_path, capsys):
    assert (
        main(
            [
                "sweep",
                str(sweep_file),
                "--out",
                str(tmp_path / "o"),
                "--scheduler",
                "tcp://127.0.0.1:1",
            ]
        )
        == 2
    )
    assert "cannot connect" in capsys.readouterr().err


def test_batch_names_a_diverged_vehicle_like_the_single_run_and_spares_the_others():
    from quad_ctrl import parse_scenario

    text = PAPER.read_text().replace("duration = 10.0", "duration = 0.5")
    ok = parse_scenario(text)
    bad = parse_scenario(
        text.replace("amplitude = [2.0, 2.0, 2.5]", "amplitude = [1e12, 2.0, 2.5]")
    )
    res = run_many([ok, bad, ok], "composite")
    single = run_many([bad], "composite", batch=False)[0]
    assert res[1]["termination"] == single["termination"] == "diverged"
    assert res[1]["termination_time"] == single["termination_time"] == pytest.approx(0.001)
    assert res[0]["termination"] == res[2]["termination"] == "completed"
    assert res[0]["iae"] == res[2]["iae"]


def test_grid_and_choice_draws(tmp_path):
    from quad_ctrl.studies.sweep.draws import draw

    text = (
        SWEEP.format(base=PAPER).replace("runs = 12", "runs = 3")
        + """
[[parameters]]
key = "control.period"
dist = "grid"
values = [0.001, 0.002]
[[parameters]]
key = "metrics.settling_band"
dist = "choice"
values = [0.01, 0.02, 0.05]
"""
    )
    p = tmp_path / "g.toml"
    p.write_text(text)
    rows = draw(load_sweep(p))
    assert len(rows) == 6  # 2 grid points x 3 draws
    assert [r["control.period"] for r in rows] == [0.001] * 3 + [0.002] * 3
    assert {r["metrics.settling_band"] for r in rows} <= {0.01, 0.02, 0.05}
    assert rows == draw(load_sweep(p))  # seeded
    assert all(abs(r["initial.pitch"]) <= np.pi / 2 for r in rows)


def test_so3_draws_are_uniform(tmp_path):
    from quad_ctrl.studies.sweep.draws import draw

    p = tmp_path / "u.toml"
    p.write_text(SWEEP.format(base=PAPER).replace("runs = 12", "runs = 4000"))
    rows = draw(load_sweep(p))
    from scipy.spatial.transform import Rotation

    ang = Rotation.from_euler(
        "ZYX", [[r["initial.yaw"], r["initial.pitch"], r["initial.roll"]] for r in rows]
    ).magnitude()
    # uniform on SO(3): the rotation angle has density (1 - cos a) / pi, mean pi/2 + 2/pi
    assert np.mean(ang) == pytest.approx(np.pi / 2 + 2 / np.pi, abs=0.03)
    assert np.mean(ang < np.pi / 2) == pytest.approx((np.pi / 2 - 1) / np.pi, abs=0.02)


def test_a_scale_that_overflows_the_amplitude_is_that_runs_invalid_parameters(tmp_path):
    """disturbances[0].scale x amplitude beyond float64 names the scale, and only its run."""
    from quad_ctrl.studies.sweep.draws import scenario_for

    p = tmp_path / "s.toml"
    p.write_text(SWEEP.format(base=PAPER))
    sweep = load_sweep(p)
    got = scenario_for(sweep, {"disturbances[0].scale": 1e308})
    assert isinstance(got, str)  # the run's message, not an exception ending the sweep
    assert "disturbances[0].scale: 1e+308 times amplitude 2.0 is inf" in got
    assert not isinstance(scenario_for(sweep, {"disturbances[0].scale": 1e300}), str)


def test_success_text_gives_the_count_and_the_clopper_pearson_interval():
    # 0 of 6: the exact upper bound is 1 - 0.025^(1/6) = 0.4593 (closed form for k = 0; the
    # tables' value, e.g. Clopper and Pearson's chart, 0.459)
    assert 1 - 0.025 ** (1 / 6) == pytest.approx(0.45926, abs=1e-5)
    assert success_text(0, 6) == "0/6 (0, 95 % Clopper-Pearson interval [0, 0.4593])"
    # 865 of 1000 (the README's paper_mc hinf line): Beta quantiles, [0.8422, 0.8856]
    assert success_text(865, 1000) == (
        "865/1000 (0.865, 95 % Clopper-Pearson interval [0.8422, 0.8856])"
    )
    # 1000 of 1000: the lower bound 0.025^(1/1000) = 0.99631 (closed form for k = n)
    assert clopper_pearson(1000, 1000)[0] == pytest.approx(0.025 ** (1 / 1000), rel=1e-12)
    assert success_text(0, 0) == "0/0 (no runs)"


def test_shipped_sweeps_tunes_and_suites_are_found_by_name_and_a_typo_lists_them(
    tmp_path, monkeypatch
):
    """``quad-ctrl sweep paper_mc`` as ``run paper``: a shipped name is its shipped file."""
    from quad_ctrl.errors import ConfigError
    from quad_ctrl.paths import shipped_files
    from quad_ctrl.studies.report.schema import load_suite
    from quad_ctrl.studies.tune.schema import load_tune

    monkeypatch.chdir(tmp_path)  # no file of those names here
    assert str(load_sweep("paper_mc").source).endswith("sweeps/paper_mc.toml")
    assert set(shipped_files("tunes")) >= {"pid_step"} and load_tune("pid_step") is not None
    assert load_suite("baseline") is not None
    with pytest.raises(ConfigError, match=r"paper_mcc: sweep file not found \(nor a shipped one: "
                       r"gust_mc, paper_attitudes, paper_mc\)"):  # fmt: skip
        load_sweep("paper_mcc")
    (tmp_path / "paper_mc").mkdir()  # a folder of that name (an --out) does not hide it
    assert str(load_sweep("paper_mc").source).endswith("sweeps/paper_mc.toml")
