"""Realistic flight: rotor lag and delay, faults, prioritized mixer, sensors, estimator,
disturbance library, authority, acceptance, baselines, free flight."""

import dataclasses

import mujoco
import numpy as np
import pytest
import scipy.signal
from conftest import SCENARIOS, SCRIPTED_ZERO, scenario_text
from hypothesis import given, settings
from hypothesis import strategies as st

from quad_ctrl import load_scenario, parse_scenario, run
from quad_ctrl.controllers import _kernels as K
from quad_ctrl.controllers.base import Observation
from quad_ctrl.controllers.laws.geometric import GeometricController
from quad_ctrl.controllers.laws.hinf import HinfController
from quad_ctrl.controllers.laws.lqr import LQRController, lqr_gain, lqr_system
from quad_ctrl.disturbances.library import BandLimited, Chirp, Gust, Impulse
from quad_ctrl.sim.authority import authority_report, rotor_authority
from quad_ctrl.sim.mixer import Mixer
from quad_ctrl.studies.acceptance import evaluate
from quad_ctrl.vehicle.build import build_model
from quad_ctrl.vehicle.quadmodel import QuadModel

MIXER = Mixer.from_model(build_model("free", rotor_time_constant=0.0))


def _step_response(tc, delay, h=0.001, n=200):
    m = build_model("stand", rotor_time_constant=tc, rotor_delay=delay, timestep=h)
    d = mujoco.MjData(m)
    q = QuadModel.from_model(m)
    a = q.rotor_ids[0]
    d.ctrl[:] = 0.0
    d.act[:] = 0.0
    forces = []
    for _ in range(n):
        d.ctrl[a] = 2.0
        mujoco.mj_step(m, d)
        forces.append(d.actuator_force[a])
    return np.array(forces)


def test_motor_lag_time_constant_from_a_step():
    f = _step_response(0.02, 0.0)
    # force after k steps of a unit step into a first-order lag: 2 (1 - exp(-k h / tau))
    k63 = np.argmax(f >= 2.0 * (1 - np.exp(-1)))
    assert abs((k63 + 1) * 0.001 - 0.02) <= 0.0015  # within about one step
    tau_fit = -0.001 * np.arange(1, 101) / np.log(1 - f[:100] / 2.0)
    assert np.median(tau_fit) == pytest.approx(0.02, rel=0.05)


def test_transport_delay_in_steps():
    f0 = _step_response(0.0, 0.0, n=20)
    f3 = _step_response(0.0, 0.003, n=20)
    assert f0[0] == 2.0
    first = int(np.argmax(f3 > 0))
    assert first == 3 and np.all(f3[:3] == 0.0) and np.all(f3[3:] == 2.0)


def test_rotor_loss_is_applied_at_its_time():
    sc = load_scenario(SCENARIOS / "rotor_fault.toml")
    sc = dataclasses.replace(sc, file=sc.file.model_copy(update={"duration": 2.5}))
    r = run(sc, "pid")
    k = np.searchsorted(r.t, 2.0)
    before = r.rotor_thrust_actual[k - 5 : k, 0] / r.rotor_thrust[k - 6 : k - 1, 0]
    # after the fault the produced thrust settles to 70 % of a (lagged) command
    assert np.allclose(before, 1.0, atol=0.05)
    late = r.rotor_thrust_actual[-50:, 0] / r.rotor_thrust[-50:, 0]
    assert np.allclose(late, 0.7, atol=0.03)
    # the fault is scoped to the run: a fresh simulation is healthy again
    r2 = run(dataclasses.replace(sc, file=sc.file.model_copy(update={"duration": 1.0})), "pid")
    assert np.allclose(r2.rotor_thrust_actual[-20:, 0] / r2.rotor_thrust[-20:, 0], 1.0, atol=0.05)


@settings(max_examples=300, deadline=None)
@given(
    st.floats(allow_nan=False, allow_infinity=False),
    st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=3, max_size=3),
)
def test_prioritized_mixer_always_finite_within_limits(thrust, tau):
    f = np.empty(4)
    K.mix_prioritized(thrust, np.array(tau), MIXER.alloc_inv, MIXER.lo, MIXER.hi, f)
    assert np.all(np.isfinite(f)) and np.all(f >= MIXER.lo) and np.all(f <= MIXER.hi)


def test_prioritized_mixer_keeps_roll_pitch_before_yaw_and_thrust():
    f = np.empty(4)
    hover = 0.74 * 9.81
    # feasible: exact
    sat = K.mix_prioritized(
        hover, np.array([0.1, -0.05, 0.02]), MIXER.alloc_inv, MIXER.lo, MIXER.hi, f
    )
    assert not sat and np.allclose(MIXER.alloc @ f, [hover, 0.1, -0.05, 0.02], atol=1e-12)
    # roll/pitch feasible, yaw too large: roll and pitch met exactly, yaw reduced
    sat = K.mix_prioritized(
        hover, np.array([0.5, 0.3, 1.0]), MIXER.alloc_inv, MIXER.lo, MIXER.hi, f
    )
    w = MIXER.alloc @ f
    assert sat and np.allclose(w[1:3], [0.5, 0.3], atol=1e-12) and 0 <= w[3] < 1.0
    # clipping instead loses roll: the prioritized mixer is closer in roll/pitch
    fc, _ = MIXER.allocate(hover, [0.5, 0.3, 1.0])
    assert np.linalg.norm((MIXER.alloc @ fc)[1:3] - [0.5, 0.3]) > 1e-3
    # roll beyond authority at low thrust: thrust gives way (raised) so that roll is met
    sat = K.mix_prioritized(1.0, np.array([0.4, 0.0, 0.0]), MIXER.alloc_inv, MIXER.lo, MIXER.hi, f)
    w = MIXER.alloc @ f
    assert sat and w[1] == pytest.approx(0.4, abs=1e-12) and w[0] > 1.0


def test_authority_matches_closed_form_and_flags_the_paper_case():
    auth = rotor_authority(MIXER, 0.74 * 9.81)
    f_h = 0.74 * 9.81 / 4
    np.testing.assert_allclose(auth, [4 * f_h * 0.12, 4 * f_h * 0.12, 4 * f_h * 0.02], rtol=1e-6)
    sc = load_scenario(SCENARIOS / "paper.toml")
    assert authority_report(sc) is None  # ideal torque: no rotors to check
    rot = dataclasses.replace(
        sc,
        file=sc.file.model_copy(
            update={"vehicle": sc.file.vehicle.model_copy(update={"actuation": "rotors"})}
        ),
    )
    rep = authority_report(rot)
    assert rep["axes"]["x"]["ratio"] == pytest.approx(2.0 / (4 * f_h * 0.12), rel=1e-6)
    assert rep["axes"]["z"]["exceeded"] and rep["axes"]["z"]["ratio"] > 15


def _at_rest(extra, duration=40.0, seed=0):
    text = scenario_text(
        controllers=SCRIPTED_ZERO, duration=duration, seed=seed, period=0.002, sections=extra
    )
    return run(parse_scenario(text), "c")


@pytest.mark.slow
def test_sensor_noise_statistics_and_seeding():
    # at rest (no torque, no disturbance) every reading is its noise: the loop's seeded streams
    extra = (
        "[sensors]\ngyro_noise_std = 0.02\ngyro_bias = [0.01, 0.0, -0.02]\n"
        "attitude_noise_std = 0.003\naccel_noise_std = 0.1\n"
    )
    a, b = _at_rest(extra), _at_rest(extra)
    n = len(a.t)
    assert n == 20000 and np.all(np.abs(a.omega_body) < 1e-9)
    np.testing.assert_array_equal(a.gyro_meas_body, b.gyro_meas_body)
    g = a.gyro_meas_body
    np.testing.assert_allclose(g.mean(axis=0), [0.01, 0.0, -0.02], atol=4 * 0.02 / np.sqrt(n))
    np.testing.assert_allclose(g.std(axis=0), 0.02, rtol=0.03)
    # attitude noise: the measured quaternion is identity rotated by a white rotation vector
    v = 2.0 * a.quat_meas_wxyz[:, 1:] * np.sign(a.quat_meas_wxyz[:, :1])
    np.testing.assert_allclose(v.std(axis=0), 0.003, rtol=0.03)
    # the three streams are independent of each other
    assert abs(np.corrcoef(g[:, 0], v[:, 0])[0, 1]) < 4 / np.sqrt(n)
    other = _at_rest(extra, seed=1)
    assert not np.array_equal(a.gyro_meas_body, other.gyro_meas_body)


def _rotor_stand(rotors, duration=0.3, extra=""):
    text = scenario_text(
        controllers=SCRIPTED_ZERO, duration=duration, seed=0, physics='integrator = "RK4"',
        actuation="rotors", plant="collective_thrust = 4.0", sections=f"[rotors]\n{rotors}\n{extra}",
    )  # fmt: skip
    return run(parse_scenario(text), "c")


@pytest.mark.parametrize("integrator_tau", [0.02, 0.005])
def test_loop_motor_lag_is_the_exact_discrete_solution(integrator_tau):
    # hover (1 N per rotor) until t = 0.1 s, then a 2 N collective step: every rotor's force
    # follows f_i = e f_(i-1) + (1 - e) u with e = exp(-h / tau), under RK4 as under Euler
    tau, h = integrator_tau, 0.001
    text_fault = ""
    r = _rotor_stand(f"time_constant = {tau}", extra=text_fault)
    assert r.completed
    f = r.rotor_thrust_actual[:, 0]
    np.testing.assert_allclose(f, 1.0, atol=1e-12)  # the collective is constant: no transient
    # a scripted collective step through the thrust command of the rate test controller
    rs = _stand(
        f"[rotors]\ntime_constant = {tau}\n",
        'controller = "test_rate"\nthrust = 8.0',
        actuation="rotors",
        initial="",
        duration=0.2,
    )
    e = np.exp(-h / tau)
    cmd = rs.rotor_thrust[:, 0]  # the mixer's command, held over each 2 ms control period
    u = np.repeat(cmd, 2)[: 2 * len(cmd)]
    f_exact = np.empty_like(u)
    prev = 9.81 * 0.74 / 4  # the run starts from the hover force
    for i, ui in enumerate(u):
        prev = e * prev + (1 - e) * ui
        f_exact[i] = prev
    np.testing.assert_allclose(rs.rotor_thrust_actual[:, 0], f_exact[::2], rtol=0, atol=1e-9)


def test_loop_rotor_delay_is_whole_steps_before_the_lag():
    a = _stand("[rotors]\ntime_constant = 0.0\n", 'controller = "test_rate"\nthrust = 8.0',
               actuation="rotors", initial="", duration=0.1)  # fmt: skip
    b = _stand("[rotors]\ntime_constant = 0.0\ndelay = 0.004\n",
               'controller = "test_rate"\nthrust = 8.0', actuation="rotors", initial="",
               duration=0.1)  # fmt: skip
    hover = 9.81 * 0.74 / 4
    # 4 physics steps = 2 control rows later; before that the hover command
    np.testing.assert_allclose(b.rotor_thrust_actual[2:, 0], a.rotor_thrust_actual[:-2, 0])
    np.testing.assert_allclose(b.rotor_thrust_actual[:2, 0], hover)


def _noisy_stand(estimator, k_acc, k_att, bias=(0.02, -0.02, 0.01), k_bias=None):
    kb = "" if k_bias is None else f"k_bias = {k_bias}"
    text = scenario_text(
        controllers=(
            '[controllers.pd]\ncontroller = "hinf"\na = 0.02\nb = 0.01\n'
            "inertia_nominal = [0.0042, 0.0042, 0.0084]"
        ),
        disturbances=(
            '[[disturbances]]\ntype = "sinusoid"\nframe = "body"\n'
            "amplitude = [0.002, 0.002, 0.001]\nfrequency = 0.3"
        ),
        duration=20.0, seed=5, period=0.002, initial="euler_zyx = [0.3, 0.2, -0.2]",
        sections=(
            f"[sensors]\ngyro_noise_std = 0.01\ngyro_bias = {list(bias)}\n"
            f'attitude_noise_std = 0.02\naccel_noise_std = 0.05\nestimator = "{estimator}"\n'
            f"k_acc = {k_acc}\nk_att = {k_att}\n{kb}"
        ),
    )  # fmt: skip
    return run(parse_scenario(text), "pd")


def test_complementary_filter_beats_the_raw_sensor_and_tracks_attitude():
    from quad_ctrl.rotations import geodesic_angle

    raw = _noisy_stand("none", 0.0, 0.0)
    cf = _noisy_stand("complementary", 1.0, 0.5, k_bias=0.0)  # no bias estimate
    late = raw.t > 10.0
    e_meas = geodesic_angle(raw.quat_meas_wxyz[late], raw.quat_wxyz[late])
    e_est = geodesic_angle(cf.quat_est_wxyz[late], cf.quat_wxyz[late])
    # sensor noise 0.02 rad per axis: its geodesic error has rms ~ 0.02 sqrt(3)
    assert np.sqrt(np.mean(e_meas**2)) == pytest.approx(0.02 * np.sqrt(3), rel=0.1)
    # the filter averages the noise away ...
    assert np.std(e_est) < 0.3 * np.sqrt(np.mean(e_meas**2))
    # ... and keeps the steady offset of a biased gyro, e = b / k per axis: roll and pitch are
    # corrected by k_acc + k_att = 1.5, yaw by k_att = 0.5
    offset = np.linalg.norm([0.02 / 1.5, 0.02 / 1.5, 0.01 / 0.5])
    assert np.mean(e_est) == pytest.approx(offset, rel=0.15)
    # ... which the default gyro-bias estimate (Mahony's integral, k_bias = 0.5 1/s) removes:
    # measured 0.0010 rad, the noise floor, against the 0.027 rad offset
    cfb = _noisy_stand("complementary", 1.0, 0.5)
    eb = geodesic_angle(cfb.quat_est_wxyz[late], cfb.quat_wxyz[late])
    assert np.mean(eb) < 0.1 * offset
    # without bias the filter error is far smaller
    cf0 = _noisy_stand("complementary", 1.0, 0.5, bias=(0.0, 0.0, 0.0))
    e0 = geodesic_angle(cf0.quat_est_wxyz[late], cf0.quat_wxyz[late])
    assert np.sqrt(np.mean(e0**2)) < 0.01


def test_impulse_carries_its_angular_impulse():
    imp = Impulse(
        Impulse.Params.model_validate(
            {
                "type": "impulse",
                "frame": "body",
                "impulse": (0.01, 0.0, -0.02),
                "width": 0.02,
                "t_start": 1.0,
            }
        )
    )
    t = np.arange(3000) * 0.001
    np.testing.assert_allclose(imp.torque(t).sum(axis=0) * 0.001, [0.01, 0.0, -0.02], rtol=1e-9)


def test_chirp_frequency_sweeps_linearly():
    ch = Chirp(
        Chirp.Params.model_validate(
            {
                "type": "chirp",
                "frame": "body",
                "amplitude": (1.0, 0.0, 0.0),
                "f0": 1.0,
                "f1": 5.0,
                "sweep_time": 4.0,
            }
        )
    )
    t = np.arange(4000) * 0.001
    x = ch.torque(t)[:, 0]
    inst = np.diff(np.unwrap(np.angle(scipy.signal.hilbert(x)))) / (2 * np.pi * 0.001)
    mid = slice(300, 3000)  # away from the Hilbert transform's edge effects
    np.testing.assert_allclose(inst[mid], 1.0 + t[1:][mid], atol=0.15)


@pytest.mark.slow
def test_band_limited_std_spectrum_and_seed():
    p = BandLimited.Params.model_validate(
        {"type": "band_limited", "frame": "body", "std": (0.05, 0.1, 0.0), "cutoff": 5.0}
    )
    a, b = BandLimited(p), BandLimited(p)
    a.reset(np.random.default_rng(1))
    b.reset(np.random.default_rng(1))
    t = np.arange(200_000) * 0.001
    x = a.torque(t)
    np.testing.assert_array_equal(x, b.torque(t))
    np.testing.assert_allclose(x[:, :2].std(axis=0), [0.05, 0.1], rtol=0.05)
    f, pxx = scipy.signal.welch(x[:, 1], fs=1000.0, nperseg=8192)
    assert pxx[f > 6.0].sum() < 1e-3 * pxx.sum()


def test_gust_torque_follows_its_stated_mapping():
    g = Gust(
        Gust.Params.model_validate(
            {
                "type": "gust",
                "frame": "world",
                "speed": 6.0,
                "direction": (1.0, 0.0, 0.0),
                "duration": 1.0,
            }
        )
    )
    t = np.arange(1500) * 0.001
    tau = g.torque(t)
    v = g.airspeed(t)
    np.testing.assert_allclose(tau, 0.02 * np.cross([0, 0, 1.0], v), atol=1e-15)
    assert tau[:, 1].max() == pytest.approx(0.02 * 6.0, rel=1e-4) and np.all(tau[1000:] == 0)


def test_payload_changes_mass_and_centre_of_mass_in_the_model():
    m = build_model("stand", payload_mass=0.15, payload_offset=(0.04, 0.0, -0.02))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    q = QuadModel.from_model(m)
    assert m.body_subtreemass[q.body_id] == pytest.approx(0.89)
    com = d.subtree_com[q.body_id] - d.xpos[q.body_id]
    np.testing.assert_allclose(com, np.array([0.04, 0.0, -0.02]) * 0.15 / 0.89, atol=1e-12)


def test_lqr_gain_solves_the_riccati_equation_and_matches_closed_form():
    p = LQRController.Params.model_validate(
        {"q_att": (25.0, 30.0, 20.0), "q_rate": (0.25, 0.5, 0.1), "r": (400.0, 300.0, 500.0)}
    )
    a, b, q, r = lqr_system(p)
    import scipy.linalg

    pm = scipy.linalg.solve_continuous_are(a, b, q, r)
    resid = a.T @ pm + pm @ a - pm @ b @ np.linalg.solve(r, b.T) @ pm + q
    assert np.max(np.abs(resid)) < 1e-9
    k = lqr_gain(p)
    j = np.array(p.inertia_nominal)
    for i in range(
        3
    ):  # double integrator J theta'' = u: k1 = sqrt(q1/r), k2 = sqrt((2 J sqrt(q1 r) + q2)/r)
        q1, q2, ri = p.q_att[i], p.q_rate[i], p.r[i]
        assert k[i, i] == pytest.approx(np.sqrt(q1 / ri), rel=1e-8)
        assert k[i, 3 + i] == pytest.approx(
            np.sqrt((2 * j[i] * np.sqrt(q1 * ri) + q2) / ri), rel=1e-8
        )
        poles_expected = np.roots([j[i], k[i, 3 + i], k[i, i]])
        poles = np.linalg.eigvals((a - b @ k)[np.ix_([i, 3 + i], [i, 3 + i])])
        np.testing.assert_allclose(
            np.sort_complex(poles), np.sort_complex(poles_expected), rtol=1e-8
        )
    assert np.all(np.linalg.eigvals(a - b @ k).real < 0)


def test_geometric_is_hinf_plus_the_gyroscopic_term():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(6, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    obs = Observation(
        rng.normal(size=(6, 3)),
        q,
        np.zeros((6, 3)),
        np.zeros((6, 3)),
        np.tile([1.0, 0, 0, 0], (6, 1)),
        0.002,
        0.0,
    )
    j = (0.0042, 0.0042, 0.0084)
    geo = GeometricController(
        GeometricController.Params.model_validate(
            {"k_R": 0.4, "k_Omega": 0.1, "inertia_nominal": j}
        ),
        dt=0.002,
        batch_size=6,
    )
    hin = HinfController(
        HinfController.Params.model_validate({"a": 0.1, "b": 0.2, "inertia_nominal": j}),
        dt=0.002,
        batch_size=6,
    )
    diff = geo.compute(obs).torque_body - hin.compute(obs).torque_body
    np.testing.assert_allclose(
        diff, np.cross(obs.gyro_body, obs.gyro_body * np.array(j)), atol=1e-14
    )


def test_free_flight_holds_altitude_and_acceptance_tells_good_from_bad():
    sc = load_scenario(SCENARIOS / "step_reference.toml")
    r = run(sc, "hinf")
    assert r.completed
    assert np.max(np.abs(r.pos_world[:, 2] - 1.0)) < 0.01
    good = evaluate(sc, r)
    assert all(c["pass"] for c in good.values())
    strict = dataclasses.replace(
        sc,
        file=sc.file.model_copy(
            update={"acceptance": sc.file.acceptance.model_copy(update={"max_settling_time": 0.2})}
        ),
    )
    bad = evaluate(strict, r)  # settling_time counts from the step at t = 1 s
    assert not bad["max_settling_time"]["pass"] and bad["max_settling_time"]["value"] > 0.2
    assert bad["max_overshoot"]["pass"] and bad["max_overshoot"]["value"] < 0.1
    # the rewritten criterion catches pid's overshoot of the step (the old max_att_err did not)
    p = run(sc, "pid")
    assert p.completed and not evaluate(sc, p)["max_overshoot"]["pass"]
    assert p.metrics.overshoot > 0.18


def test_composite_rejects_what_pd_laws_cannot():
    # payload: a constant gravity torque; rotor loss: a constant torque deficit. The NDO (and the
    # integral) remove them, the pure PD laws keep a steady error of torque / stiffness.
    for name in ("payload", "rotor_fault"):
        sc = load_scenario(SCENARIOS / f"{name}.toml")
        c, h = run(sc, "composite"), run(sc, "hinf")
        assert c.metrics.final_error < 0.01 < 0.1 < h.metrics.final_error


def _stand(
    extra, controller, duration=3.0, actuation="torque", initial="euler_zyx = [0.0, 0.2, 0.3]"
):
    text = scenario_text(
        controllers=f"[controllers.c]\n{controller}", duration=duration, seed=0, period=0.002,
        actuation=actuation, initial=initial, sections=extra,
    )  # fmt: skip
    return run(parse_scenario(text), "c")


def test_rate_interface_inner_loop_tracks_the_commanded_rates():
    r = _stand(
        "[rate_loop]\nk_rate = [30.0, 30.0, 30.0]\n", 'controller = "test_rate"\nk_att = 4.0'
    )
    assert r.completed and r.metrics.final_error < 1e-3
    # outer law rate = -4 e, inner loop omega' = k (rate - omega): e'' + k e' + 4 k e = 0 near the
    # reference. Its slow mode decays at l = (k - sqrt(k^2 - 16 k)) / 2 with omega = -l e, so
    # omega / rate_cmd -> l / 4 (= 1.188 for k = 30)
    from quad_ctrl.controllers.laws.attitude_error import error_rotvec

    lam = (30.0 - np.sqrt(900.0 - 16 * 30.0)) / 2
    late = (r.t > 0.5) & (r.t < 1.5)
    cmd = -4.0 * error_rotvec(r.quat_wxyz, r.quat_ref_wxyz)
    ratio = np.sum(r.omega_body[late] * cmd[late]) / np.sum(cmd[late] ** 2)
    assert ratio == pytest.approx(lam / 4.0, rel=0.02)


def test_commanded_collective_thrust_reaches_the_rotors():
    r = _stand("", 'controller = "test_rate"\nthrust = 8.0', actuation="rotors", initial="")
    inside = ~r.saturated
    np.testing.assert_allclose(r.thrust_collective, 8.0)
    np.testing.assert_allclose(r.rotor_thrust[inside].sum(axis=1), 8.0, rtol=1e-9)


def test_sensor_delay_in_steps():
    text = 'controller = "test_scripted"\ntorque = [0.001, 0.0, 0.0]'
    from conftest import ScriptedController

    r0 = _stand("", text, duration=0.05)
    g0 = np.array([o.gyro_body[0] for o in ScriptedController.seen])
    r3 = _stand("[sensors]\ndelay = 0.004\n", text, duration=0.05)
    g3 = np.array([o.gyro_body[0] for o in ScriptedController.seen])
    np.testing.assert_array_equal(r0.omega_body, r3.omega_body)  # same open-loop torque
    # 4 physics steps = 2 control periods later, and the first readings hold the initial state
    np.testing.assert_allclose(g3[2:], g0[:-2], atol=1e-15)
    np.testing.assert_allclose(g3[:2], np.tile(g0[0], (2, 1)), atol=1e-15)
