"""The one closed loop: batched equals single, compiled equals numpy, every entry point uses it."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from conftest import PAPER, SCENARIOS, SCRIPTED_ZERO, scenario_text

from quad_ctrl import load_scenario
from quad_ctrl.batch import run_many
from quad_ctrl.scenario import scenario_from_data
from quad_ctrl.sim.runner import run

BUILTINS = ("hinf", "composite", "pid", "geometric", "lqr")


def _rotor_noise_estimator(duration=1.0, seed=0, inertia_scale=1.0, tau=None):
    """gust.toml (free flight, rotors, lag, delay) plus sensor noise, bias and the estimator."""
    sc = load_scenario(SCENARIOS / "gust.toml")
    raw = copy.deepcopy(sc.raw)
    raw["duration"] = duration
    raw["seed"] = seed
    raw["plant"] = {"inertia_scale": inertia_scale}
    raw["sensors"] = {
        "gyro_noise_std": 0.01,
        "gyro_bias_std": 0.005,
        "attitude_noise_std": 0.005,
        "accel_noise_std": 0.05,
        "delay": 0.002,
        "estimator": "complementary",
        "k_acc": 0.0,
        "k_att": 1.0,
    }
    if tau is not None:
        raw.setdefault("rotors", {})["time_constant"] = tau
    raw["disturbances"][0]["t_start"] = 0.2
    return scenario_from_data(raw, sc.source)


def _count_compute(monkeypatch, name):
    """The batch size of every ``compute`` call of controller ``name`` (a list filled later)."""
    from quad_ctrl.controllers import CONTROLLERS

    cls = CONTROLLERS.get(name)
    calls = []
    real = cls.compute

    def counting(self, obs):
        calls.append(obs.gyro_body.shape[0])
        return real(self, obs)

    monkeypatch.setattr(cls, "compute", counting)
    return calls


METRIC_KEYS = ("iae", "ise", "itae", "peak_error", "control_energy", "peak_torque", "final_error")


@pytest.mark.parametrize("label", BUILTINS)
def test_batch_equals_single_with_rotors_lag_noise_and_estimator(label):
    runs = [
        _rotor_noise_estimator(seed=s, inertia_scale=f, tau=t)
        for s, f, t in ((0, 1.0, None), (1, 1.2, 0.03), (2, 0.9, 0.01), (3, 1.1, None))
    ]
    batched = run_many(runs, label)
    single = run_many(runs, label, batch=False)
    for b, s in zip(batched, single, strict=True):
        assert b["termination"] == s["termination"] == "completed"
        # mujoco.batch is bit-identical to one MjData per simulation, and each vehicle runs the
        # same compiled step: the numbers are equal, not merely close
        assert b["quat_final_wxyz"] == s["quat_final_wxyz"]
        for key in METRIC_KEYS:
            assert b[key] == s[key], key
    # the runs differ from each other (seeded noise, inertia and lag per vehicle)
    assert len({r["iae"] for r in batched}) == len(batched)


def test_batch_equals_single_for_a_numpy_plugin_called_once_per_step_for_the_batch(monkeypatch):

    calls = _count_compute(monkeypatch, "pid")
    runs = [_rotor_noise_estimator(duration=0.2, seed=s) for s in range(3)]
    batched = run_many(runs, "pid", force_python=True)
    n_batch_calls = len(calls)
    single = run_many(runs, "pid", force_python=True, batch=False)
    compiled = run_many(runs, "pid")
    # one compute per control step for all three vehicles (0.2 s at 2 ms: 100 steps)
    assert n_batch_calls == 100 and set(calls[:n_batch_calls]) == {3}
    for b, s, c in zip(batched, single, compiled, strict=True):
        assert b["quat_final_wxyz"] == s["quat_final_wxyz"]
        for key in METRIC_KEYS:
            assert b[key] == s[key]
            # the compiled form is the same law in scalar code: equal to rounding
            assert c[key] == pytest.approx(b[key], rel=1e-9, abs=1e-12)


def _figure_eight(duration=1.5, drag=None):
    sc = load_scenario(SCENARIOS / "figure_eight.toml")
    raw = copy.deepcopy(sc.raw)
    raw["duration"] = duration
    if drag is not None:
        raw["vehicle"] = {**raw["vehicle"], "drag": drag}
    return scenario_from_data(raw, sc.source)


@pytest.mark.parametrize("where", ["gust", "figure_eight"])
@pytest.mark.parametrize("label", BUILTINS)
def test_compiled_form_equals_numpy_form_of_every_builtin(label, where):
    # figure_eight: a turning position-loop reference, so the rate feed-forward is exercised
    sc = _rotor_noise_estimator(duration=0.5) if where == "gust" else _figure_eight()
    fast, slow = run(sc, label), run(sc, label, force_python=True)
    assert fast.completed and slow.completed
    np.testing.assert_allclose(fast.quat_wxyz, slow.quat_wxyz, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fast.torque_cmd_body, slow.torque_cmd_body, rtol=0, atol=1e-9)


def test_the_rate_feed_forward_is_what_tracks_a_turning_reference():
    # geometric (Lee et al. 2010 with Omega_d, Omega_d') against the paper's hinf law, which
    # has none: same vehicle, same outer loop, same gains' bandwidth. In vacuum: with the
    # vehicle's drag on, the position loop's lag behind the uncompensated drag (~4 cm for both
    # laws) hides the attitude loop's share of the position error
    sc = _figure_eight(duration=6.0, drag="off")
    geo, hinf = run(sc, "geometric").metrics, run(sc, "hinf").metrics
    assert geo.tracking_rms_att < 0.5 * hinf.tracking_rms_att
    assert geo.tracking_rms_pos < 0.5 * hinf.tracking_rms_pos


def test_a_raising_plugin_in_a_batch_is_attributed_to_its_own_run():
    text = PAPER.read_text()
    sc = load_scenario(PAPER)
    raw = copy.deepcopy(sc.raw)
    raw["duration"] = 0.05
    raw["controllers"] = {"c": {"controller": "test_scripted", "torque": [0.0, 0.0, 0.0]}}
    ok = scenario_from_data(raw, "ok")
    raw_bad = copy.deepcopy(raw)
    raw_bad["controllers"]["c"]["raise_after"] = 0.02
    bad = scenario_from_data(raw_bad, "bad")
    assert text  # the paper file is readable
    rows = run_many([ok, bad, ok], "c")
    assert [r["termination"] for r in rows] == ["completed", "controller_error", "completed"]
    assert "RuntimeError: plugin bug" in rows[1]["message"]


def test_system_exit_inside_compute_ends_the_run_not_the_process():
    from quad_ctrl.controllers import CONTROLLERS

    cls = CONTROLLERS.get("test_scripted")
    sc = load_scenario(PAPER)
    raw = copy.deepcopy(sc.raw)
    raw["duration"] = 0.01
    raw["controllers"] = {"c": {"controller": "test_scripted", "torque": [0.0, 0.0, 0.0]}}
    scn = scenario_from_data(raw, "exit")

    def leave(self, obs):
        raise SystemExit(0)

    orig = cls.compute
    cls.compute = leave
    try:
        r = run(scn, "c")
    finally:
        cls.compute = orig
    assert r.termination == "controller_error" and "SystemExit" in r.message


def test_every_entry_point_goes_through_the_one_loop(monkeypatch):
    from quad_ctrl.env import load
    from quad_ctrl.sim import drivers

    def episode():
        env = load("paper", seed=0, time_limit=0.01)
        env.reset()
        env.step(np.zeros(3))

    pytest.importorskip("gymnasium")
    from quad_ctrl.vector_env import AttitudeVecEnv

    def vector():
        venv = AttitudeVecEnv(2, "paper", time_limit=0.01, nthread=1)
        venv.reset(seed=0)
        venv.step(np.zeros((2, 3), np.float32))
        venv.close()

    # compiled before the spies replace the drivers: the *_at entries call the drivers by
    # their global names, which a cold compile would find replaced by Python functions
    episode()
    vector()
    calls = []
    # the *_at entries are the same drivers with the law and step given as addresses (envs)
    for name in ("drive_single", "drive_batch", "drive_single_at", "drive_batch_at"):
        real = getattr(drivers, name)

        def spy(*a, _real=real, _name=name):
            calls.append(_name)
            return _real(*a)

        monkeypatch.setattr(drivers, name, spy)
    sc = load_scenario(PAPER)
    raw = copy.deepcopy(sc.raw)
    raw["duration"] = 0.05
    short = scenario_from_data(raw, "short")

    def used(fn):
        calls.clear()
        fn()
        return set(calls)

    assert used(lambda: run(short, "hinf")) == {"drive_single"}
    assert used(lambda: run_many([short] * 3, "hinf")) == {"drive_batch"}
    from quad_ctrl.studies.bench import bench

    assert "drive_single" in used(lambda: bench(str(PAPER), repeats=1, duration=0.05, extras=False))
    assert used(episode) == {"drive_single_at"}
    assert used(vector) == {"drive_batch_at"}


def _numpy_metrics(sc, r):
    """The run's metrics recomputed from its recorded arrays by quad_ctrl.metrics (numpy)."""
    from quad_ctrl.metrics import compute_metrics
    from quad_ctrl.references import step_spec
    from quad_ctrl.scenario.schema_flight import POSITION_REFERENCES
    from quad_ctrl.settling import settling_rule

    pos0 = r.pos_world[0] if sc.file.vehicle.mount == "free" else None
    posref = sc.file.reference.type in POSITION_REFERENCES
    step = step_spec(sc, pos0) if pos0 is not None else step_spec(sc)
    return compute_metrics(
        t=r.t,
        quat_wxyz=r.quat_wxyz,
        omega_body=r.omega_body,
        torque_body=r.torque_body,
        dist_body=r.dist_body,
        dhat_body=r.dhat_body,
        dt=sc.file.control.period,
        settling_band=sc.file.metrics.settling_band,
        quat_ref_wxyz=r.quat_ref_wxyz,
        saturated=r.saturated,
        saturation_counts=r.saturation_counts,
        pos_world=r.pos_world if posref or sc.file.reference.type == "position_step" else None,
        pos_ref_world=r.pos_ref_world if posref else None,
        step=step,
        settling=settling_rule(sc, step),
        quat_nom_wxyz=r.quat_nom_wxyz,
    )


@pytest.mark.parametrize(
    ("name", "label"),
    [("step_reference", "pid"), ("figure_eight", "lqr"), ("paper", "composite"), ("gust", "hinf")],
)
def test_streamed_metrics_equal_the_numpy_definitions(name, label):
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    raw = copy.deepcopy(sc.raw)
    raw["duration"] = min(sc.file.duration, 4.0)
    sc = scenario_from_data(raw, sc.source)
    r = run(sc, label)
    assert r.completed
    ref = _numpy_metrics(sc, r)
    got = r.metrics
    for key in (
        "iae", "ise", "itae", "peak_error", "settling_time", "peak_torque", "control_energy",
        "observer_rms", "l2_ratio", "final_error", "time_saturated", "overshoot", "rise_time",
        "tracking_rms_att", "tracking_rms_pos", "position_peak_error", "settling_band",
        "settling_event_time", "tracking_rms_att_cmd", "position_settling_time",
        "position_settling_band", "position_overshoot", "position_rise_time",
    ):  # fmt: skip
        a, b = getattr(got, key), getattr(ref, key)
        assert (a is None) == (b is None), key
        if a is not None:
            assert a == pytest.approx(b, rel=1e-9, abs=1e-12), key
    if name == "step_reference":
        assert got.overshoot > 0.1  # pid overshoots the attitude step by more than 10 %


def test_position_step_overshoot_and_rise_time_are_streamed_like_numpy():
    sc = load_scenario(SCENARIOS / "figure_eight.toml")
    raw = copy.deepcopy(sc.raw)
    raw["duration"] = 3.0
    raw["reference"] = {"type": "position_step", "position": [0.5, 0.0, 1.2], "t_step": 0.5}
    for key in ("max_tracking_rms_pos", "max_position_peak_error"):
        raw.get("acceptance", {}).pop(key, None)
    scn = scenario_from_data(raw, "position_step")
    r = run(scn, "hinf")
    ref = _numpy_metrics(scn, r)
    assert r.metrics.rise_time is not None and r.metrics.overshoot is not None
    assert r.metrics.rise_time == pytest.approx(ref.rise_time, rel=1e-9)
    assert r.metrics.overshoot == pytest.approx(ref.overshoot, rel=1e-9, abs=1e-12)
    assert r.metrics.tracking_rms_pos == pytest.approx(ref.tracking_rms_pos, rel=1e-9)
    a, b = r.metrics.position_settling_time, ref.position_settling_time
    assert (a is None) == (b is None) and (a is None or a == pytest.approx(b, rel=1e-9))
    assert r.metrics.tracking_rms_att == pytest.approx(ref.tracking_rms_att, rel=1e-9)


@pytest.mark.parametrize("bad", ["not a law", "raises"])
def test_a_plugin_whose_compiled_form_is_broken_ends_as_controller_error(bad, monkeypatch):
    from quad_ctrl.controllers import CONTROLLERS

    cls = CONTROLLERS.get("test_scripted")

    def compiled(self):
        if bad == "raises":
            raise IndexError("kernel params of the wrong length")
        return (1, 2, 3)

    monkeypatch.setattr(cls, "compiled", compiled)
    sc = load_scenario(PAPER)
    raw = copy.deepcopy(sc.raw)
    raw["duration"] = 0.01
    raw["controllers"] = {
        "c": {"controller": "test_scripted", "torque": [0.0, 0.0, 0.0]},
        "hinf": raw["controllers"]["hinf"],
    }
    scn = scenario_from_data(raw, "broken")
    r = run(scn, "c")
    assert r.termination == "controller_error" and len(r.t) == 0
    assert ("IndexError" if bad == "raises" else "CompiledLaw") in r.message
    assert run(scn, "hinf").completed  # the other controllers are unaffected


def test_the_loop_applies_disturbance_forces_in_their_frames_at_the_centre_of_mass():
    # free body, no rotors, no control torque, tilted and yawed: a world force cancels gravity
    # and a body-frame force accelerates the vehicle along R f / m exactly (constant attitude),
    # in vacuum (drag = "off"; the drag's own test: tests/test_aero.py)
    from quad_ctrl.rotations import euler_zyx_to_quat, quat_to_matrix

    m, g = 0.74, 9.81
    euler = (0.4, 0.3, -0.2)
    f_body = np.array([0.5, -0.2, 0.3])
    text = scenario_text(
        controllers=SCRIPTED_ZERO,
        disturbances=(
            f'[[disturbances]]\ntype = "constant"\nframe = "world"\nforce = [0.0, 0.0, {m * g}]\n'
            f'[[disturbances]]\ntype = "constant"\nframe = "body"\nforce = {f_body.tolist()}'
        ),
        duration=0.5, seed=0, physics='integrator = "RK4"', mount="free", plant='drag = "off"',
        initial=f"euler_zyx = {list(euler)}",
    )  # fmt: skip
    from quad_ctrl import parse_scenario

    r = run(parse_scenario(text), "c")
    assert r.completed
    np.testing.assert_allclose(r.omega_body, 0.0, atol=1e-9)  # no torque: the attitude holds
    a = quat_to_matrix(euler_zyx_to_quat(euler)) @ f_body / m
    expected = r.pos_world[0] + 0.5 * a * r.t[:, None] ** 2
    np.testing.assert_allclose(r.pos_world, expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.vel_world, a * r.t[:, None], rtol=0, atol=1e-9)


def _paper_attitude_step(seed: int, t_step: float = 3.0, duration: float = 4.5):
    sc = load_scenario(PAPER)
    raw = copy.deepcopy(sc.raw)
    raw["duration"], raw["seed"] = duration, seed
    raw["reference"] = {"type": "attitude_step", "euler_zyx": [0.0, 0.1, 0.0], "t_step": t_step}
    return scenario_from_data(raw, sc.source)


def test_windows_share_equal_tracks_and_keep_a_reference_once_it_stops_changing():
    # 4.5 s at 1 ms: a batch steps three windows of 2048 steps (the step at 3 s falls in the
    # second; the third is constant and kept as one row), a single run one window
    from quad_ctrl.rotations import euler_zyx_to_quat
    from quad_ctrl.sim import layout as LY
    from quad_ctrl.sim.loop import _Group, member, run_loop

    runs = [(_paper_attitude_step(s), "composite") for s in (0, 0, 1)]
    g = _Group([member(sc, lab, False) for sc, lab in runs], False, 0, None)
    assert g.window == LY.WINDOW_STEPS
    assert len(g.track_owner) == 2  # seeds 0, 0, 1: two disturbance tracks
    assert len(g.ref_owner) == 1  # one reference for all
    batched = run_loop(runs, record=True)
    single = run_loop(runs, record=True, batch=False)
    q1 = euler_zyx_to_quat([0.0, 0.1, 0.0])
    for b, s in zip(batched, single, strict=True):
        assert b.termination == s.termination == "completed"
        np.testing.assert_array_equal(b.log, s.log)  # windows of 2048 and of 16384 steps
        t = b.log[:, LY.LG_T]
        expected = np.where((t >= 3.0 - 1e-12)[:, None], q1, [1.0, 0.0, 0.0, 0.0])
        np.testing.assert_array_equal(b.log[:, LY.LG_QREF : LY.LG_QREF + 4], expected)


@pytest.mark.slow
def test_a_batch_split_in_shards_equals_single_runs_for_compiled_and_numpy_laws(monkeypatch):
    # 128 vehicles on 2 threads: two shards of 64, each its own mjBatch and thread; a numpy law
    # then has one controller per shard, called once per control step with the shard's 64
    from quad_ctrl.sim.shards import SHARD_MIN, shard_count

    assert shard_count(128, 2) == 2 and 128 // 2 == SHARD_MIN
    calls = _count_compute(monkeypatch, "pid")
    runs = [
        _rotor_noise_estimator(duration=0.06, seed=s, inertia_scale=1.0 + 0.002 * s)
        for s in range(128)
    ]
    for force_python in (False, True):
        calls.clear()
        batched = run_many(runs, "pid", nthread=2, force_python=force_python)
        if force_python:  # 0.06 s at 2 ms: 30 control steps, two shards
            assert len(calls) == 60 and set(calls) == {64}
        single = run_many(runs[::9], "pid", batch=False, force_python=force_python)
        for b, s in zip(batched[::9], single, strict=True):
            assert b["termination"] == s["termination"] == "completed"
            assert b["quat_final_wxyz"] == s["quat_final_wxyz"]
            for key in METRIC_KEYS:
                assert b[key] == s[key], key
    assert len({tuple(r["quat_final_wxyz"]) for r in batched}) > 100  # the runs differ


def test_a_raising_plugin_in_a_sharded_batch_is_attributed_to_its_own_run():
    sc = load_scenario(PAPER)
    raw = copy.deepcopy(sc.raw)
    raw["duration"] = 0.03
    raw["controllers"] = {"c": {"controller": "test_scripted", "torque": [0.0, 0.0, 0.0]}}
    ok = scenario_from_data(raw, "ok")
    raw["controllers"]["c"]["raise_after"] = 0.01
    bad = scenario_from_data(raw, "bad")
    runs = [ok] * 128
    runs[100] = bad  # in the second of two shards
    rows = run_many(runs, "c", nthread=2)
    assert [k for k, r in enumerate(rows) if r["termination"] != "completed"] == [100]
    assert rows[100]["termination"] == "controller_error"
    assert "RuntimeError: plugin bug" in rows[100]["message"]
