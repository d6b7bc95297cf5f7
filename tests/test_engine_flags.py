"""The engine settings the loop applies by itself (:mod:`quad_ctrl.sim.engine`) change nothing.

For every shipped scenario: each automatic setting whose condition holds steps the model bit for
bit as without it (qpos, qvel at every physics step, under varying controls and applied
wrenches), and the closed loop (single and batched) logs the same bits. A scenario with ground
keeps its contacts; a model with a passive force or a constraint keeps those stages, and
switching them off there would change the trajectory (the conditions are needed).
"""

from __future__ import annotations

import copy
import json

import mujoco
import numpy as np
import pytest
from conftest import SCENARIOS

from quad_ctrl import load_scenario
from quad_ctrl.scenario import Scenario, scenario_from_data
from quad_ctrl.sim import engine, setup
from quad_ctrl.sim.loop import run_loop
from quad_ctrl.sim.setup import model_kwargs, plant_models
from quad_ctrl.vehicle.build import build_model
from quad_ctrl.vehicle.quadmodel import QuadModel

NAMES = sorted(p.stem for p in SCENARIOS.glob("*.toml"))
_D = mujoco.mjtDisableBit


def _short(name: str, duration: float) -> Scenario:
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    raw = copy.deepcopy(sc.raw)
    raw["duration"] = duration
    return scenario_from_data(raw, sc.source)


def _plain_model(sc: Scenario) -> mujoco.MjModel:
    """The scenario's plant as :func:`build_model` compiles it: no engine setting applied."""
    return build_model(sc.file.vehicle.mount, **model_kwargs(sc))


def _trajectory(m: mujoco.MjModel, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, int]:
    """qpos and qvel (n, .) at every step from the hover keyframe; the most contacts seen.

    Controls around the keyframe's (every actuator, the unused ones too) and a random body
    wrench, redrawn every 20 steps; with a floor the perturbations are 10 times smaller and
    thrust and wrench end after 200 steps, so that the vehicle falls onto its gear.
    """
    rng = np.random.default_rng(seed)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
    q = QuadModel.from_model(m)
    floor = not m.opt.disableflags & int(_D.mjDSBL_CONTACT)
    amp = 0.05 if floor else 0.5
    ctrl0 = d.ctrl.copy()
    qpos, qvel, ncon = np.zeros((n, m.nq)), np.zeros((n, m.nv)), 0
    for i in range(n):
        if i % 20 == 0:
            d.ctrl[:] = ctrl0 * (1.0 + amp * rng.uniform(-1, 1, m.nu))
            d.ctrl[list(q.torque_ids)] = 0.04 * amp * rng.uniform(-1, 1, 3)
            d.xfrc_applied[q.body_id] = amp * np.concatenate(
                [0.6 * rng.uniform(-1, 1, 3), 0.02 * rng.uniform(-1, 1, 3)]
            )
            if i >= 200 and floor:
                d.ctrl[:] = 0.0
                d.xfrc_applied[:] = 0.0
        mujoco.mj_step(m, d)
        qpos[i], qvel[i] = d.qpos, d.qvel
        ncon = max(ncon, int(d.ncon))
    return qpos, qvel, ncon


def _bits_identical(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("name", NAMES)
def test_each_automatic_setting_steps_every_shipped_model_bit_for_bit(name: str) -> None:
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    plain = _plain_model(sc)
    loop_m = plant_models([sc], batched=False)[0][0]
    applied = engine.applied_settings(plain)
    assert applied, f"{name}: no setting applies"
    assert loop_m.opt.disableflags == plain.opt.disableflags | engine.automatic_bits(plain)
    ref = _trajectory(plain, 1500, seed=3)
    assert np.all(np.isfinite(ref[0])) and np.ptp(ref[1], axis=0).max() > 0.1  # it moved
    cases = [(s.name, s.bits) for s in engine.AUTOMATIC if s.name in applied]
    cases.append(("all", engine.automatic_bits(plain)))
    for what, bits in cases:
        m = copy.copy(plain)
        m.opt.disableflags |= bits
        got = _trajectory(m, 1500, seed=3)
        assert _bits_identical(got[0], ref[0]) and _bits_identical(got[1], ref[1]), (name, what)
        assert got[2] == ref[2], (name, what)  # the same contacts (none without a floor)


def test_every_shipped_scenario_gets_the_settings_its_model_allows() -> None:
    for name in NAMES:
        sc = load_scenario(SCENARIOS / f"{name}.toml")
        got = engine.applied_settings(_plain_model(sc))
        ground = bool(getattr(sc.file.vehicle, "ground", False))
        want = ["sensor", "passive"] if ground else ["sensor", "constraint", "passive"]
        assert got == want, name


def test_the_ground_scenario_keeps_its_contacts_and_lands_on_them() -> None:
    sc = load_scenario(SCENARIOS / "takeoff_landing.toml")
    m = plant_models([sc], batched=False)[0][0]
    assert not m.opt.disableflags & int(_D.mjDSBL_CONTACT | _D.mjDSBL_CONSTRAINT)
    qpos, _, ncon = _trajectory(m, 1500, seed=3)
    assert ncon >= 1  # the gear touched the floor
    # at rest on the gear, whose lowest point is 0.047 m below the body origin (docs/reference.md)
    assert 0.04 < qpos[-1, 2] < 0.055


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.slow
def test_the_closed_loop_logs_the_same_bits_with_and_without_the_settings(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    full = load_scenario(SCENARIOS / f"{name}.toml")
    sc = _short(name, max([0.4] + [f.t + 0.2 for f in full.file.faults]))  # past each fault
    labels = [c.label for c in sc.controllers]
    runs = [(sc, lab) for lab in labels[:2]]
    with_settings = run_loop(runs, record=True, batch=False)
    monkeypatch.setattr(setup, "configure_engine", lambda m: m)
    monkeypatch.setattr(setup, "_BASE_MODELS", {})
    without = run_loop(runs, record=True, batch=False)
    for a, b in zip(with_settings, without, strict=True):
        assert a.termination == b.termination
        assert a.log is not None and b.log is not None
        assert _bits_identical(a.log, b.log), (name, a.label)
        assert a.metrics == b.metrics


def test_a_batch_with_per_run_inertia_logs_the_same_bits(monkeypatch: pytest.MonkeyPatch) -> None:
    base = _short("gust", 0.3)
    runs = []
    for s in (0.8, 1.0, 1.2, 1.4):
        raw = copy.deepcopy(base.raw)
        raw.setdefault("plant", {})["inertia_scale"] = s
        runs.append((scenario_from_data(raw, base.source), "composite"))
    with_settings = run_loop(runs, record=True)
    monkeypatch.setattr(setup, "configure_engine", lambda m: m)
    monkeypatch.setattr(setup, "_BASE_MODELS", {})
    without = run_loop(runs, record=True)
    for a, b in zip(with_settings, without, strict=True):
        assert a.termination == b.termination == "completed"
        assert a.log is not None and b.log is not None and _bits_identical(a.log, b.log)


def _gust_plain() -> mujoco.MjModel:
    return _plain_model(load_scenario(SCENARIOS / "gust.toml"))


def test_a_passive_force_keeps_the_passive_stage_which_would_change_the_motion() -> None:
    for field, value in (("density", 1.225), ("viscosity", 1.8e-5), ("dof_damping", 1e-3)):
        m = _gust_plain()
        if field in ("density", "viscosity"):
            setattr(m.opt, field, value)
        else:
            getattr(m, field)[:] = value
        assert "passive" not in engine.applied_settings(m), field
        assert not engine.automatic_bits(m) & int(_D.mjDSBL_DAMPER | _D.mjDSBL_SPRING)
        forced = copy.copy(m)
        forced.opt.disableflags |= int(_D.mjDSBL_SPRING | _D.mjDSBL_DAMPER)
        a, b = _trajectory(m, 300, seed=1), _trajectory(forced, 300, seed=1)
        assert np.abs(a[1] - b[1]).max() > 1e-9, field  # the stage's force is real


def test_a_possible_constraint_keeps_the_constraint_stage_which_would_change_the_motion() -> None:
    m = _gust_plain()
    m.dof_frictionloss[:] = 0.05
    assert "constraint" not in engine.applied_settings(m)
    forced = copy.copy(m)
    forced.opt.disableflags |= int(_D.mjDSBL_CONSTRAINT)
    a, b = _trajectory(m, 300, seed=1), _trajectory(forced, 300, seed=1)
    assert np.abs(a[1] - b[1]).max() > 1e-6
    m2 = _gust_plain()
    m2.opt.disableflags &= ~int(_D.mjDSBL_CONTACT)  # contacts on: rows can exist
    assert "constraint" not in engine.applied_settings(m2)


def test_configure_engine_only_adds_bits_and_is_idempotent() -> None:
    m = _gust_plain()
    before = int(m.opt.disableflags)
    engine.configure_engine(m)
    once = int(m.opt.disableflags)
    engine.configure_engine(m)
    assert once & before == before and int(m.opt.disableflags) == once
    assert once == before | engine.automatic_bits(m)


@pytest.mark.parametrize("name", ["paper", "takeoff_landing"])
def test_summary_json_records_the_engine_settings_the_loop_stepped_with(
    name: str, tmp_path, capsys
) -> None:
    from quad_ctrl.cli import main

    out = tmp_path / name
    rc = main(["run", name, "--out", str(out), "--set", "duration=0.05"])
    assert rc == (1 if name == "takeoff_landing" else 0)  # 0.05 s: no touchdown, acceptance fails
    capsys.readouterr()
    got = json.loads((out / "summary.json").read_text())["engine"]
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    m = plant_models([sc], batched=False)[0][0]  # the model a single run steps
    ground = bool(getattr(sc.file.vehicle, "ground", False))
    assert got["disabled"] == (
        ["sensor", "passive"] if ground else ["sensor", "constraint", "passive"]
    )
    # the named bits are exactly the stepped model's disableflags, each named once
    assert len(set(got["disableflags"])) == len(got["disableflags"])
    assert sum(int(_D.__members__[b]) for b in got["disableflags"]) == int(m.opt.disableflags)
    assert ("mjDSBL_CONTACT" in got["disableflags"]) is not ground
    want_int = {"RK4": "mjINT_RK4", "Euler": "mjINT_EULER", "implicit": "mjINT_IMPLICIT",
                "implicitfast": "mjINT_IMPLICITFAST"}[sc.file.physics.integrator]  # fmt: skip
    assert got["integrator"] == want_int
    assert got["timestep_s"] == sc.file.physics.timestep == m.opt.timestep
    # what "sensor" means for a user's own read of the model: sensordata stays zero
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
    mujoco.mj_step(m, d)
    assert m.nsensordata > 0 and not np.any(d.sensordata)
