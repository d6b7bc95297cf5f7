"""Any quadrotor MJCF: the shipped vehicles, a user's own file, and every refusal."""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import run_cli, scenario_text

from quad_ctrl.errors import ConfigError
from quad_ctrl.paths import models_dir
from quad_ctrl.sim.mixer import Mixer
from quad_ctrl.vehicle.build import build_model
from quad_ctrl.vehicle.constants import ROTORS, SHIPPED_VEHICLES, TORQUES
from quad_ctrl.vehicle.inspection import inspect_vehicle
from quad_ctrl.vehicle.quadmodel import QuadModel
from quad_ctrl.vehicle.resolve import shipped_vehicles

# Published numbers each shipped model must carry (models/<name>/README.md gives the sources).
PUBLISHED = {
    "quadrotor": {"mass": 0.74, "inertia": (0.0042, 0.0042, 0.0084), "k": 0.02, "fmax": 4.0},
    # MuJoCo Menagerie's Skydio X2: 4 x 0.25 kg rotors + 0.325 kg body; gear 0.0201; 0..13 N
    "x2_class": {"mass": 1.325, "inertia": (0.0366517, 0.0254117, 0.060528), "k": 0.0201,
                 "fmax": 13.0},
    # Foerster 2015 (Crazyflie 2.0 system identification); k = kM / kF = 7.94e-12 / 3.16e-10
    "micro": {"mass": 0.027, "inertia": (1.6571710e-5, 1.6655602e-5, 2.9261652e-5),
              "k": 0.025127, "fmax": 0.091492681 + 0.067673604},
}  # fmt: skip
TAU_MJCF = {"quadrotor": 0.02, "x2_class": 0.03, "micro": 0.01875}


def test_three_vehicles_are_shipped_with_sources():
    assert tuple(shipped_vehicles()) == SHIPPED_VEHICLES == ("quadrotor", "x2_class", "micro")
    for name in SHIPPED_VEHICLES:
        d = models_dir() / name
        assert (d / f"{name}.xml").is_file() and (d / "scene.xml").is_file()
        readme = (d / "README.md").read_text()
        assert "source" in readme.lower()


@pytest.mark.parametrize("name", SHIPPED_VEHICLES)
def test_shipped_vehicle_numbers_come_from_the_compiled_model(name):
    pub = PUBLISHED[name]
    q = QuadModel.from_model(build_model("free", vehicle=name))
    assert q.mass == pytest.approx(pub["mass"], rel=1e-9)
    np.testing.assert_allclose(q.inertia, pub["inertia"], rtol=1e-6)
    np.testing.assert_allclose(np.abs(q.rotor_yaw_coefficient), pub["k"], rtol=1e-9)
    np.testing.assert_allclose(q.thrust_max, pub["fmax"], rtol=1e-4)
    np.testing.assert_allclose(q.thrust_min, 0.0)
    assert q.rotor_time_constant_mjcf == pytest.approx(TAU_MJCF[name])
    # allocation: rank 4, diagonal rotors (1, 3) and (2, 4) share a yaw sign, neighbours differ
    assert np.linalg.matrix_rank(q.allocation) == 4
    k = np.sign(q.rotor_yaw_coefficient)
    assert k[0] == k[2] and k[1] == k[3] and k[0] == -k[1]
    np.testing.assert_allclose(q.allocation, Mixer.from_model(q.model).alloc, atol=1e-15)
    # rotors counter-clockwise from front-right, as the quadrotor's
    p = q.rotor_pos_body[:, :2] - q.com_body[:2]
    assert p[0, 0] > 0 > p[0, 1] and p[1, 0] > 0 and p[1, 1] > 0 and p[2, 0] < 0 < p[2, 1]
    assert q.k_flap is not None and q.k_flap > 0 and q.drag_coefficient is not None


def test_micro_arm_is_foersters_46_mm():
    q = QuadModel.from_model(build_model("free", vehicle="micro"))
    np.testing.assert_allclose(np.linalg.norm(q.rotor_pos_body[:, :2], axis=1), 0.046, rtol=1e-6)


@pytest.mark.parametrize("name", SHIPPED_VEHICLES)
def test_hover_keyframe_is_an_equilibrium_with_the_imu_at_one_metre(name):
    m = build_model("free", vehicle=name)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
    mujoco.mj_forward(m, d)
    q = QuadModel.from_model(m)
    assert np.max(np.abs(d.qacc)) < 1e-9
    assert np.isclose(d.ctrl[list(q.rotor_ids)].sum(), q.hover_thrust(), rtol=1e-9)
    assert d.sensor("pos").data[2] == pytest.approx(1.0, abs=1e-12)
    for _ in range(500):
        mujoco.mj_step(m, d)
    assert abs(d.sensor("pos").data[2] - 1.0) < 1e-4 and np.all(d.warning.number == 0)


@pytest.mark.parametrize("name", SHIPPED_VEHICLES)
def test_stand_pivots_at_the_centre_of_mass(name):
    # tilted at rest on the stand with no thrust: gravity through the pivot makes no torque.
    # The x2_class's CoM is 5.4 cm above its body origin: a pivot at the origin would give
    # m g 0.054 sin(0.5) = 0.34 N m, an angular acceleration of ~10 rad/s^2.
    m = build_model("stand", vehicle=name)
    q = QuadModel.from_model(m)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
    d.qpos[q.qpos_quat_adr : q.qpos_quat_adr + 4] = [np.cos(0.25), np.sin(0.25), 0.0, 0.0]
    d.ctrl[:] = 0.0
    d.act[:] = 0.0
    mujoco.mj_forward(m, d)
    assert np.max(np.abs(d.qacc)) < 1e-9
    jnt = m.joint("stand")
    np.testing.assert_allclose(jnt.pos, q.com_body, atol=1e-12)
    if name == "x2_class":
        assert q.com_body[2] == pytest.approx(0.0539623, abs=1e-7)
        assert any("ball joint at the centre of mass" in a for a in q.added)


def test_x2_class_keeps_the_published_product_of_inertia():
    q = QuadModel.from_model(build_model("free", vehicle="x2_class"))
    assert q.inertia_full[0, 2] == pytest.approx(-0.0021, abs=1e-12)


def test_rotor_lag_override_keeps_the_files_own_time_constant():
    for name in SHIPPED_VEHICLES:
        q = QuadModel.from_model(build_model("free", vehicle=name, rotor_time_constant=0.0))
        assert q.rotor_time_constant == 0.0
        assert q.rotor_time_constant_mjcf == pytest.approx(TAU_MJCF[name])
        q5 = QuadModel.from_model(build_model("free", vehicle=name, rotor_time_constant=0.05))
        assert q5.rotor_time_constant == pytest.approx(0.05)


def test_summary_dict_and_sha256_of_the_model_text():
    q = QuadModel.from_model(build_model("free", vehicle="micro"))
    s = q.summary()
    assert set(s) == {"model", "sha256", "mass", "inertia", "added"}
    d = models_dir() / "micro"
    h = hashlib.sha256((d / "scene.xml").read_bytes() + (d / "micro.xml").read_bytes())
    assert s["sha256"] == h.hexdigest() and s["model"] == "micro"
    assert "pos sensor (framepos on site 'imu')" in s["added"]
    assert any("torque actuators" in a for a in s["added"])
    assert inspect_vehicle("micro").summary()["sha256"] == s["sha256"]


# --------------------------------------------------------------------------------------------
# a user's own file (an X2-like camera drone written here, with Menagerie-style names)

USER_XML = """
<mujoco model="user_x2">
  <compiler autolimits="true" meshdir="assets"/>
  <default>
    <default class="v"><geom mass="0"/><motor ctrlrange="0 13"/>
      <default class="visual"><geom group="2" type="mesh" contype="0" conaffinity="0"/></default>
    </default>
  </default>
  <asset><mesh class="v" file="hull.obj"/></asset>
  <worldbody>
    <body name="x2" pos="0 0 0.1" childclass="v">
      <freejoint/>
      <site name="imu" pos="0 0 .02"/>
      <geom mesh="hull" class="visual"/>
      <geom type="ellipsoid" size=".13 .13 .01" pos="-.14 -.18 .05" mass=".25"/>
      <geom type="ellipsoid" size=".13 .13 .01" pos="-.14 .18 .05" mass=".25"/>
      <geom type="ellipsoid" size=".13 .13 .01" pos=".14 .18 .08" mass=".25"/>
      <geom type="ellipsoid" size=".13 .13 .01" pos=".14 -.18 .08" mass=".25"/>
      <geom type="ellipsoid" size=".16 .04 .02" pos="0 0 .02" mass=".325"/>
      <site name="thrust1" pos="-.14 -.18 .05"/>
      <site name="thrust2" pos="-.14 .18 .05"/>
      <site name="thrust3" pos=".14 .18 .08"/>
      <site name="thrust4" pos=".14 -.18 .08"/>
    </body>
  </worldbody>
  <actuator>
    <motor class="v" name="thrust1" site="thrust1" gear="0 0 1 0 0 {k1}"/>
    <motor class="v" name="thrust2" site="thrust2" gear="0 0 1 0 0 {k2}"/>
    <motor class="v" name="thrust3" site="thrust3" gear="0 0 1 0 0 {k3}"/>
    <motor class="v" name="thrust4" site="thrust4" gear="0 0 1 0 0 {k4}"/>
  </actuator>
  <sensor>
    <gyro name="body_gyro" site="imu"/>
    <accelerometer name="body_linacc" site="imu"/>
    <framequat name="body_quat" objtype="site" objname="imu"/>
  </sensor>
  <keyframe><key name="hover" qpos="0 0 .3 1 0 0 0" ctrl="3.25 3.25 3.25 3.25"/></keyframe>
</mujoco>
"""
GOOD_SIGNS = {"k1": "-.0201", "k2": ".0201", "k3": "-.0201", "k4": ".0201"}
# Menagerie's old mistake: the two right-hand rotors (1 and 4) share a sign: rank 3
BAD_SIGNS = {"k1": "-.0201", "k2": ".0201", "k3": ".0201", "k4": "-.0201"}
NAMES = {
    "body": "x2",
    "rotors": ["thrust4", "thrust3", "thrust2", "thrust1"],
    "gyro": "body_gyro",
    "accel": "body_linacc",
    "quat": "body_quat",
}


def _user(tmp_path: Path, signs=GOOD_SIGNS, xml: str = USER_XML) -> Path:
    p = tmp_path / "user_x2.xml"
    p.write_text(xml.format(**signs))
    return p


def test_a_users_file_flies_with_names_and_gets_what_it_lacks(tmp_path):
    p = _user(tmp_path)
    q = QuadModel.from_model(build_model("stand", vehicle=p, names=NAMES))
    m = q.model
    # canonical names in the compiled model; the body keeps its own
    assert [m.actuator(n).id for n in ROTORS] == list(q.rotor_ids)
    assert all(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) >= 0 for n in TORQUES)
    for s in ("gyro", "accel", "quat", "pos", "vel"):
        assert m.sensor(s).id >= 0
    assert q.body_name == "x2" and q.names["rotors"] == NAMES["rotors"]
    assert q.mass == pytest.approx(1.325)
    np.testing.assert_allclose(q.com_body, [0, 0, 0.0539623], atol=1e-7)
    np.testing.assert_allclose(m.joint("stand").pos, q.com_body, atol=1e-12)
    for part in ("pos sensor", "vel sensor", "torque actuators", "stand", "track camera"):
        assert any(part in a for a in q.added), part
    # the missing mesh carries no mass: dropped with a warning, the inertia from the geoms
    assert any("hull.obj" in w and "missing" in w for w in q.warnings)
    np.testing.assert_allclose(q.inertia, PUBLISHED["x2_class"]["inertia"], rtol=1e-5)
    # rotor 1 of quad_ctrl is the file's thrust4 (front right)
    assert q.rotor_pos_body[0, 0] > 0 > q.rotor_pos_body[0, 1]
    assert q.sha256 == hashlib.sha256(p.read_bytes()).hexdigest()
    # ideal torques act about the body axes at the CoM: a unit x torque gives J^-1 [1, 0, 0]
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
    d.ctrl[:] = 0.0
    d.ctrl[q.torque_ids[0]] = 1.0
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.qacc[q.qvel_rot_adr : q.qvel_rot_adr + 3],
                               np.linalg.solve(q.inertia_full, [1.0, 0, 0]), rtol=1e-9)  # fmt: skip


def _refused(tmp_path, match, names=None, signs=GOOD_SIGNS, xml=USER_XML):
    p = _user(tmp_path, signs, xml)
    with pytest.raises(ConfigError, match=match) as exc:
        build_model("free", vehicle=p, names=NAMES if names is None else names)
    assert str(p) in str(exc.value)
    return str(exc.value)


def test_rank_three_allocation_is_refused_naming_signs_and_the_fix(tmp_path):
    names = {**NAMES, "rotors": ["thrust1", "thrust2", "thrust3", "thrust4"]}
    msg = _refused(tmp_path, "rank 3 < 4", names=names, signs=BAD_SIGNS)
    assert "thrust1 at (-0.14, -0.18) yaw gear -0.0201" in msg
    assert "diagonal rotors sharing a yaw-gear sign" in msg
    assert "thrust1+thrust3 differ" in msg


def test_misnamed_sensor_names_the_key_and_the_files_sensors(tmp_path):
    msg = _refused(tmp_path, "gyro sensor 'imu_gyro'", names={**NAMES, "gyro": "imu_gyro"})
    assert "[vehicle.names] gyro" in msg and "'body_gyro'" in msg


def test_default_names_absent_lists_the_files_actuators(tmp_path):
    msg = _refused(tmp_path, "no rotor actuator named 'rotor1'", names={})
    assert "[vehicle.names] rotors" in msg and "'thrust1'" in msg and "'thrust4'" in msg


def test_misnamed_rotor_and_body(tmp_path):
    _refused(tmp_path, "actuator 'prop1' \\(rotor 1 of \\[vehicle.names\\] rotors\\) not found",
             names={**NAMES, "rotors": ["prop1", "thrust3", "thrust2", "thrust1"]})  # fmt: skip
    _refused(tmp_path, "body 'drone' \\(\\[vehicle.names\\] body\\) not found; free bodies in "
             "the file: 'x2'", names={**NAMES, "body": "drone"})  # fmt: skip


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (('<freejoint name="root"/>', ""), "no free-floating body"),
        (('ctrlrange="0 13"', 'ctrlrange="-13 13"'), "allows negative thrust"),
        (('gear="0 0 1 0 0 {k1}"', 'gear="1 0 0 0 0 0"'), "is not a thrust along the site's z"),
        (('<motor class="v" name="thrust1" site="thrust1"', '<motor class="v" name="thrust1" '
          'joint="root"'), "transmission is not a site"),
        (("</worldbody>", '<body name="door"><joint name="hinge"/><geom size=".1"/></body>'
          "</worldbody>"), "joints besides the free joint"),
        (('mass=".325"/>', 'mass=".325"/><geom mesh="hull" type="mesh" mass="0.1"/>'),
         "takes its mass and inertia from it"),
    ],
)  # fmt: skip
def test_refused_files(tmp_path, edit, match):
    xml = USER_XML.replace("<freejoint/>", '<freejoint name="root"/>').replace(*edit)
    _refused(tmp_path, match, xml=xml)


def test_four_rotors_needed_and_six_refused(tmp_path):
    six = USER_XML.replace(
        "</actuator>",
        '<motor class="v" name="thrust5" site="thrust1" gear="0 0 1 0 0 .02"/>'
        '<motor class="v" name="thrust6" site="thrust2" gear="0 0 1 0 0 -.02"/></actuator>',
    )
    _refused(tmp_path, "has 6 thrust actuators .* exactly four rotors", names={}, xml=six)
    with pytest.raises(ConfigError, match="exactly four rotor actuators"):
        build_model("free", vehicle=_user(tmp_path), names={**NAMES, "rotors": ["thrust1"]})


def test_crazyflie_wrench_form_named_as_rotors_is_refused_naming_the_form(tmp_path):
    cf = tmp_path / "cf2_like.xml"
    cf.write_text("""
<mujoco>
  <worldbody><body name="cf2" pos="0 0 .1"><freejoint/>
    <inertial pos="0 0 0" mass="0.027" diaginertia="2.4e-5 2.4e-5 3.2e-5"/>
    <site name="actuation"/><site name="imu"/></body></worldbody>
  <actuator>
    <motor ctrlrange="0 0.35" gear="0 0 1 0 0 0" site="actuation" name="body_thrust"/>
    <motor ctrlrange="-1 1" gear="0 0 0 -0.00001 0 0" site="actuation" name="x_moment"/>
    <motor ctrlrange="-1 1" gear="0 0 0 0 -0.00001 0" site="actuation" name="y_moment"/>
    <motor ctrlrange="-1 1" gear="0 0 0 0 0 -0.00001" site="actuation" name="z_moment"/>
  </actuator>
  <sensor><gyro name="gyro" site="imu"/></sensor>
</mujoco>""")
    # the wrench form is read as such (actuation = "wrench", tests/test_wrench.py); named as
    # four rotors it is refused naming the form and the way to fly it
    rotors = {"rotors": ["body_thrust", "x_moment", "y_moment", "rotor4"]}
    with pytest.raises(ConfigError, match="'wrench' form of Menagerie's Crazyflie") as exc:
        build_model("free", vehicle=cf, names=rotors)
    assert "'micro'" in str(exc.value) and "actuation = 'wrench'" in str(exc.value)


def test_unparsable_and_missing_files(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ConfigError, match="not a valid MJCF file"):
        build_model("free", vehicle=bad)
    with pytest.raises(ConfigError, match="vehicle model file not found"):
        build_model("free", vehicle=tmp_path / "nope.xml")


# --------------------------------------------------------------------------------------------
# the command line


def _cli(args, cwd):
    return run_cli([sys.executable, "-m", "quad_ctrl.cli", *args], cwd=cwd)


@pytest.mark.slow
def test_list_json_has_vehicles(tmp_path):
    r = _cli(["list", "--json"], tmp_path)
    assert r.returncode == 0
    assert json.loads(r.stdout)["vehicles"] == ["quadrotor", "x2_class", "micro"]


def _short(model: str, names: str = "") -> str:
    """0.1 s with rotors on the vehicle file ``model``; ``names``: its [vehicle.names] table."""
    return scenario_text(
        controllers="[controllers.hinf]\nbandwidth = 7.0\ndamping = 0.9",
        duration=0.1, seed=0, name="short", period=0.002, actuation="rotors",
        plant=f'model = "{model}"\n{names}',
    )  # fmt: skip


@pytest.mark.slow
def test_cli_run_on_a_users_file_and_with_vehicle_override(tmp_path):
    p = _user(tmp_path)
    names = "[vehicle.names]\n" + "\n".join(f"{k} = {json.dumps(v)}" for k, v in NAMES.items())
    (tmp_path / "sc").mkdir()
    (tmp_path / "sc" / "s.toml").write_text(_short("../user_x2.xml", names))
    r = _cli(["run", "sc/s.toml", "--out", "out1"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "quad-ctrl: warning: vehicle" in r.stderr and "hull.obj is missing" in r.stderr
    s = json.loads((tmp_path / "out1" / "summary.json").read_text())
    assert set(s["vehicle"]) == {
        "model",
        "sha256",
        "mass",
        "inertia",
        "added",
        "rotor_layout",
        "drag",
    }
    # the rotor layout as read: which actuator got which index (also printed once)
    layout = s["vehicle"]["rotor_layout"]
    assert [r["actuator"] for r in layout] == NAMES["rotors"]
    assert [r["index"] for r in layout] == [1, 2, 3, 4]
    assert "rotor layout as read" in r.stderr and "rotor1 = 'thrust4'" in r.stderr
    # a file with no drag declared and no fluid: vacuum, said in the summary (no notice on the
    # stand, where the linear drag does not act)
    assert s["vehicle"]["drag"]["mode"] == "off" and "quad-ctrl: note" not in r.stderr
    assert s["vehicle"]["model"] == str(p) and s["vehicle"]["mass"] == pytest.approx(1.325)
    assert s["vehicle"]["sha256"] == hashlib.sha256(p.read_bytes()).hexdigest()
    tun = s["scenario"]["parsed"]["controllers"]["hinf"]
    jmax = max(s["vehicle"]["inertia"])
    assert tun["b"] == pytest.approx(jmax * 49 / 2) and tun["a"] == pytest.approx(
        2 * 0.9 * 7 * jmax
    )
    # the simulated plant is the vehicle's
    np.testing.assert_allclose(s["runs"]["hinf"]["plant_inertia"], s["vehicle"]["inertia"])
    # --vehicle (relative to the working directory) flies the same scenario on another vehicle
    r = _cli(["run", "sc/s.toml", "--vehicle", "micro", "--out", "out2"], tmp_path)
    assert r.returncode == 0, r.stderr
    s2 = json.loads((tmp_path / "out2" / "summary.json").read_text())
    assert s2["vehicle"]["model"] == "micro" and s2["vehicle"]["mass"] == pytest.approx(0.027)
    np.testing.assert_allclose(s2["runs"]["hinf"]["plant_inertia"], s2["vehicle"]["inertia"])


@pytest.mark.slow
def test_cli_refuses_a_bad_vehicle_with_exit_2_and_writes_nothing(tmp_path):
    _user(tmp_path, BAD_SIGNS)
    (tmp_path / "s.toml").write_text(
        _short("user_x2.xml").replace("damping = 0.9", 'damping = 0.9\ninertia_nominal = "vehicle"')
    )
    for extra in ([], ["--vehicle", "user_x2.xml"], ["--vehicle", "nope.xml"]):
        r = _cli(["run", "s.toml", "--out", "out", *extra], tmp_path)
        assert r.returncode == 2, r.stderr
        assert "Traceback" not in r.stderr and r.stderr.startswith("quad-ctrl: error: ")
        assert r.stderr.count("quad-ctrl: error: ") == 1  # the vehicle's error, no knock-on ones
        assert not (tmp_path / "out").exists()
    assert "--vehicle user_x2.xml" in r.stderr or "nope.xml" in r.stderr
