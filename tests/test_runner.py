"""The runner: timing, health checks that fire, determinism, both controller paths."""

import hashlib
import sys

import numpy as np
import pytest
from conftest import PAPER, ScriptedController, run_cli, scenario_text

from quad_ctrl import load_scenario, parse_scenario, run

ZERO = '[controllers.c]\ncontroller = "test_scripted"\n'


def _hash(r):
    h = hashlib.sha256()
    for a in (r.t, r.quat_wxyz, r.omega_body, r.torque_body, r.dist_body):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def test_controller_sees_one_step_old_sensors():
    text = scenario_text(
        controllers='[controllers.c]\ncontroller = "test_scripted"\ntorque = [0.002, -0.001, 0.003]\n',
        initial="omega_body = [0.5, -0.3, 1.0]",
        duration=0.02,
    )
    r = run(parse_scenario(text), "c")
    seen = ScriptedController.seen
    gyro = np.array([o.gyro_body[0] for o in seen])
    # k = 0 sees the initial state; k >= 1 sees the state of the step before (one step old)
    np.testing.assert_allclose(gyro[0], r.omega_body[0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(gyro[1:], r.omega_body[:-1], rtol=0, atol=1e-14)
    quat = np.array([o.quat_wxyz[0] for o in seen])
    np.testing.assert_allclose(quat[1:], r.quat_wxyz[:-1], atol=1e-14)
    tau_prev = np.array([o.torque_applied_body[0] for o in seen])
    assert np.all(tau_prev[0] == 0) and np.allclose(tau_prev[1:], [0.002, -0.001, 0.003])
    assert all(o.dt == 0.001 for o in seen)


def test_zero_order_hold_over_the_control_period():
    text = scenario_text(controllers=ZERO, period=0.005, duration=0.05)
    sc = parse_scenario(text)
    r = run(sc, "c")
    assert len(r.t) == 10
    np.testing.assert_allclose(np.diff(r.t), 0.005, atol=1e-12)
    assert len(ScriptedController.seen) == 10


def test_nan_controller_output_ends_the_run_named():
    text = scenario_text(
        controllers='[controllers.c]\ncontroller = "test_scripted"\nnan_after = 0.5\n'
    )
    r = run(parse_scenario(text), "c")
    assert r.termination == "controller_nonfinite"
    assert r.termination_time == pytest.approx(0.5)
    assert "axis y" in r.message
    assert len(r.t) == 500 and np.all(np.isfinite(r.torque_body))


@pytest.mark.parametrize("observer", [False, True])
def test_a_nan_disturbance_estimate_ends_the_run_named_not_logged_as_zero(monkeypatch, observer):
    """A NaN dhat_body is the law's failure (controller_nonfinite), never a made-up 0.

    Like every output the law returns, whether or not it declares an observer.
    """
    from conftest import ScriptedController

    monkeypatch.setattr(ScriptedController, "has_observer", observer, raising=False)
    text = scenario_text(
        controllers='[controllers.c]\ncontroller = "test_scripted"\ndhat_nan_after = 0.25\n'
    )
    r = run(parse_scenario(text), "c")
    assert r.termination == "controller_nonfinite"
    assert r.termination_time == pytest.approx(0.25)
    assert "dhat_body (axis z)" in r.message
    assert r.dhat_body is None or np.all(np.isfinite(r.dhat_body))


def test_raising_controller_ends_its_run_named(capsys):
    from quad_ctrl.cli import main

    text = scenario_text(
        controllers='[controllers.c]\ncontroller = "test_scripted"\nraise_after = 0.25\n'
    )
    r = run(parse_scenario(text), "c")
    assert r.termination == "controller_error" and r.termination_time == pytest.approx(0.25)
    assert "RuntimeError: plugin bug" in r.message and len(r.t) == 250
    with open("s.toml", "w") as fh:
        fh.write(text)
    assert main(["run", "s.toml", "--out", "o"]) == 1
    err = capsys.readouterr().err
    assert "controller_error" in err and "Traceback" not in err


def test_nan_disturbance_ends_the_run_named():
    dist = '[[disturbances]]\ntype = "test_nan_after"\nframe = "body"\nafter = 0.3\n'
    r = run(parse_scenario(scenario_text(controllers=ZERO, disturbances=dist)), "c")
    assert r.termination == "disturbance_nonfinite"
    assert r.termination_time == pytest.approx(0.3)


def test_divergence_is_detected_not_reset_silently():
    dist = '[[disturbances]]\ntype = "constant"\nframe = "body"\nvalue = [1e12, 0.0, 0.0]\nt_start = 0.2\n'
    r = run(parse_scenario(scenario_text(controllers=ZERO, disturbances=dist)), "c")
    assert r.termination in {"diverged", "out_of_envelope"}
    assert r.termination_time == pytest.approx(0.201, abs=1.5e-3)
    assert np.all(r.t < 0.2015)


def test_huge_disturbance_trips_mujoco_divergence_check():
    dist = '[[disturbances]]\ntype = "constant"\nframe = "body"\nvalue = [1e12, 0.0, 0.0]\n'
    text = scenario_text(controllers=ZERO, disturbances=dist, extra="[limits]\nomega_max = 1e30\n")
    r = run(parse_scenario(text), "c")
    assert r.termination == "diverged"
    assert "mjWARN_BAD" in r.message or "did not advance" in r.message
    assert r.termination_time == pytest.approx(0.001)


def test_envelope():
    text = scenario_text(
        controllers=ZERO,
        initial="omega_body = [0.0, 0.0, 20.0]",
        extra="[limits]\nomega_max = 10.0\n",
    )
    r = run(parse_scenario(text), "c")
    assert r.termination == "out_of_envelope" and r.termination_time == 0.0


def test_validate_and_run_refuse_a_start_beyond_the_envelope(tmp_path, capsys):
    """The API runs it (out_of_envelope at t = 0, above); the CLI refuses it up front, naming
    the key: it passed validate, then every metric of the run was nan."""
    from quad_ctrl.cli import main

    text = scenario_text(
        controllers=ZERO,
        initial="omega_body = [0.0, 0.0, 20.0]",
        extra="[limits]\nomega_max = 10.0\n",
    )
    p = tmp_path / "s.toml"
    p.write_text(text)
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert "initial.omega_body" in err and "|omega| = 20 rad/s" in err
    assert "limits.omega_max = 10 rad/s" in err and "Traceback" not in err
    assert main(["run", str(p), "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()
    p.write_text(text.replace("omega_max = 10.0", "omega_max = 20.0"))  # at the bound: healthy
    assert main(["validate", str(p)]) == 0


@pytest.mark.slow
def test_same_seed_bit_identical_in_process_and_across_processes():
    sc = load_scenario(PAPER)
    sc = sc.__class__(
        sc.file.model_copy(update={"duration": 1.0}),
        sc.controllers,
        sc.disturbances,
        sc.source,
        sc.text,
    )
    a, b = run(sc, "composite"), run(sc, "composite")
    assert _hash(a) == _hash(b)
    code = (
        "import dataclasses, hashlib, numpy as np;from quad_ctrl import load_scenario, run;"
        f"sc=load_scenario({str(PAPER)!r});"
        "sc=dataclasses.replace(sc,file=sc.file.model_copy(update={'duration':1.0}));r=run(sc,'composite');"
        "h=hashlib.sha256();[h.update(np.ascontiguousarray(x).tobytes()) for x in (r.t,r.quat_wxyz,r.omega_body,r.torque_body,r.dist_body)];"
        "print(h.hexdigest())"
    )
    out = run_cli(
        [sys.executable, "-c", code], env={"PYTHONHASHSEED": "123", "PATH": "/usr/bin:/bin"}
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == _hash(a)


@pytest.mark.parametrize("label", ["hinf", "composite"])
def test_compiled_loop_equals_python_contract_path(label):
    sc = load_scenario(PAPER)
    sc = sc.__class__(
        sc.file.model_copy(update={"duration": 0.5}),
        sc.controllers,
        sc.disturbances,
        sc.source,
        sc.text,
    )
    fast, slow = run(sc, label), run(sc, label, force_python=True)
    assert _hash(fast) == _hash(slow)
    if label == "composite":
        np.testing.assert_array_equal(fast.dhat_body, slow.dhat_body)


def test_rotor_run_records_thrusts_within_limits_and_applied_torque():
    sc = load_scenario(PAPER.parent / "rotors_stand.toml")
    r = run(sc, "composite")
    assert r.completed and r.rotor_thrust is not None
    assert np.all(r.rotor_thrust >= 0) and np.all(r.rotor_thrust <= 4)
    inside = np.all((r.rotor_thrust > 0) & (r.rotor_thrust < 4), axis=1)
    assert inside.mean() > 0.9  # the initial tilt saturates a few steps; the rest is feasible
    np.testing.assert_allclose(r.rotor_thrust[inside].sum(axis=1), 0.74 * 9.81, rtol=1e-9)
    from quad_ctrl.sim.mixer import Mixer
    from quad_ctrl.vehicle.build import build_model

    alloc = Mixer.from_model(build_model("stand")).alloc
    # the commanded thrusts produce the commanded torque where the mixer is unsaturated
    np.testing.assert_allclose(
        r.rotor_thrust[inside] @ alloc[1:].T, r.torque_cmd_body[inside], atol=1e-12
    )
    # the applied torque is what MuJoCo's lagged rotors produced
    np.testing.assert_allclose(
        r.torque_body[1:], r.rotor_thrust_actual[1:] @ alloc[1:].T, atol=1e-12
    )
    assert r.metrics.saturation_counts is not None and r.metrics.time_saturated is not None


@pytest.mark.slow
@pytest.mark.parametrize("n_runs", [1, 2])
def test_a_healthy_run_of_300000_steps_is_not_taken_for_a_reset(n_runs):
    """MuJoCo's summed time drifts from i h by rounding alone (1e-9 s at 3e5 steps of 10 us).

    The reset check once compared within 1e-6 h and ended such runs, single and batched, as
    ``diverged`` after 281,895 steps of 10 us (t = 2.819 s); a reset moves time back by h or
    more, rounding by far less.
    """
    from quad_ctrl.sim.loop import run_loop

    sc = load_scenario(
        PAPER, overrides=["physics.timestep=1e-5", "control.period=1e-3", "duration=3.0"]
    )
    assert sc.n_steps == 300_000
    drift = abs(sum([1e-5] * 300_000) - 3.0)  # the running sum MuJoCo keeps (time += h)
    assert drift > 1e-6 * 1e-5  # beyond the old tolerance: the test would fail without the fix
    for r in run_loop([(sc, "hinf")] * n_runs):
        assert r.termination == "completed", r.message
