"""One scenario, any vehicle: the five realistic scenarios on the three shipped vehicles.

Every run must complete (no divergence) except where listed, and pass its ``[acceptance]``
except for the failures listed in :data:`EXPECTED_FAILURES`, each with its physical reason
(the README's matrix). A change of outcome in either direction fails the test.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from quad_ctrl.scenario import load_scenario, scenario_from_data
from quad_ctrl.sim.runner import run_scenario
from quad_ctrl.studies.acceptance import evaluate

SCENARIOS = ("step_reference", "sensor_noise", "gust", "payload", "rotor_fault")
VEHICLES = ("quadrotor", "x2_class", "micro")
PD = ("hinf", "geometric", "lqr")

# (scenario, vehicle) -> {controller: failed criteria}. Physical reasons:
# * payload, rotor_fault (final error): a pure PD law (hinf, geometric, lqr) holds a constant
#   torque with a steady error torque / stiffness; the composite's observer and pid's integral
#   remove it.
# * gust, rotor_fault (peak): the flapping moment or the lost rotor's torque is a fraction of
#   the authority A; the error of a loop of natural frequency wn is ~ (d / A) (A / J) / wn^2.
#   At one bandwidth the micro (A / J = 520 1/s^2 in roll) sees 2.5x the quadrotor's error
#   (207 1/s^2) and the x2_class (65-72 1/s^2) a third of it. The micro's gust flapping is
#   also 23 % of its authority (14 % on the quadrotor): its smaller rotors' lower tip speed.
#   With the bandwidths scaled by sqrt(520 / 207) the micro repeats the quadrotor's numbers
#   (test_micro_at_the_authority_scaled_bandwidth_repeats_the_quadrotor).
# * step_reference, pid (overshoot 24 % against 10 %): the integral accumulates the error of
#   the step while the vehicle turns and releases it as overshoot (integral zero at 0.2 wn);
#   the same on every vehicle, as the tuning makes the loops alike.
# * rotor_fault on the micro, PD laws: the lost rotor's torque exceeds what the PD stiffness
#   holds within the envelope: the vehicle flips (hinf: out_of_envelope; geometric and lqr end
#   the run upside down, falling: without [vehicle] ground there is no floor since 0.6.0, where
#   lqr used to strike the scene's floor and spin out of the envelope).
_PD_FINAL = {c: ["max_final_error"] for c in PD}
EXPECTED_FAILURES: dict[tuple[str, str], dict[str, list[str]]] = {
    **{("step_reference", v): {"pid": ["max_overshoot"]} for v in VEHICLES},
    ("gust", "quadrotor"): {c: ["max_att_err"] for c in ("hinf", "pid", "geometric", "lqr")},
    ("gust", "micro"): {c: ["max_att_err"] for c in ("hinf", "composite", "pid", "geometric",
                                                     "lqr")},
    ("payload", "quadrotor"): _PD_FINAL,
    ("payload", "x2_class"): _PD_FINAL,
    ("payload", "micro"): _PD_FINAL,
    ("rotor_fault", "quadrotor"): {
        **{c: ["max_att_err", "max_final_error"] for c in PD}, "pid": ["max_att_err"]
    },
    ("rotor_fault", "x2_class"): _PD_FINAL,
    ("rotor_fault", "micro"): {
        **{c: ["max_att_err", "max_final_error", "max_altitude_error"] for c in PD},
        "composite": ["max_att_err"],
        "pid": ["max_att_err", "max_final_error"],
    },
}  # fmt: skip
DIVERGES = {("rotor_fault", "micro", "hinf")}


def _outcomes(sc):
    res = run_scenario(sc)
    out = {}
    for label, r in res.items():
        # the loop must fly the scenario's vehicle, not the default quadrotor
        np.testing.assert_allclose(
            r.plant_inertia, sc.vehicle_info.inertia, rtol=1e-9,
            err_msg="the loop did not build scenario.vehicle_info (build_model(vehicle=...))",
        )  # fmt: skip
        acc = evaluate(sc, r)
        out[label] = (r.termination, sorted(k for k, c in acc.items() if not c["pass"]), acc, r)
    return out


def _peak_tilt_error(r):
    """Largest angle [rad] between the body z axis and the reference's (roll/pitch only)."""
    from quad_ctrl.rotations import quat_conj, quat_mul, quat_to_matrix

    z = quat_to_matrix(quat_mul(quat_conj(r.quat_ref_wxyz), r.quat_wxyz))[:, :, 2]
    return float(np.arccos(np.clip(z[:, 2], -1.0, 1.0)).max())


@pytest.mark.slow
@pytest.mark.parametrize("vehicle", VEHICLES)
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_scenario_flies_on_vehicle(scenario, vehicle):
    sc = load_scenario(scenario, vehicle=vehicle)
    expected = EXPECTED_FAILURES.get((scenario, vehicle), {})
    for label, (termination, fails, _, _) in _outcomes(sc).items():
        want_term = "out_of_envelope" if (scenario, vehicle, label) in DIVERGES else "completed"
        assert termination == want_term, (scenario, vehicle, label, termination)
        assert fails == sorted(expected.get(label, [])), (scenario, vehicle, label, fails)


@pytest.mark.slow
def test_micro_at_the_authority_scaled_bandwidth_repeats_the_quadrotor():
    # the physical reason of the micro's failures: scale every bandwidth by sqrt((A/J)_micro /
    # (A/J)_quadrotor) in roll and the per-axis laws' peak roll/pitch (tilt) errors match the
    # quadrotor's
    from quad_ctrl.vehicle.inspection import inspect_vehicle

    q, mi = inspect_vehicle("quadrotor"), inspect_vehicle("micro")
    f = math.sqrt((mi.authority_hover[0] / mi.inertia[0]) / (q.authority_hover[0] / q.inertia[0]))
    assert f == pytest.approx(1.585, abs=0.005)
    from quad_ctrl.paths import scenarios_dir

    path = scenarios_dir() / "rotor_fault.toml"
    raw = tomllib.loads(path.read_text())
    for table in raw["controllers"].values():
        table["bandwidth"] *= f
    micro = _outcomes(scenario_from_data(raw, str(path), vehicle="micro"))
    quad = _outcomes(load_scenario("rotor_fault"))
    # roll and pitch: the yaw part differs, the micro's yaw coefficient per arm (0.0251 m /
    # 0.0325 m) being 4.6x the quadrotor's (0.02 / 0.12): measured tilt 0.283 / 0.276 (pid),
    # 0.339 / 0.339 (lqr); whole attitude error 0.297 / 0.276 (pid)
    for label in ("pid", "lqr"):
        tilt_m, tilt_q = _peak_tilt_error(micro[label][3]), _peak_tilt_error(quad[label][3])
        assert tilt_m == pytest.approx(tilt_q, rel=0.05), label
    assert micro["composite"][1] == []  # the composite passes again, as on the quadrotor
