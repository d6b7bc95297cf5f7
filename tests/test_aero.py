"""The vehicle's drag in free flight, the gust's flapping on the air-relative velocity, MuJoCo's
fluid model as the drag of an external MJCF, and the accelerometer that sees all of it at its
lever arm; the complementary filter's gyro-bias estimate; noise given as a density."""

import math

import numpy as np
import pytest
from conftest import ROOT, SCRIPTED_ZERO, ScriptedController, scenario_text

from quad_ctrl import parse_scenario, run
from quad_ctrl.controllers import _kernels as K
from quad_ctrl.errors import ConfigError
from quad_ctrl.rotations import quat_to_matrix
from quad_ctrl.sim.setup import model_kwargs
from quad_ctrl.vehicle.build import build_model

H = 0.001
G = 9.81


def _free(
    extra="", vehicle="", duration=0.4, disturbances="", latency="one_step", mount="free",
    initial="",
):  # fmt: skip
    text = scenario_text(
        controllers=SCRIPTED_ZERO, disturbances=disturbances, duration=duration, seed=0,
        timestep=H, period=0.002, mount=mount, plant=vehicle, initial=initial,
        sections=f'[sensors]\nlatency = "{latency}"\n{extra}',
    )  # fmt: skip
    return parse_scenario(text)


@pytest.mark.slow
def test_free_fall_with_the_vehicles_drag_is_the_exact_discrete_solution():
    # no thrust (ideal torque actuation, zero torque), level: m v' = -m g - D_z v along z (0.4 s,
    # before the collision box meets the floor at z = 0). The
    # drag is evaluated from the state at each physics step and held over it (RK4 integrates a
    # constant force exactly): v_k = -(m g / D)(1 - (1 - D h / m)^k), to round-off; the
    # continuous solution -(m g / D)(1 - exp(-D t / m)) is within O(D h / m) = 2e-4 of it.
    sc = _free()
    assert sc.drag.mode == "vehicle" and sc.drag.coeff_body == (0.3, 0.3, 0.15)
    m, dz = 0.74, 0.15
    r = run(sc, "c")
    k = np.rint(r.t / H)
    v_exact = -(m * G / dz) * (1 - (1 - dz * H / m) ** k)
    np.testing.assert_allclose(r.vel_world[:, 2], v_exact, rtol=1e-9, atol=1e-12)
    v_cont = -(m * G / dz) * (1 - np.exp(-dz * r.t / m))
    np.testing.assert_allclose(r.vel_world[:, 2], v_cont, rtol=3e-4, atol=1e-12)
    assert -r.vel_world[-1, 2] < 0.975 * G * r.t[-1]  # 3 % slower than in vacuum after 0.4 s
    np.testing.assert_allclose(r.vel_world[:, :2], 0.0, atol=1e-15)
    # the accelerometer sees the drag: specific force -D_z v / m up the body z axis; with
    # latency 'none' the reading at step k is the motion over step k - 1, (v_k - v_(k-1)) / h + g
    sc = _free(latency="none")
    r = run(sc, "c")
    acc = np.array([o.accel_body[0] for o in ScriptedController.seen])
    k = np.rint(np.array([o.t for o in ScriptedController.seen]) / H)
    expect = -dz * (-(m * G / dz) * (1 - (1 - dz * H / m) ** (k - 1))) / m
    np.testing.assert_allclose(acc[1:, 2], expect[1:], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(acc[:, :2], 0.0, atol=1e-9)
    np.testing.assert_allclose(acc[0], [0.0, 0.0, G])  # the first: at rest before the run
    assert acc[-1, 2] > 0.7  # 0.76 m/s^2 at 3.9 m/s; a vacuum free fall would read 0


def test_drag_off_is_vacuum_bit_for_bit(tmp_path):
    off = run(_free(vehicle='drag = "off"'), "c")
    k = np.rint(off.t / H)
    np.testing.assert_allclose(off.vel_world[:, 2], -G * k * H, rtol=1e-12)
    # the same airframe from a file that declares no drag at all: the same numbers, bit for bit
    text = (ROOT / "models" / "quadrotor" / "quadrotor.xml").read_text()
    line = '<numeric name="quad_ctrl_drag_coefficient" data="0.3 0.3 0.15"/>'
    assert line in text
    path = tmp_path / "nodrag.xml"
    path.write_text(text.replace(line, ""))
    sc = _free(vehicle=f'model = "{path}"')
    assert sc.drag.mode == "off" and "vacuum" in sc.drag.notice
    bare = run(sc, "c")
    for name in ("vel_world", "pos_world", "quat_wxyz", "omega_body", "dist_body"):
        np.testing.assert_array_equal(getattr(bare, name), getattr(off, name))


PUSH = """
[[disturbances]]
type = "constant"
frame = "world"
value = [0.0, 0.0, 0.0]
force = [0.74, 0.0, 0.0]
"""
STILL_GUST = """
[[disturbances]]
type = "gust"
frame = "world"
speed = 5.0
t_start = 50.0
"""


def test_gust_flapping_acts_on_a_vehicle_moving_through_still_air():
    # pushed along +x by 1 m/s^2 with a gust entry whose wind never blows: the flapping moment
    # k_flap e_z x (0 - v) = k_flap (v_y, -v_x, 0) (world) acts on the vehicle's own motion
    r = run(_free(disturbances=PUSH + STILL_GUST, vehicle='drag = "off"'), "c")
    v = r.vel_world
    assert v[-1, 0] == pytest.approx(1.0 * r.t[-1], rel=1e-3)  # no drag: v_x = a t
    expect_world = 0.02 * np.column_stack([v[:, 1], -v[:, 0], np.zeros(len(v))])
    d_world = np.einsum("nij,nj->ni", quat_to_matrix(r.quat_wxyz), r.dist_body)
    np.testing.assert_allclose(d_world, expect_world, rtol=1e-9, atol=1e-15)
    assert abs(d_world[-1, 1]) > 0.007  # -0.008 N m at 0.4 m/s: nonzero, and it pitches the body
    assert r.omega_body[-1, 1] < -0.1
    # without the gust entry no flapping moment at all
    r0 = run(_free(disturbances=PUSH, vehicle='drag = "off"'), "c")
    np.testing.assert_array_equal(r0.dist_body, 0.0)


LEVER = """
<mujoco>
  <option timestep="0.001" gravity="0 0 -9.81" {fluid}/>
  <worldbody><body name="quad" pos="0 0 1"><freejoint/>
    <inertial pos="0 0 0" mass="0.5" diaginertia="0.003 0.004 0.005"/>
    <geom type="box" size="0.1 0.1 0.02" contype="0" conaffinity="0" mass="0"/>
    <site name="imu" pos="{imu}"/>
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
  <custom><numeric name="quad_ctrl_k_flap" data="0.01"/></custom>
</mujoco>
"""


@pytest.mark.parametrize("mount", ["free", "stand"])
def test_accelerometer_at_a_lever_arm_reads_the_centripetal_term(tmp_path, mount):
    # a torque-free spin w about the principal z axis, the imu at r = (0.05, 0.02, 0) from the
    # centre of mass: the specific force in body axes is omega x (omega x r) = -w^2 (r_x, r_y, 0)
    # plus gravity's reaction: 0 in free fall, (0, 0, g) on the stand (its pivot holds the CoM)
    path = tmp_path / "lever.xml"
    path.write_text(LEVER.format(fluid="", imu="0.05 0.02 0"))
    w = 20.0
    sc = _free(
        "",
        vehicle=f'model = "{path}"',
        mount=mount,
        duration=0.2,
        initial=f"omega_body = [0.0, 0.0, {w}]",
    )
    run(sc, "c")
    acc = np.array([o.accel_body[0] for o in ScriptedController.seen])[1:]
    gz = 0.0 if mount == "free" else G
    expect = np.array([-(w**2) * 0.05, -(w**2) * 0.02, gz])
    np.testing.assert_allclose(acc, np.tile(expect, (len(acc), 1)), rtol=1e-7, atol=1e-7)


def test_mjcf_fluid_is_the_drag_of_an_external_file_and_off_switches_it_off(tmp_path):
    path = tmp_path / "fluid.xml"
    path.write_text(LEVER.format(fluid='density="1.225" viscosity="1.8e-5"', imu="0 0 0"))
    sc = _free(vehicle=f'model = "{path}"', latency="none")
    d = sc.vehicle_summary()["drag"]
    assert d["mode"] == "mjcf_fluid" and d["mjcf_fluid"]["density"] == 1.225
    assert "fluid model" in sc.drag.notice
    assert build_model("free", **model_kwargs(sc)).opt.density == 1.225
    r = run(sc, "c")
    acc = np.array([o.accel_body[0] for o in ScriptedController.seen])
    # MuJoCo's fluid force slows the fall, and the accelerometer reads it (0 in a vacuum fall)
    assert -r.vel_world[-1, 2] < 0.99 * G * r.t[-1]
    f_fluid = (np.diff(r.vel_world[:, 2]) / 0.002 + G)[-1]
    assert f_fluid > 0.05 and acc[-1, 2] == pytest.approx(f_fluid, rel=0.05)
    off = _free(vehicle=f'model = "{path}"\ndrag = "off"')
    assert off.drag.mode == "off" and "switched off" in off.drag.notice
    assert build_model("free", **model_kwargs(off)).opt.density == 0.0
    r = run(off, "c")
    np.testing.assert_allclose(r.vel_world[:, 2], -G * r.t, rtol=1e-12)
    with pytest.raises(ConfigError, match=r"vehicle.drag: 'vehicle', but .* declares no drag"):
        _free(vehicle=f'model = "{path}"\ndrag = "vehicle"')
    with pytest.raises(ConfigError, match=r"vehicle.drag: 'mjcf_fluid' .* cannot fly a gust"):
        _free(vehicle=f'model = "{path}"', disturbances=STILL_GUST)
    with pytest.raises(ConfigError, match=r"'mjcf_fluid' needs a fluid"):
        _free(vehicle='drag = "mjcf_fluid"')


def test_mahony_bias_estimate_converges_to_the_true_bias_on_a_static_vehicle():
    # static vehicle, level, attitude sensor exact: the gyro reads only its bias. Linearised,
    # each axis is s^2 + k s + k k_bias: k = 2, k_bias = 0.5 gives (s + 1)^2, so after 20 s the
    # bias error is ~ (1 + t) e^-t |b| = 4e-8 |b| (far below the 1e-6 asked).
    b = np.array([0.01, -0.01, 0.005])
    q = np.array([1.0, 0.0, 0.0, 0.0])
    bias = np.zeros(3)
    dt = 0.002
    for _ in range(int(20.0 / dt)):
        K.cf_update(q, b.copy(), np.array([0, 0, G]), np.array([1.0, 0, 0, 0]), dt, 0.0, 2.0,
                    bias, 0.5)  # fmt: skip
    np.testing.assert_allclose(bias, b, atol=1e-6)
    assert 2 * math.acos(min(1.0, abs(q[0]))) < 1e-6  # and the attitude error is gone
    # without the integral the error stays at |b| / k per axis
    q, bias = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)
    for _ in range(int(20.0 / dt)):
        K.cf_update(q, b.copy(), np.array([0, 0, G]), np.array([1.0, 0, 0, 0]), dt, 0.0, 2.0,
                    bias, 0.0)  # fmt: skip
    np.testing.assert_array_equal(bias, 0.0)
    assert 2 * math.acos(min(1.0, abs(q[0]))) == pytest.approx(np.linalg.norm(b) / 2.0, rel=1e-3)


def _at_rest(sensors, period=0.002, duration=40.0):
    text = scenario_text(
        controllers=SCRIPTED_ZERO, duration=duration, seed=3, period=period,
        sections=f"[sensors]\n{sensors}",
    )  # fmt: skip
    return run(parse_scenario(text), "c")


@pytest.mark.parametrize("period", [0.002, 0.001])
@pytest.mark.slow
def test_noise_density_sets_the_per_sample_std_by_the_control_period(period):
    # white noise of density N sampled every T: std N / sqrt(T). n samples per axis: the sample
    # std has relative std 1 / sqrt(2 (n - 1)) (chi-square with n - 1 dof); 4 of those
    n_density = 1e-3  # rad/s/sqrt(Hz)
    r = _at_rest(f"gyro_noise_density = {n_density}", period=period, duration=10.0)
    n = len(r.t)
    tol = 4.0 / math.sqrt(2 * (n - 1))
    np.testing.assert_allclose(
        r.gyro_meas_body.std(axis=0, ddof=1), n_density / math.sqrt(period), rtol=tol
    )
    # the alias: the same std given per sample gives the same stream, bit for bit
    alias = _at_rest(f"gyro_noise_std = {n_density / math.sqrt(period)!r}", period=period,
                     duration=10.0)  # fmt: skip
    np.testing.assert_array_equal(alias.gyro_meas_body, r.gyro_meas_body)


def test_noise_density_and_its_alias_are_exclusive():
    with pytest.raises(ConfigError, match=r"sensors.accel_noise_density: give .* not both"):
        _free("accel_noise_density = 0.01\naccel_noise_std = 0.1")


def test_accelerometer_lever_arm_has_the_tangential_term_of_an_angular_acceleration(tmp_path):
    # on the stand from rest, a constant torque tau about the principal z axis: omega = alpha t,
    # alpha = tau / J_z; at r = (0.05, 0.02, 0) the specific force is alpha x r +
    # omega x (omega x r) + (0, 0, g) = (-alpha r_y - w^2 r_x, alpha r_x - w^2 r_y, g)
    path = tmp_path / "lever.xml"
    path.write_text(LEVER.format(fluid="", imu="0.05 0.02 0"))
    tau, jz = 0.01, 0.005
    text = scenario_text(
        controllers=f'[controllers.c]\ncontroller = "test_scripted"\ntorque = [0.0, 0.0, {tau}]',
        duration=0.2, seed=0, timestep=H, period=0.002, plant=f'model = "{path}"',
        sections='[sensors]\nlatency = "none"',
    )  # fmt: skip
    run(parse_scenario(text), "c")
    seen = ScriptedController.seen[1:]
    acc = np.array([o.accel_body[0] for o in seen])
    t = np.array([o.t for o in seen])
    alpha = tau / jz
    w = alpha * t
    expect = np.column_stack([-alpha * 0.02 - w**2 * 0.05, alpha * 0.05 - w**2 * 0.02, G + 0 * t])
    np.testing.assert_allclose(acc, expect, rtol=1e-7, atol=1e-7)
    assert np.all(np.abs(expect[:, 1]) > 0.09)  # the tangential term is in it (0.1 m/s^2)
