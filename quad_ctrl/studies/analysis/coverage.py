"""Whether the HJI certificate covers a scenario's own run: its initial state and disturbance.

The certificate (:mod:`~quad_ctrl.studies.analysis.hji_level`) keeps a trajectory of the
certified model inside {V <= l} when V(x0) + (gamma^2 / 2) ||d||_2^2 <= l. This module
evaluates both sides for the scenario as written: V(x0) from ``[initial]`` relative to the
reference at t = 0, with the plant inertia (the law does not use J, so the certified closed
loop is the one with the plant's J), and ||d||_2 of the scenario's disturbance torque over
the run.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quad_ctrl.rotations import euler_zyx_to_quat, quat_conj, quat_mul
from quad_ctrl.scenario import Scenario
from quad_ctrl.studies.analysis.hji_level import l2_budget, storage_value

__all__ = ["disturbance_l2", "scenario_coverage"]


def disturbance_l2(sc: Scenario) -> tuple[float, str]:
    """||d||_2 [N m s^0.5] of the scenario's disturbance torque over the run, and how it is known.

    The loop holds each physics step's torque over that step, so h sum |d_i|^2 is the exact
    integral of the applied torque. With torques in both frames the cross term depends on
    the attitude: ||d_body|| + ||d_world|| is then an upper bound (triangle inequality), so
    a "covered" verdict stays sound.
    """
    h = sc.file.physics.timestep
    t = np.arange(sc.n_steps) * h
    body, world = sc.disturbance_tracks(t, np.random.default_rng(sc.file.seed))
    nb = math.sqrt(h * float(np.sum(body * body)))
    nw = math.sqrt(h * float(np.sum(world * world)))
    if nb > 0.0 and nw > 0.0:
        return nb + nw, "upper bound: ||d_body||_2 + ||d_world||_2 (torques in both frames)"
    return nb + nw, "exact: h sum |d_i|^2 over the run's physics steps (torque held per step)"


def _constant_reference(sc: Scenario) -> tuple[np.ndarray | None, str | None]:
    ref = sc.file.reference
    if ref.type != "attitude_step":
        return None, f"the reference ({ref.type!r}) moves; the certificate is for regulation"
    if all(v == 0.0 for v in ref.euler_zyx):
        return np.array([1.0, 0.0, 0.0, 0.0]), None
    if ref.t_step <= 0.0:
        return euler_zyx_to_quat(ref.euler_zyx), None
    return None, (
        "the attitude reference steps at t_step: the state relative to it jumps, which the "
        "dissipation inequality from x0 does not cover"
    )


def scenario_coverage(sc: Scenario, params: Any, plant: dict[str, Any]) -> dict[str, Any]:
    """``hji_covers_scenario`` and its numbers for the ``hinf`` law on scenario ``sc``.

    Args:
        sc: the scenario.
        params: the ``hinf`` gains.
        plant: the plant-inertia entry of the HJI region (``inertia``, ``certified_level``).

    Returns:
        JSON-ready dict: ``hji_covers_scenario`` (bool, or None with a reason where the
        scenario's loop is not the certified model), the disturbance's ||d||_2, V(x0), the
        level and budgets, and the model differences that remain (sampling, latency, noise).
    """
    from quad_ctrl.sim.setup import initial_state

    sf = sc.file
    d_l2, d_kind = disturbance_l2(sc)
    q0, w0 = initial_state(sc)
    qref, ref_why = _constant_reference(sc)
    out: dict[str, Any] = {
        "scenario_d_l2": d_l2,
        "scenario_d_l2_kind": d_kind,
        "scenario_d_l2_window_s": [0.0, sc.n_steps * sf.physics.timestep],
        "inertia": plant["inertia"],
    }
    why = None
    if sf.vehicle.actuation != "torque":
        why = "the scenario flies through rotors (lag, mixer, saturation): not the certified model"
    elif ref_why is not None:
        why = ref_why
    elif plant.get("certified_level") is None:
        why = plant.get("certified_level_reason", "no certified level")
    level = plant.get("certified_level")
    if level is not None:
        out["certified_level"] = level
        out["certified_l2_budget_from_rest"] = plant["certified_l2_budget"]
        out["covers_from_rest"] = bool(d_l2 <= plant["certified_l2_budget"])
    if why is None:
        assert qref is not None
        assert level is not None
        qe = quat_mul(quat_conj(qref), q0)
        v0 = float(storage_value(params, plant["inertia"], qe[None], w0[None])[0])
        need = v0 + 0.5 * params.gamma**2 * d_l2**2
        out.update(
            initial_storage=v0,
            initial_state_inside=bool(v0 < level),
            storage_bound=need,
            certified_l2_budget_from_initial_state=l2_budget(level, v0, params.gamma),
            hji_covers_scenario=bool(need <= level),
        )
    else:
        out["hji_covers_scenario"] = None
        out["hji_covers_scenario_reason"] = why
    diffs = [f"sampled at control.period = {sf.control.period} s (the certificate is continuous)"]
    if getattr(sf.sensors, "latency", "one_step") != "none" or sf.sensors.delay > 0:
        diffs.append("measurement latency/delay")
    noisy = [k for k in ("gyro_noise_std", "gyro_bias_std", "attitude_noise_std")
             if getattr(sf.sensors, k, 0.0)]  # fmt: skip
    if noisy or any(v != 0.0 for v in getattr(sf.sensors, "gyro_bias", ())):
        diffs.append("sensor noise or bias")
    if sf.vehicle.actuation == "torque" and sf.vehicle.torque_limit is not None:
        diffs.append(
            f"torque limit {sf.vehicle.torque_limit} N m per axis (the certificate assumes none)"
        )
    out["model_differences"] = diffs
    return out
