"""The ``margins`` block of ``analysis.json``: one controller, one scenario, one point."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quad_ctrl import rotations
from quad_ctrl.scenario import Scenario
from quad_ctrl.studies.margins.disk import disk_margin_block
from quad_ctrl.studies.margins.estimator import estimator_block, with_estimator
from quad_ctrl.studies.margins.law import law_info, linearise_law
from quad_ctrl.studies.margins.loop import (
    AXES,
    MARGIN_KEYS,
    LinearLoop,
    axis_margins,
    closed_loop,
    loop_response,
)
from quad_ctrl.studies.margins.plant import NotLinearisable, engine_plant

__all__ = ["HINF_KEYS", "engine_margins", "linearize"]

HINF_KEYS = ("engine_hinf_norm", "engine_hinf_freq_hz")

BROKEN_AT = (
    "plant input: the body torque [N m] the law commands, one body axis at a time with the "
    "other two axes closed; L = -(law output) / (injected torque), closing with 1 + L"
)
HINF_KIND = (
    "reference value: the H-infinity norm of the engine's linearised closed loop d -> z = "
    "[Y; omega; u] (Y = -2 theta to first order) at the control period, d a body torque held "
    "over the period (control.linfnorm, SLICOT ab13dd); noise, saturation and the nonlinear "
    "terms are not in it"
)


def linearize(sc: Scenario, label: str) -> LinearLoop | str:
    """The loop of controller ``label`` on ``sc`` linearised about its point, or why not.

    The plant from the engine (:mod:`~quad_ctrl.studies.margins.plant`), the law by finite
    differences (:mod:`~quad_ctrl.studies.margins.law`).
    """
    try:
        plant = engine_plant(sc)
    except NotLinearisable as exc:
        return f"the plant is not linearised: {exc}"
    q_op = np.asarray(plant.op["quat_wxyz"], dtype=np.float64)
    q_meas = rotations.quat_mul(q_op, plant.site_quat_wxyz)  # the attitude sensor: q q_sb
    g = float(np.linalg.norm(_gravity(sc)))
    # the accelerometer at rest: R_sb^T R^T (0, 0, g), held (the law may not read it)
    accel = plant.site_r.T @ rotations.quat_to_matrix(q_op).T @ np.array([0.0, 0.0, g])
    law = linearise_law(sc, label, q_meas, q_op, accel)
    if isinstance(law, str):
        return f"the law is not linearised: {law}"
    if sc.file.sensors.estimator == "complementary":
        est = estimator_block(sc, q_meas, accel)
        if isinstance(est, str):
            return f"the estimator is not linearised: {est}"
        law = with_estimator(law, est)
    elif sc.file.sensors.estimator == "mekf":
        return (
            "the estimator is not linearised: the MEKF's gain follows its covariance (a "
            "time-varying filter), and a loop without it would not be the loop flown"
        )
    return LinearLoop(plant, law)


def _gravity(sc: Scenario) -> np.ndarray:
    """Gravity of the scenario's model [m/s^2]."""
    from quad_ctrl.sim.setup import base_model

    return np.asarray(base_model(sc).opt.gravity, dtype=np.float64)


def _null_block(why: str) -> dict[str, Any]:
    axes: dict[str, Any] = {}
    for ax in AXES:
        axes[ax] = {}
        for key in MARGIN_KEYS:
            axes[ax][key], axes[ax][f"{key}_reason"] = None, why
    disk: dict[str, Any] = {}
    for key in ("alpha", "gain_margin_db", "phase_margin_deg"):
        disk[key], disk[f"{key}_reason"] = None, why
    out: dict[str, Any] = {"axes": axes, "disk_margin": disk}
    for key in HINF_KEYS:
        out[key], out[f"{key}_reason"] = None, why
    return out


def engine_margins(sc: Scenario, label: str, *, response: bool = True) -> dict[str, Any]:
    """The ``margins`` block for controller ``label``.

    Every key is null with a ``<key>_reason`` when the loop is not linearised.

    Args:
        sc: the scenario.
        label: controller label.
        response: include ``loop_response`` (L per axis on a frequency grid, for the figures).
    """
    t_ctrl = float(sc.file.control.period)
    head: dict[str, Any] = {
        "loop_broken_at": BROKEN_AT,
        "time_domain": f"discrete time at the control period T = {t_ctrl:g} s",
        "control_period_s": t_ctrl,
    }
    lp = linearize(sc, label)
    if isinstance(lp, str):
        head["linearised"] = False
        head["reason"] = lp
        head.update(_null_block(lp))
        head["engine_hinf_kind"] = HINF_KIND
        return head
    import control

    head["linearised"] = True
    head["operating_point"] = lp.plant.op
    head["plant_states"] = lp.plant.state_names
    head["law"] = law_info(lp.law)
    head["axes"] = {ax: axis_margins(lp, i) for i, ax in enumerate(AXES)}
    head["disk_margin"] = disk_margin_block(lp)
    cl = closed_loop(lp)
    if np.all(np.abs(control.poles(cl)) < 1.0 - 1e-12):
        gpeak, wpeak = control.linfnorm(cl)
        head["engine_hinf_norm"] = float(gpeak)
        head["engine_hinf_freq_hz"] = float(wpeak) / (2.0 * math.pi)
    else:
        why = "the linearised closed loop is unstable: no finite H-infinity norm"
        for key in HINF_KEYS:
            head[key], head[f"{key}_reason"] = None, why
    head["engine_hinf_kind"] = HINF_KIND
    if response:
        head["loop_response"] = loop_response(lp)
    return head
