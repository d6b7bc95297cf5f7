"""The floor of ``[vehicle] ground = true``: ground effect, gear contact, take-off and landing."""

import json

import mujoco
import numpy as np
import pytest
from conftest import SCENARIOS, scenario_text

from quad_ctrl import load_scenario, run_scenario
from quad_ctrl.cli import main
from quad_ctrl.metrics import touchdown_speed
from quad_ctrl.rotations import quat_to_matrix
from quad_ctrl.sim.ground import GE_CAP_Z_OVER_R, TAKEOFF_CLEARANCE_M, ground_effect_factor
from quad_ctrl.vehicle.build import build_model
from quad_ctrl.vehicle.ground import FLOOR_GEOM, GEAR_GEOMS, gear_lowest_body

R_QUAD = 0.075  # m, the quadrotor's prop discs (models/quadrotor/quadrotor.xml prop1..4)


def _cheeseman_bennett(z: float, r: float) -> float:
    """T_IGE / T_OGE = 1 / (1 - (R / 4z)^2), written out again here (capped at z = R / 2)."""
    z = max(z, r / 2.0)
    return 1.0 / (1.0 - (r / (4.0 * z)) ** 2)


def test_factor_is_cheeseman_bennett_with_its_cap():
    for z in (0.05, 0.072, 0.1, 0.125, 0.3, 1.0, 10.0):
        assert ground_effect_factor(z, R_QUAD) == pytest.approx(
            _cheeseman_bennett(z, R_QUAD), 1e-15
        )
    assert ground_effect_factor(0.125, R_QUAD) == pytest.approx(1.0 / (1.0 - 0.15**2), 1e-15)
    # below R / 2 the factor stays at its value there, 4 / 3 (the formula diverges at R / 4)
    assert GE_CAP_Z_OVER_R == 0.5
    for z in (0.0, 0.01, R_QUAD / 4.0, R_QUAD / 2.0):
        assert ground_effect_factor(z, R_QUAD) == pytest.approx(4.0 / 3.0, 1e-15)
    assert ground_effect_factor(100.0, R_QUAD) - 1.0 < 1e-7  # out of ground effect


def _drop(model: mujoco.MjModel, z0: float, seconds: float = 1.0) -> list[int]:
    """Drop the vehicle level from z0 with no thrust; the contact count at every step."""
    d = mujoco.MjData(model)
    d.qpos[2] = z0
    d.ctrl[:] = 0.0
    counts = []
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, d)
        counts.append(int(d.ncon))
    return counts


@pytest.mark.parametrize("vehicle", ["quadrotor", "x2_class", "micro"])
def test_no_floor_and_no_contact_force_without_ground(vehicle):
    m = build_model("free", vehicle=vehicle)
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM) < 0
    # the shipped scene's floor plane is there (drawn), but contacts are off
    assert any(int(t) == mujoco.mjtGeom.mjGEOM_PLANE for t in m.geom_type)
    assert max(_drop(m, 0.2, 0.5)) == 0  # it falls through z = 0: nothing touches
    on = build_model("free", vehicle=vehicle, ground=True)
    assert max(_drop(on, 0.2, 0.5)) > 0  # the control: with the floor it lands


@pytest.mark.parametrize("vehicle", ["quadrotor", "x2_class", "micro"])
def test_with_ground_only_the_gear_touches_and_holds_the_weight(vehicle):
    m = build_model("free", vehicle=vehicle, ground=True)
    gear, rad = gear_lowest_body(m)
    rest = -(gear[0, 2] - rad)  # the body origin's height resting on the gear
    d = mujoco.MjData(m)
    d.qpos[2] = rest + 0.05
    for _ in range(int(2.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    floor = m.geom(FLOOR_GEOM).id
    gears = {m.geom(n).id for n in GEAR_GEOMS}
    pairs = {tuple(sorted((int(c.geom1), int(c.geom2)))) for c in d.contact[: d.ncon]}
    assert pairs == {tuple(sorted((floor, gi))) for gi in gears}  # the four feet, nothing else
    f = np.zeros(6)
    fz = 0.0
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, f)
        fz += f[0]  # normal force (the contact frame's x is the plane's normal)
    weight = float(m.body_subtreemass[1]) * 9.81
    assert fz == pytest.approx(weight, rel=1e-3)  # at rest the floor carries m g
    assert d.qpos[2] == pytest.approx(rest, abs=2e-3)  # soft contact: within 2 mm of the geometry
    # the gear has no mass: the vehicle's mass and inertia are the file's
    m0 = build_model("free", vehicle=vehicle)
    np.testing.assert_array_equal(m.body_mass, m0.body_mass[: m.nbody])
    np.testing.assert_array_equal(m.body_inertia, m0.body_inertia[: m.nbody])


def _hover_text(z: float, ground: bool) -> str:
    return scenario_text(
        controllers="[controllers.geometric]\nk_R = 0.4\nk_Omega = 0.1",
        duration=8.0, seed=0, name="hover_low", period=0.002, mount="free", actuation="rotors",
        plant=f"ground = {'true' if ground else 'false'}", initial=f"position = [0.0, 0.0, {z}]",
        sections=f'[reference]\ntype = "hover"\nposition = [0.0, 0.0, {z}]',
    )  # fmt: skip


def test_hover_at_0p1_m_needs_the_thrust_the_formula_predicts(tmp_path):
    """The loop's steady collective at 0.1 m is m g / factor(z_rotor), 2.3 % below m g."""
    (tmp_path / "g.toml").write_text(_hover_text(0.1, ground=True))
    sc = load_scenario(tmp_path / "g.toml")
    r = run_scenario(sc, ["geometric"])["geometric"]
    assert r.termination == "completed"
    late = r.t >= 5.0  # the z integral has converged (integral rate 0.8 1/s: e^-4 after 5 s)
    m = build_model("free")
    mg = float(m.body_subtreemass[1]) * float(np.linalg.norm(m.opt.gravity))
    z_rotor = float(np.mean(r.pos_world[late, 2])) + 0.025  # rotor sites 0.025 m above the CoM
    assert abs(z_rotor - 0.125) < 1e-3
    predicted = mg / _cheeseman_bennett(z_rotor, R_QUAD)
    collective = float(np.mean(np.sum(r.rotor_thrust[late], axis=1)))  # the mixer's command
    assert collective == pytest.approx(predicted, rel=1e-3)
    assert abs(collective - mg) / mg > 0.02  # and not m g: the effect is 10x the tolerance
    applied = float(np.mean(np.sum(r.rotor_thrust_actual[late], axis=1)))  # ground effect in
    assert applied == pytest.approx(mg, rel=1e-3)
    # the same hover without a floor needs m g
    (tmp_path / "n.toml").write_text(_hover_text(0.1, ground=False))
    r0 = run_scenario(load_scenario(tmp_path / "n.toml"), ["geometric"])["geometric"]
    assert float(np.mean(np.sum(r0.rotor_thrust[late], axis=1))) == pytest.approx(mg, rel=1e-3)


@pytest.mark.parametrize(
    ("lines", "key"),
    [
        ('mount = "stand"\nactuation = "rotors"\nground = true', "vehicle.ground"),
        ('mount = "free"\nactuation = "torque"\nground = true', "vehicle.ground"),
        ('mount = "free"\nactuation = "rotors"\nrotor_radius = 0.1', "vehicle.rotor_radius"),
    ],
)
def test_refused_with_exit_2_naming_the_key(tmp_path, capsys, lines, key):
    text = (SCENARIOS / "takeoff_landing.toml").read_text()
    a = text.index("\n[vehicle]\n") + 1
    b = text.index("\n[rotors]\n") + 1
    p = tmp_path / "bad.toml"
    p.write_text(text[:a] + "[vehicle]\n" + lines + "\n\n" + text[b:])
    assert main(["run", str(p), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert key in err and "Traceback" not in err
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_takeoff_landing_passes_for_geometric_and_pid(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "takeoff_landing", "--out", str(out), "--controller", "geometric"]
    assert main([*args, "--controller", "pid"]) == 0
    text = capsys.readouterr().out
    assert "FAIL" not in text and "max_touchdown_speed" in text
    summary = json.loads((out / "summary.json").read_text())
    sc = load_scenario(SCENARIOS / "takeoff_landing.toml")
    m = build_model("free", ground=True)
    gear, rad = gear_lowest_body(m)
    results = run_scenario(sc, ["geometric", "pid"])
    for label in ("geometric", "pid"):
        streamed = summary["runs"][label]["metrics"]["touchdown_speed"]
        assert 0.0 <= streamed <= sc.file.acceptance.max_touchdown_speed
        # the streamed figure is the numpy definition on the recorded states
        r = results[label]
        low = np.array(
            [
                np.min(p[2] + (quat_to_matrix(q) @ gear.T)[2]) - rad
                for p, q in zip(r.pos_world, r.quat_wxyz, strict=True)
            ]
        )
        assert low[0] == pytest.approx(0.0, abs=1e-3)  # it starts on its gear
        assert np.max(low) > 0.2  # it flew (0.3 m hover)
        assert low[-1] < 0.0  # and it landed
        assert touchdown_speed(low, r.vel_world[:, 2], TAKEOFF_CLEARANCE_M) == pytest.approx(
            streamed, abs=1e-12
        )
