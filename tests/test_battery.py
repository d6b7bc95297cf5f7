"""The flight battery of ``[battery]``: thrust ceiling vs charge, voltage sag, the CSV columns."""

import csv
import json
import math

import numpy as np
import pytest
from conftest import scenario_text

from quad_ctrl import load_scenario, run_scenario
from quad_ctrl.cli import main
from quad_ctrl.sim.battery import loaded_voltage, open_circuit_voltage

CELLS, CAPACITY_MAH, R_INT, EFF = 3, 20.0, 0.05, 0.5
R_ROTOR, RHO, T_MAX = 0.075, 1.225, 4.0  # quadrotor prop discs [m], ISA air, ctrlrange [N]


def _text(actuation: str = "rotors", battery: bool = True) -> str:
    pack = (
        f"""
[battery]
cells = {CELLS}
capacity = {CAPACITY_MAH}
internal_resistance = {R_INT}
initial_charge = 0.9
efficiency = {EFF}
"""
        if battery
        else ""
    )
    return scenario_text(
        controllers="[controllers.hinf]\na = 0.1\nb = 0.2", name="pack", seed=0,
        actuation=actuation, plant="collective_thrust = 20.0",
        sections=f"[rotors]\ntime_constant = 0.0\n{pack}",
    )  # fmt: skip


def test_voltage_models_are_the_documented_ones():
    for s in (0.0, 0.25, 0.5, 1.0):
        assert open_circuit_voltage(3.0, s) == pytest.approx(3 * (3.7 + 0.5 * s), abs=1e-14)
    # V = V_oc - I R with I = P / V: the larger root of V^2 - V_oc V + R P = 0 (numpy's roots)
    for v_oc, r, p in ((12.6, 0.15, 94.0), (11.1, 0.3, 90.0), (4.2, 0.05, 10.0)):
        root = max(np.roots([1.0, -v_oc, r * p]).real)
        v = loaded_voltage(v_oc, r, p)
        assert v == pytest.approx(root, rel=1e-12)
        assert v == pytest.approx(v_oc - (p / v) * r, rel=1e-12)
    assert loaded_voltage(10.0, 1.0, 100.0) == 5.0  # past the maximum power V_oc^2 / 4R


def test_thrust_ceiling_follows_the_charge_as_documented(tmp_path):
    """Rotors asked for more than they can give deliver T_max (V / V_full)^2, step by step."""
    (tmp_path / "s.toml").write_text(_text())
    r = run_scenario(load_scenario(tmp_path / "s.toml"), ["hinf"])["hinf"]
    assert r.termination == "completed"
    f, v, q = r.rotor_thrust_actual, r.battery_voltage, r.battery_charge
    assert np.mean(r.rotor_thrust[1:] > T_MAX - 1e-3) > 0.99  # commands at the range's top
    # the independent computation: from the charge and voltage after step k - 1 (one physics
    # step per row), the ceiling of step k, its induced power, voltage and charge after it
    k_ind = 1.0 / math.sqrt(2.0 * RHO * math.pi * R_ROTOR**2)
    h, v_full = 0.001, 4.2 * CELLS
    ceiling = T_MAX * (v[:-1] / v_full) ** 2
    expect = np.minimum(r.rotor_thrust[1:], ceiling[:, None])  # no lag: the command, capped
    np.testing.assert_allclose(f[1:], expect, rtol=1e-12)
    assert np.mean(f[1:] == ceiling[:, None]) > 0.99  # the ceiling binds
    p_el = np.sum(expect**1.5, axis=1) * k_ind / EFF
    v_oc = CELLS * (3.7 + 0.5 * q[:-1])
    v_next = (v_oc + np.sqrt(v_oc**2 - 4.0 * R_INT * p_el)) / 2.0
    np.testing.assert_allclose(v[1:], v_next, rtol=1e-12)
    np.testing.assert_allclose(
        q[1:], q[:-1] - (p_el / v_next) * h / (3.6 * CAPACITY_MAH), rtol=1e-9
    )
    # the discharge is visible: charge falls, and with it the ceiling
    assert q[0] < 0.9 and q[-1] < q[0] - 0.2
    assert ceiling[-1] < ceiling[100] - 0.1  # (the first ~100 steps ring: module docstring)
    assert np.all(np.diff(ceiling[200:]) < 0)


def test_csv_logs_voltage_and_charge_only_with_a_battery(tmp_path):
    for battery in (True, False):
        p = tmp_path / f"s{battery}.toml"
        p.write_text(_text(battery=battery))
        out = tmp_path / f"run{battery}"
        assert main(["run", str(p), "--out", str(out), "-q"]) == 0
        with open(out / "hinf.csv", newline="") as fh:
            row = next(csv.DictReader(fh))
        assert ("battery_voltage" in row) is battery and ("battery_charge" in row) is battery
        parsed = json.loads((out / "summary.json").read_text())["scenario"]["parsed"]
        assert ("battery" in parsed) is battery  # earlier scenarios' summaries unchanged
        if battery:
            assert 9.0 < float(row["battery_voltage"]) < 4.2 * CELLS
            assert 0.0 < float(row["battery_charge"]) < 0.9


def test_a_battery_without_rotors_is_refused_naming_the_key(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text(_text(actuation="torque").replace("collective_thrust = 20.0\n", ""))
    assert main(["run", str(p), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "battery" in err and "Traceback" not in err
    assert not (tmp_path / "run").exists()
