"""The flight battery of ``[battery]``: loaded voltage, each rotor's thrust ceiling, charge.

Model (per physics step h, explicit: the ceiling of step i uses the voltage after step i - 1):

* open-circuit voltage, linear in the state of charge s between a LiPo cell's nominal 3.7 V
  (empty) and its full-charge 4.2 V: V_oc(s) = n (3.7 + 0.5 s), n cells in series, V_full =
  4.2 n (the linear model of issue 23; a measured LiPo curve is flatter mid-charge and falls
  steeply below ~10 %, so this is optimistic near empty and pessimistic mid-charge);
* power drawn: the ideal induced power of momentum theory in hover of each rotor,
  P_j = T_j^(3/2) / sqrt(2 rho A), A = pi R^2 (R the rotor radius, as the ground effect's,
  :mod:`quad_ctrl.vehicle.ground`; rho = 1.225 kg/m^3, ISA sea level), over ``efficiency``
  (figure of merit x motor and ESC efficiency): P_el = sum_j P_j / efficiency;
* loaded voltage V = V_oc - I R_int with I = P_el / V: the larger root of
  V^2 - V_oc V + R_int P_el = 0, V = (V_oc + sqrt(V_oc^2 - 4 R_int P_el)) / 2 (past the pack's
  maximum power, V_oc^2 < 4 R_int P_el, V = V_oc / 2 and I = V_oc / (2 R_int): the most it
  can deliver); I = (V_oc - V) / R_int (P_el / V without resistance);
* each rotor's thrust ceiling T_max,j (V / V_full)^2 (the rotor speed a motor reaches scales
  with its voltage and the thrust with the speed squared): the rotor's force is clipped to it;
* charge s <- s - I h / (3.6 C), C the capacity [mAh] (3.6 A s per mAh), floored at 0.

At t = 0 the voltage is the loaded one of the rotors' initial forces. The one-step lag between
the voltage and the ceiling it sets makes a saturated pack ring for a few tens of steps (each
step's ceiling from the previous step's voltage) before it follows the discharge.

The mixer and the law do not know the ceiling (they command within T_max); the CSV logs
``battery_voltage`` [V] and ``battery_charge`` [-].
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from quad_ctrl.controllers.jit import kernel
from quad_ctrl.sim import layout as L

if TYPE_CHECKING:
    from quad_ctrl.sim.group import Group

__all__ = [
    "AIR_DENSITY",
    "CELL_EMPTY_V",
    "CELL_FULL_V",
    "battery_step",
    "configure_battery",
    "loaded_voltage",
    "open_circuit_voltage",
]

#: air density of the induced-power model [kg/m^3] (ISA sea level)
AIR_DENSITY = 1.225
#: open-circuit voltage per LiPo cell at charge 0 and 1 [V]
CELL_EMPTY_V = 3.7
CELL_FULL_V = 4.2


@kernel
def open_circuit_voltage(cells: float, charge: float) -> float:
    """V_oc [V] of ``cells`` LiPo cells in series at state of charge ``charge`` [0-1]."""
    return cells * (CELL_EMPTY_V + (CELL_FULL_V - CELL_EMPTY_V) * charge)


@kernel
def loaded_voltage(v_oc: float, r_int: float, p_el: float) -> float:
    """V [V] delivering ``p_el`` [W] through ``r_int`` [ohm] from ``v_oc`` [V] (module)."""
    disc = v_oc * v_oc - 4.0 * r_int * p_el
    if disc <= 0.0:
        return 0.5 * v_oc
    return 0.5 * (v_oc + math.sqrt(disc))


@kernel
def battery_step(k: int, vf: np.ndarray, vs: np.ndarray, force: np.ndarray, h: float) -> None:
    """Voltage, current and charge after one physics step with rotor forces ``force`` [N]."""
    p = 0.0
    for j in range(4):
        fj = max(force[j], 0.0)
        p += fj * math.sqrt(fj)
    p_el = p * vf[k, L.VF_BATT_K] / vf[k, L.VF_BATT_EFF]
    v_oc = open_circuit_voltage(vf[k, L.VF_BATT_CELLS], vs[k, L.VS_BATT_SOC])
    r_int = vf[k, L.VF_BATT_R]
    v = loaded_voltage(v_oc, r_int, p_el)
    cur = p_el / v if r_int == 0.0 else (v_oc - v) / r_int  # past maximum power: V_oc / 2R
    vs[k, L.VS_BATT_V] = v
    vs[k, L.VS_BATT_I] = cur
    vs[k, L.VS_BATT_SOC] = max(0.0, vs[k, L.VS_BATT_SOC] - cur * h / vf[k, L.VF_BATT_Q])


def configure_battery(g: Group, k: int, model: Any, sc: Any) -> None:
    """Vehicle k's battery from ``[battery]`` (nothing without one)."""
    b = getattr(sc.file, "battery", None)
    if b is None:
        return
    from quad_ctrl.vehicle.ground import rotor_radius
    from quad_ctrl.vehicle.quadmodel import QuadModel

    radius, _ = rotor_radius(
        model, QuadModel.from_model(model).vehicle, sc.file.vehicle.rotor_radius
    )
    vf, vs = g.vf[k], g.vs[k]
    g.vi[k, L.VI_BATTERY] = 1
    vf[L.VF_BATT_K] = 1.0 / math.sqrt(2.0 * AIR_DENSITY * math.pi * radius * radius)
    vf[L.VF_BATT_CELLS] = float(b.cells)
    vf[L.VF_BATT_R] = b.internal_resistance
    vf[L.VF_BATT_Q] = 3.6 * b.capacity
    vf[L.VF_BATT_EFF] = b.efficiency
    vf[L.VF_BATT_VFULL] = CELL_FULL_V * b.cells
    vs[L.VS_BATT_SOC] = b.initial_charge
    # at t = 0 the pack already carries the rotors' initial forces (capped at the no-load ceiling)
    v_oc = open_circuit_voltage(float(b.cells), b.initial_charge)
    hi = vf[L.VF_ROTOR_HI : L.VF_ROTOR_HI + 4] * (v_oc / vf[L.VF_BATT_VFULL]) ** 2
    f0 = np.minimum(np.maximum(vs[L.VS_F_ACT : L.VS_F_ACT + 4], 0.0), hi)
    p_el = float(np.sum(f0**1.5)) * vf[L.VF_BATT_K] / b.efficiency
    vs[L.VS_BATT_V] = loaded_voltage(v_oc, b.internal_resistance, p_el)
