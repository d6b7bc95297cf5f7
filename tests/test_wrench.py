"""``actuation = "wrench"``: a Crazyflie-2-style vehicle driven by a body thrust and three moments.

The vehicle is a physics-only copy of the structure of MuJoCo Menagerie's
``bitcraze_crazyflie_2/cf2.xml`` (read from google-deepmind/mujoco_menagerie): a free body of
0.027 kg with diaginertia 2.3951e-5 2.3951e-5 3.2347e-5 kg m^2, a site ``actuation`` at the
origin and four motors on it, ``body_thrust`` (gear 0 0 1 0 0 0, ctrlrange 0 0.35) and
``x/y/z_moment`` (gear 0 0 0 -1 0 0 ..., ctrlrange -1e-5 1e-5). Menagerie's file has no IMU
sensors; the copy adds a gyro, an accelerometer and a framequat on a site, as the testbed needs.
"""

from __future__ import annotations

import copy
import json
import math
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import SCENARIOS, run_cli

from quad_ctrl import load_scenario
from quad_ctrl.batch import run_many
from quad_ctrl.errors import ConfigError
from quad_ctrl.scenario import scenario_from_data
from quad_ctrl.sim.mixer import Mixer
from quad_ctrl.studies.acceptance import evaluate_row
from quad_ctrl.vehicle.build import build_model
from quad_ctrl.vehicle.constants import WRENCH
from quad_ctrl.vehicle.quadmodel import QuadModel

#: Menagerie's moment ctrlrange (N m per unit ctrl with gear -1)
MENAGERIE_MOMENT = 'ctrlrange="-0.00001 0.00001"'

CF2 = """<mujoco model="cf2_physics_only">
  <option integrator="RK4"/>
  <compiler inertiafromgeom="false" autolimits="true"/>
  {custom}
  <worldbody>
    <body name="cf2" pos="0 0 0.1">
      <freejoint/>
      <inertial pos="0 0 0" mass="0.027" diaginertia="2.3951e-5 2.3951e-5 3.2347e-5"/>
      <site name="actuation" pos="0 0 0"/>
      <site name="imu" pos="0 0 0"/>
    </body>
  </worldbody>
  <actuator>
    <motor ctrlrange="0 0.35" gear="0 0 1 0 0 0" site="actuation" name="body_thrust"/>
    <motor {moment} gear="0 0 0 -1 0 0" site="actuation" name="x_moment"/>
    <motor {moment} gear="0 0 0 0 -1 0" site="actuation" name="y_moment"/>
    <motor {moment} gear="0 0 0 0 0 -1" site="actuation" name="z_moment"/>
  </actuator>
  <sensor>
    <gyro name="gyro" site="imu"/>
    <accelerometer name="accel" site="imu"/>
    <framequat name="quat" objtype="site" objname="imu"/>
  </sensor>
</mujoco>"""

#: the Crazyflie 2's rotor figures: arm 46 mm (Foerster 2015; the shipped micro's), yaw torque
#: per newton of thrust kM / kF = 7.94e-12 / 3.16e-10 m
ARM, YAW_K = 0.046, 7.94e-12 / 3.16e-10
FIGURES = (
    f'<custom><numeric name="quad_ctrl_arm" data="{ARM}"/>'
    f'<numeric name="quad_ctrl_yaw_coefficient" data="{YAW_K}"/></custom>'
)


def _menagerie(tmp_path: Path) -> Path:
    p = tmp_path / "cf2_menagerie_limits.xml"
    p.write_text(CF2.format(custom="", moment=MENAGERIE_MOMENT))
    return p


def _with_figures(tmp_path: Path) -> Path:
    """Moments without ctrlrange: their limits come from the file's arm and yaw figures."""
    p = tmp_path / "cf2_figures.xml"
    p.write_text(CF2.format(custom=FIGURES, moment=""))
    return p


def _step_reference(model: Path, mount: str, **extra) -> object:
    sc = load_scenario(SCENARIOS / "step_reference.toml")
    raw = copy.deepcopy(sc.raw)
    raw["vehicle"] = {"model": str(model), "mount": mount, "actuation": "wrench"}
    raw.pop("rotors")  # motor lag and command delay describe rotors: refused with a wrench
    if mount == "stand":
        raw.pop("altitude")
        raw["acceptance"].pop("max_altitude_error")
    for k, v in extra.items():
        raw[k] = v
    return scenario_from_data(raw, "<data>")


def test_the_reader_recognises_the_four_actuators_by_their_gear(tmp_path):
    q = QuadModel.from_model(build_model("free", vehicle=_menagerie(tmp_path)))
    m = q.model
    assert q.form == "wrench"
    assert [m.actuator(n).id for n in WRENCH] == list(q.rotor_ids)
    # the file's names in the role order thrust, moment x, y, z
    assert q.names["rotors"] == ["body_thrust", "x_moment", "y_moment", "z_moment"]
    np.testing.assert_array_equal(m.actuator("moment_x").gear, [0, 0, 0, -1, 0, 0])
    assert [lim[2] for lim in q.wrench_limits] == ["ctrlrange"] * 4
    # the hover keyframe holds m g on the thrust channel and nothing on the moments
    key = m.key("hover")
    assert key.ctrl[q.rotor_ids[0]] == pytest.approx(0.027 * 9.81, rel=1e-12)
    assert list(key.ctrl[list(q.rotor_ids[1:])]) == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("quat", [(1.0, 0.0, 0.0, 0.0), (0.9, 0.3, -0.2, 0.25)])
def test_the_mixers_wrench_is_what_mujoco_applies(tmp_path, quat):
    # Euler: mj_step's forces are those of the state it starts from (no intermediate stages)
    m = build_model("free", vehicle=_menagerie(tmp_path), integrator="Euler")
    q = QuadModel.from_model(m)
    mixer = Mixer.from_model(m)
    thrust, tau = 0.3, np.array([4e-6, -7e-6, 2.5e-6])  # within Menagerie's +-1e-5 N m
    f, sat = mixer.allocate(thrust, tau)
    assert not sat
    d = mujoco.MjData(m)
    qa = q.qpos_quat_adr
    d.qpos[qa : qa + 4] = np.asarray(quat) / np.linalg.norm(quat)
    d.ctrl[:] = 0.0
    d.ctrl[list(q.rotor_ids)] = f
    mujoco.mj_step(m, d)
    # independent: the thrust along the body z axis in the world, the torque in the body frame
    # (a free joint's rotational dofs are body-frame), as commanded
    r0 = np.empty(9)
    mujoco.mju_quat2Mat(r0, np.asarray(quat) / np.linalg.norm(quat))
    np.testing.assert_allclose(
        d.qfrc_actuator[0:3], r0.reshape(3, 3) @ [0.0, 0.0, thrust], rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(d.qfrc_actuator[3:6], tau, rtol=1e-12, atol=1e-20)
    np.testing.assert_allclose(d.actuator_force[list(q.rotor_ids)], f, rtol=0, atol=0)
    np.testing.assert_allclose(mixer.wrench(f), [thrust, *tau], rtol=1e-12, atol=1e-20)


def test_saturation_clips_each_channel_on_its_own(tmp_path):
    """A moment beyond its range is clipped to it; thrust and the other moments are met."""
    mixer = Mixer.from_model(build_model("free", vehicle=_menagerie(tmp_path)))
    f, sat = mixer.allocate(0.2, [3e-5, -2e-6, -4e-5])
    assert sat
    np.testing.assert_allclose(mixer.wrench(f), [0.2, 1e-5, -2e-6, -1e-5], rtol=1e-12)
    f, sat = mixer.allocate(0.5, [0.0, 0.0, 0.0])  # above the 0.35 N thrust ceiling
    assert sat and mixer.wrench(f)[0] == pytest.approx(0.35, rel=1e-12)


def test_moment_limits_from_the_files_figures_are_stated_in_the_summary(tmp_path):
    sc = _step_reference(_with_figures(tmp_path), "stand")
    v = sc.vehicle_summary()  # summary.json's vehicle block
    assert v["actuation_form"] == "wrench" and "rotor_layout" not in v
    w = {a["actuator"]: a for a in v["wrench_actuators"]}
    t_max = 0.35
    assert w["thrust"]["limit"] == [0.0, t_max] and w["thrust"]["limit_source"] == "ctrlrange"
    xy, z = math.sqrt(2.0) * ARM * t_max / 4.0, YAW_K * t_max / 2.0
    for name, lim in (("moment_x", xy), ("moment_y", xy), ("moment_z", z)):
        assert w[name]["limit"] == pytest.approx([-lim, lim], rel=1e-12)
        assert "T_max = 0.35 N" in w[name]["limit_source"]
    assert "quad_ctrl_arm = 0.046 m" in w["moment_x"]["limit_source"]
    # the torque authority at hover is those limits (independent channels)
    assert v["torque_authority_hover"] == pytest.approx([xy, xy, z], rel=1e-9)
    json.dumps(v)  # summary.json material


def test_a_moment_without_range_or_figures_is_refused_naming_the_numeric(tmp_path):
    p = tmp_path / "cf2_bare.xml"
    p.write_text(CF2.format(custom="", moment=""))
    with pytest.raises(ConfigError, match=r"x_moment.*quad_ctrl_arm"):
        build_model("free", vehicle=p)


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        ({"rotors": {"time_constant": 0.02}}, "rotors.time_constant"),
        ({"rotors": {"delay": 0.002}}, "rotors.delay"),
        ({"rotors": {"mixer": "clip"}}, "rotors.mixer"),
        ({"faults": [{"type": "rotor_loss", "rotor": 1, "effectiveness": 0.5, "t": 1.0}]},
         "faults"),
    ],
)  # fmt: skip
def test_per_rotor_features_are_refused_naming_the_key(tmp_path, edit, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")) as exc:
        _step_reference(_menagerie(tmp_path), "free", **edit)
    assert "wrench" in str(exc.value)


def test_actuation_and_the_files_form_must_agree(tmp_path):
    sc = load_scenario(SCENARIOS / "step_reference.toml")
    raw = copy.deepcopy(sc.raw)
    raw["vehicle"]["actuation"] = "wrench"
    raw.pop("rotors")
    with pytest.raises(ConfigError, match=r"vehicle\.actuation = 'wrench' needs .* four rotors"):
        scenario_from_data(raw, "<data>")
    raw = copy.deepcopy(sc.raw)
    raw["vehicle"]["model"] = str(_menagerie(tmp_path))
    with pytest.raises(ConfigError, match=r"vehicle\.actuation = 'rotors'.*actuation = 'wrench'"):
        scenario_from_data(raw, "<data>")


@pytest.mark.slow
def test_the_cli_refuses_a_rotor_key_with_exit_2_and_writes_nothing(tmp_path):
    _menagerie(tmp_path)
    text = (SCENARIOS / "step_reference.toml").read_text()
    text = text.replace('model = "quadrotor"', 'model = "cf2_menagerie_limits.xml"')
    text = text.replace('actuation = "rotors"', 'actuation = "wrench"')
    (tmp_path / "s.toml").write_text(text)  # keeps [rotors] delay = 0.002
    r = run_cli(
        [sys.executable, "-m", "quad_ctrl.cli", "run", "s.toml", "--out", "out"], cwd=tmp_path
    )
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("quad-ctrl: error: ") and "Traceback" not in r.stderr
    assert "s.toml" in r.stderr and "rotors.delay" in r.stderr and "0.002" in r.stderr
    assert not (tmp_path / "out").exists()


#: the laws that pass step_reference on the Crazyflie-2-style wrench vehicle; pid completes and
#: fails the 10 % overshoot limit here (0.252) as on every shipped vehicle (README: 0.239-0.246)
PASSING = ("hinf", "composite", "geometric", "lqr")


@pytest.mark.parametrize("mount", ["stand", "free"])
def test_step_reference_flies_on_the_stand_and_in_free_flight(tmp_path, mount):
    sc = _step_reference(_with_figures(tmp_path), mount)
    for label in (*PASSING, "pid"):
        row = run_many([sc], label)[0]
        assert row["termination"] == "completed", (label, row["message"])
        # the 10 deg roll step is reached: the final attitude is the reference's
        q = np.asarray(row["quat_final_wxyz"])
        roll = math.atan2(2 * (q[0] * q[1] + q[2] * q[3]), 1 - 2 * (q[1] ** 2 + q[2] ** 2))
        assert roll == pytest.approx(math.radians(10.0), abs=math.radians(0.5)), label
        assert row["time_saturated"] is not None  # the mixer's saturation is measured
        if label in PASSING:
            verdict = evaluate_row(sc.file.acceptance, row)
            assert verdict and all(c["pass"] for c in verdict.values()), (label, verdict)
    if mount == "free":
        assert set(evaluate_row(sc.file.acceptance, row)) >= {"max_altitude_error"}


@pytest.mark.parametrize("label", ["geometric", "pid"])
def test_batched_equals_single_bit_for_bit(tmp_path, label):
    p = _with_figures(tmp_path)
    runs = [
        _step_reference(p, "free", seed=s, plant={"inertia_scale": f})
        for s, f in ((0, 1.0), (1, 1.3), (2, 0.8))
    ]
    batched = run_many(runs, label)
    single = run_many(runs, label, batch=False)
    for b, s in zip(batched, single, strict=True):
        assert b["termination"] == s["termination"] == "completed"
        assert b["quat_final_wxyz"] == s["quat_final_wxyz"]
        for key in ("iae", "ise", "itae", "peak_error", "control_energy", "time_saturated"):
            assert b[key] == s[key], key
    assert len({r["iae"] for r in batched}) == len(batched)  # the plants differ


@pytest.mark.slow
def test_a_cli_run_states_the_wrench_and_its_limits_in_summary_json(tmp_path):
    _with_figures(tmp_path)
    text = (SCENARIOS / "step_reference.toml").read_text()
    text = text.replace('model = "quadrotor"', 'model = "cf2_figures.xml"')
    text = text.replace('actuation = "rotors"', 'actuation = "wrench"')
    text = text.replace("duration = 5.0", "duration = 1.5")
    text = text.replace("delay = 0.002", "").replace('mixer = "prioritized"', "")
    (tmp_path / "s.toml").write_text(text)
    r = run_cli([sys.executable, "-m", "quad_ctrl.cli", "run", "s.toml", "--controller", "geometric",
         "--out", "out"], cwd=tmp_path)  # fmt: skip
    assert r.returncode in (0, 1), r.stderr  # 1: a criterion of the 5 s file fails in 1.5 s
    assert "wrench form as read" in r.stderr and "thrust = 'body_thrust'" in r.stderr
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    v = s["vehicle"]
    assert v["actuation_form"] == "wrench"
    assert [a["file_actuator"] for a in v["wrench_actuators"]] == [
        "body_thrust", "x_moment", "y_moment", "z_moment"
    ]  # fmt: skip
    assert any("quad_ctrl_arm = 0.046 m" in a for a in v["added"])
    # the authority report and the saturation figures use the wrench's limits
    xy = math.sqrt(2.0) * ARM * 0.35 / 4.0
    assert s["authority"]["axes"]["x"]["authority"] == pytest.approx(xy, rel=1e-9)
    m = s["runs"]["geometric"]["metrics"]
    assert m["time_saturated"] is not None and len(m["saturation_counts"]) == 4
    header = (tmp_path / "out" / "geometric.csv").read_text().splitlines()[0].split(",")
    assert "f1" not in header and "saturated" not in header  # per-rotor columns: rotors only


def test_the_rl_environments_refuse_a_wrench_vehicle(tmp_path):
    """Their actions are torques or rotor thrusts: a wrench vehicle would fly without thrust."""
    import tomli_w

    from quad_ctrl.env import load
    from quad_ctrl.vector_env import AttitudeVecEnv

    sc = _step_reference(_with_figures(tmp_path), "free")
    path = tmp_path / "wrench.toml"
    path.write_text(tomli_w.dumps(json.loads(json.dumps(sc.raw))))
    with pytest.raises(ValueError, match="wrench"):
        load(str(path))
    with pytest.raises(ValueError, match="wrench"):
        AttitudeVecEnv(2, str(path))
