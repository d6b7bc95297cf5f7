"""Gains that carry over (bandwidth and damping), relative disturbances and payloads."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
import scipy.linalg
from conftest import scenario_text

from quad_ctrl.controllers.laws.lqr import lqr_gain
from quad_ctrl.errors import ConfigError
from quad_ctrl.scenario import scenario_from_data
from quad_ctrl.vehicle.build import build_model
from quad_ctrl.vehicle.inspection import inspect_vehicle
from quad_ctrl.vehicle.quadmodel import QuadModel


def _base(vehicle: object, controllers: str, disturbances: str = "") -> str:
    """1 s on the stand with rotors, on the vehicle file or name ``vehicle``."""
    return scenario_text(
        controllers=controllers, disturbances=disturbances, seed=0, period=0.002,
        actuation="rotors", plant=f'model = "{vehicle}"',
    )  # fmt: skip


def _sc(vehicle: str, extra: str):
    return scenario_from_data(tomllib.loads(_base(vehicle, extra)), "<test>")


def _ctrl(vehicle: str, table: str, label: str = "c"):
    sc = _sc(vehicle, f"[controllers.{label}]\n{table}")
    return sc.controller(label), sc


VEHICLES = ("quadrotor", "x2_class", "micro")


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_hinf_and_composite_gains_follow_the_largest_nominal_inertia(vehicle):
    j = np.asarray(inspect_vehicle(vehicle).inertia)
    wn, zeta = 7.0, 0.9
    c, _ = _ctrl(vehicle, f'controller = "composite"\nbandwidth = {wn}\ndamping = {zeta}\n'
                 'inertia_nominal = "vehicle"')  # fmt: skip
    p = c.params
    assert p.b == pytest.approx(j.max() * wn**2 / 2, rel=1e-12)
    assert p.a == pytest.approx(2 * zeta * wn * j.max(), rel=1e-12)
    assert p.lambda_ == pytest.approx(0.5 * wn)  # the stated default observer fraction
    np.testing.assert_allclose(p.inertia_nominal, j)
    # achieved per axis: the linearisation J theta'' = -2 b theta - a theta'
    for i, ax in enumerate("xyz"):
        a = c.tuning["achieved"][ax]
        assert a["bandwidth"] == pytest.approx(math.sqrt(2 * p.b / j[i]), rel=1e-12)
        assert a["damping"] == pytest.approx(p.a / (2 * math.sqrt(2 * p.b * j[i])), rel=1e-12)
    assert c.tuning["achieved"]["z"] == pytest.approx({"bandwidth": wn, "damping": zeta})


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_lqr_tuning_puts_the_closed_loop_poles_at_wn_and_zeta(vehicle):
    j = np.asarray(inspect_vehicle(vehicle).inertia)
    wn, zeta = 10.0, 0.9
    c, _ = _ctrl(vehicle, f'controller = "lqr"\nbandwidth = {wn}\ndamping = {zeta}')
    p = c.params
    np.testing.assert_allclose(p.q_att, np.asarray(p.r) * j**2 * wn**4, rtol=1e-12)
    np.testing.assert_allclose(p.q_rate, np.asarray(p.r) * j**2 * wn**2 * (4 * zeta**2 - 2),
                               rtol=1e-12)  # fmt: skip
    k = lqr_gain(p)
    np.testing.assert_allclose(np.diag(k[:, :3]), j * wn**2, rtol=1e-7)
    np.testing.assert_allclose(np.diag(k[:, 3:]), 2 * zeta * wn * j, rtol=1e-7)
    a = np.zeros((6, 6))
    a[:3, 3:] = np.eye(3)
    b = np.zeros((6, 3))
    b[3:, :] = np.diag(1 / j)
    poles = scipy.linalg.eigvals(a - b @ k)
    want = complex(-zeta * wn, wn * math.sqrt(1 - zeta**2))
    assert np.min(np.abs(poles - want)) < 1e-5 * wn
    assert np.allclose(np.abs(poles), wn, rtol=1e-7)


def test_lqr_refuses_damping_below_one_over_root_two():
    with pytest.raises(ConfigError, match=r"controllers\.c\.damping: lqr needs damping >= 1/sqrt"):
        _ctrl("micro", 'controller = "lqr"\nbandwidth = 10.0\ndamping = 0.6')


def test_pid_and_geometric_tuning():
    j = np.asarray(inspect_vehicle("x2_class").inertia)
    c, _ = _ctrl("x2_class", 'controller = "pid"\nbandwidth = 8.0\ndamping = 1.0')
    p = c.params
    np.testing.assert_allclose(p.kp, j * 64, rtol=1e-12)
    np.testing.assert_allclose(p.kd, 2 * 8 * j, rtol=1e-12)
    np.testing.assert_allclose(p.ki, 0.2 * 8 * j * 64, rtol=1e-12)
    assert p.i_limit == pytest.approx(j.max() * 64 * 0.2)
    assert all(c.tuning["achieved"][ax]["bandwidth"] == pytest.approx(8.0) for ax in "xyz")
    g, _ = _ctrl("x2_class", 'controller = "geometric"\nbandwidth = 8.0\ndamping = 1.0')
    assert g.params.k_R == pytest.approx(j.max() * 64)
    assert g.params.k_Omega == pytest.approx(16 * j.max())


def test_raw_gains_with_tuning_and_half_a_tuning_are_refused():
    with pytest.raises(ConfigError, match=r"give raw gains .* or bandwidth and damping"):
        _ctrl("micro", 'controller = "hinf"\nbandwidth = 7.0\ndamping = 0.9\na = 0.1')
    with pytest.raises(ConfigError, match="bandwidth and damping are given together"):
        _ctrl("micro", 'controller = "hinf"\nbandwidth = 7.0')
    with pytest.raises(ConfigError, match="only the composite law has an observer"):
        _ctrl(
            "micro", 'controller = "hinf"\nbandwidth = 7.0\ndamping = 0.9\nobserver_fraction = 1.0'
        )


def test_raw_gains_beyond_the_zoh_bound_are_refused_with_both_numbers():
    # the quadrotor's raw a = 0.1 on the 27 g micro: 2 J_x / a = 2 x 1.657e-5 / 0.1 = 0.33 ms
    with pytest.raises(ConfigError) as exc:
        _ctrl("micro", 'controller = "hinf"\na = 0.1\nb = 0.2')
    msg = str(exc.value)
    assert "controllers.c.a" in msg and "control.period = 0.002 s" in msg
    assert "2 J / a = 0.0003314 s" in msg and "vehicle micro" in msg
    _ctrl("quadrotor", 'controller = "hinf"\na = 0.1\nb = 0.2')  # 84 ms on the quadrotor: fine
    with pytest.raises(ConfigError, match=r"controllers.c.kd"):
        _ctrl("micro", 'controller = "pid"\nkp = [0.4, 0.4, 0.4]\nkd = [0.1, 0.1, 0.1]')


def test_nominal_and_rate_loop_inertia_default_to_the_vehicle_off_the_quadrotor():
    j = inspect_vehicle("x2_class").inertia
    c, sc = _ctrl("x2_class", 'controller = "hinf"\na = 0.5\nb = 0.5')
    np.testing.assert_allclose(c.params.inertia_nominal, j)
    np.testing.assert_allclose(sc.file.rate_loop.inertia, j)
    c, sc = _ctrl("quadrotor", 'controller = "hinf"\na = 0.1\nb = 0.2')
    assert c.params.inertia_nominal == (0.004, 0.004, 0.0084)  # the paper's, as before
    assert sc.file.rate_loop.inertia == (0.0042, 0.0042, 0.0084)
    sc = _sc("quadrotor", '[rate_loop]\ninertia = "vehicle"\n[controllers.hinf]\na = 0.1\nb = 0.2')
    np.testing.assert_allclose(sc.file.rate_loop.inertia, (0.0042, 0.0042, 0.0084))


def test_summary_records_the_raw_gains_and_the_tuning():
    _, sc = _ctrl("micro", 'controller = "hinf"\nbandwidth = 7.0\ndamping = 0.9')
    entry = sc.to_json()["controllers"]["c"]
    assert entry["a"] == pytest.approx(2 * 0.9 * 7 * 2.9261652e-5)
    assert entry["tuning"]["bandwidth"] == 7.0 and entry["tuning"]["inertia_source"] == "vehicle"
    assert set(entry["tuning"]["achieved"]) == {"x", "y", "z"}
    assert sc.vehicle_summary()["model"] == "micro"


# --------------------------------------------------------------------------------------------
# relative disturbances and payloads


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_scale_to_authority_makes_amplitudes_fractions_of_the_hover_authority(vehicle):
    sc = _sc(
        vehicle,
        """
[[disturbances]]
type = "exp_decay"
frame = "body"
amplitude = [0.3, 0.2, 0.1]
scale_to = "authority"
[controllers.composite]
bandwidth = 7.0
damping = 0.9
""",
    )
    auth = QuadModel.from_model(build_model("free", vehicle=vehicle)).authority()
    d = sc.disturbances[0]
    np.testing.assert_allclose(d.params.amplitude, np.array([0.3, 0.2, 0.1]) * auth, rtol=1e-9)
    assert d.relative["fractions"]["amplitude"] == [0.3, 0.2, 0.1]
    t = np.array([0.0])
    body, _ = sc.disturbance_tracks(t, np.random.default_rng(0))[:2]
    np.testing.assert_allclose(body[0], np.array([0.3, 0.2, 0.1]) * auth, rtol=1e-9)


def test_scale_to_is_refused_where_there_is_no_torque_amplitude():
    with pytest.raises(ConfigError, match=r"disturbances\[0\]\.scale_to: a 'impulse' disturbance"):
        _sc("micro", '[[disturbances]]\ntype = "impulse"\nframe = "body"\nimpulse = [0.1, 0, 0]\n'
            'scale_to = "authority"\n[controllers.hinf]\nbandwidth = 7.0\ndamping = 0.9')  # fmt: skip


@pytest.mark.parametrize(("vehicle", "k_flap"), [("quadrotor", 0.02), ("x2_class", 0.05),
                                                 ("micro", 0.000324)])  # fmt: skip
def test_gust_coefficients_come_from_the_vehicle(vehicle, k_flap):
    g = '[[disturbances]]\ntype = "gust"\nframe = "world"\nspeed = 6.0\n'
    sc = _sc(vehicle, g + "[controllers.hinf]\nbandwidth = 7.0\ndamping = 0.9")
    p = sc.disturbances[0].params
    assert p.k_flap == pytest.approx(k_flap)
    # the gust carries no drag of its own: the run flies the vehicle's declared D
    assert p.drag_coeff is None
    np.testing.assert_allclose(sc.drag.coeff_body, inspect_vehicle(vehicle).drag_coefficient)
    sc = _sc(vehicle, g + "k_flap = 0.01\n[controllers.hinf]\nbandwidth = 7.0\ndamping = 0.9")
    assert sc.disturbances[0].params.k_flap == 0.01


PLAIN = """
<mujoco>
  <worldbody><body name="quad" pos="0 0 1"><freejoint/>
    <inertial pos="0 0 0" mass="0.5" diaginertia="0.003 0.003 0.005"/>
    <site name="imu"/>
    <site name="s1" pos="0.1 -0.1 0"/><site name="s2" pos="0.1 0.1 0"/>
    <site name="s3" pos="-0.1 0.1 0"/><site name="s4" pos="-0.1 -0.1 0"/>
  </body></worldbody>
  <actuator>
    <motor name="rotor1" site="s1" gear="0 0 1 0 0 -0.015" ctrlrange="0 3"/>
    <motor name="rotor2" site="s2" gear="0 0 1 0 0 0.015" ctrlrange="0 3"/>
    <motor name="rotor3" site="s3" gear="0 0 1 0 0 -0.015" ctrlrange="0 3"/>
    <motor name="rotor4" site="s4" gear="0 0 1 0 0 0.015" ctrlrange="0 3"/>
  </actuator>
  <sensor><gyro name="gyro" site="imu"/><accelerometer name="accel" site="imu"/>
    <framequat name="quat" objtype="site" objname="imu"/></sensor>
</mujoco>
"""


def test_gust_on_a_vehicle_that_states_no_coefficients_is_refused(tmp_path):
    p = tmp_path / "plain.xml"
    p.write_text(PLAIN)
    text = _base(
        p, "[controllers.hinf]\nbandwidth = 7.0\ndamping = 0.9",
        disturbances='[[disturbances]]\ntype = "gust"\nframe = "world"\nspeed = 6.0',
    )  # fmt: skip
    with pytest.raises(ConfigError, match=r"states no k_flap .*'quad_ctrl_k_flap'"):
        scenario_from_data(tomllib.loads(text), "<test>")
    # with both coefficients given it flies; a file with default names needs no [vehicle.names]
    text = text.replace("speed = 6.0", "speed = 6.0\nk_flap = 0.01\ndrag_coeff = [0.2, 0.2, 0.1]")
    sc = scenario_from_data(tomllib.loads(text), "<test>")
    assert sc.vehicle_info.mass == pytest.approx(0.5) and sc.vehicle_info.k_flap is None


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_payload_mass_fraction_and_offset_in_arms(vehicle):
    info = inspect_vehicle(vehicle)
    sc = _sc(vehicle, "[plant]\npayload_mass_fraction = 0.2\npayload_offset = [0.25, 0.0, -0.12]"
             '\npayload_offset_unit = "arm"\n[controllers.hinf]\nbandwidth = 7.0\ndamping = 0.9')  # fmt: skip
    assert sc.file.plant.payload_mass == pytest.approx(0.2 * info.mass)
    np.testing.assert_allclose(sc.file.plant.payload_offset, np.array([0.25, 0, -0.12]) * info.arm)
    with pytest.raises(
        ConfigError, match=r"give plant.payload_mass or plant.payload_mass_fraction"
    ):
        _sc(vehicle, "[plant]\npayload_mass_fraction = 0.2\npayload_mass = 0.1\n"
            "[controllers.hinf]\nbandwidth = 7.0\ndamping = 0.9")  # fmt: skip


def test_the_five_realistic_scenarios_load_on_every_vehicle():
    from quad_ctrl.scenario import load_scenario

    for name in ("step_reference", "sensor_noise", "gust", "payload", "rotor_fault"):
        for vehicle in VEHICLES:
            sc = load_scenario(name, vehicle=vehicle)
            assert sc.vehicle_info.model == vehicle
            assert {c.label for c in sc.controllers} == {"hinf", "composite", "pid", "geometric",
                                                         "lqr"}  # fmt: skip
            for c in sc.controllers:
                np.testing.assert_allclose(c.tuning["inertia_nominal"], sc.vehicle_info.inertia)
