"""The ground of ``[vehicle] ground = true``: ground effect on each rotor, touchdown detection.

Ground effect (Cheeseman and Bennett 1955, "The effect of the ground on a helicopter rotor in
forward flight", ARC R&M 3021; the in-ground-effect thrust at equal power, from the method of
images, as gym-pybullet-drones and RotorPy's references use it per rotor)::

    T_IGE / T_OGE = 1 / (1 - (R / (4 z))^2),     z = max(z_rotor, R / 2)

with R the rotor radius [m] and z_rotor the height of the rotor's site above the floor (world
z = 0) [m]. The formula diverges at z = R / 4; it is capped at its value at z = R / 2,
4 / 3 (a factor of 1.33, about the largest measured for small rotors close to the ground).
The loop multiplies each rotor's force (after delay, lag and faults) by its factor at every
physics step (:func:`quad_ctrl.sim.actuation.rotors`); the mixer and the law do not know of it
(the thrust they command is T_OGE: the extra lift is a disturbance the outer loop rejects).

Touchdown (``touchdown_speed``, :func:`quad_ctrl.metrics.touchdown_speed`): at each control
step the lowest point of the landing gear (:mod:`quad_ctrl.vehicle.ground`) is computed from
the true state; the vehicle is airborne from the first step that point is more than
:data:`TAKEOFF_CLEARANCE_M` above the floor, and the touchdown speed is max(0, -v_z) of the body
origin at the first later control step at which it is at or below the floor (MuJoCo's contact
condition for a sphere on a plane with zero margin).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from quad_ctrl.controllers.jit import kernel
from quad_ctrl.sim import layout as L

if TYPE_CHECKING:
    from quad_ctrl.sim.group import Group

__all__ = [
    "GE_CAP_Z_OVER_R",
    "TAKEOFF_CLEARANCE_M",
    "configure_ground",
    "gear_lowest_z",
    "ground_effect_factor",
]

#: the ground effect's height floor, as a fraction of the rotor radius (factor 4/3 below it)
GE_CAP_Z_OVER_R = 0.5
#: height of the gear's lowest point above the floor from which the vehicle is airborne [m]
TAKEOFF_CLEARANCE_M = 0.01


@kernel
def ground_effect_factor(z: float, radius: float) -> float:
    """T_IGE / T_OGE [-] of a rotor of radius ``radius`` [m] at height ``z`` [m] (capped)."""
    ze = max(z, GE_CAP_Z_OVER_R * radius)
    a = radius / (4.0 * ze)
    return 1.0 / (1.0 - a * a)


@kernel
def gear_lowest_z(k: int, qpos: np.ndarray, r: np.ndarray, vf: np.ndarray) -> float:
    """World height [m] of the landing gear's lowest point (free flight, body at ``qpos``)."""
    low = np.inf
    for j in range(4):
        z = qpos[k, 2]
        for m in range(3):
            z += r[2, m] * vf[k, L.VF_GEAR_POS + 3 * j + m]
        low = min(low, z - vf[k, L.VF_GEAR_R])
    return low


def configure_ground(g: Group, k: int, model: Any, sc: Any) -> None:
    """Vehicle k's ground: rotor radius, rotor and gear positions (``ground = true`` only)."""
    from quad_ctrl.vehicle.ground import gear_lowest_body, rotor_radius
    from quad_ctrl.vehicle.quadmodel import QuadModel

    g.acc[k, L.AC_TOUCHDOWN] = np.nan
    g.vs[k, L.VS_GE : L.VS_GE + 4] = 1.0
    veh = sc.file.vehicle
    if not getattr(veh, "ground", False):
        return
    q = QuadModel.from_model(model)
    radius, _ = rotor_radius(model, q.vehicle, veh.rotor_radius)
    vf = g.vf[k]
    g.vi[k, L.VI_GROUND] = 1
    vf[L.VF_ROTOR_RADIUS] = radius
    vf[L.VF_ROTOR_POS : L.VF_ROTOR_POS + 12] = np.asarray(q.rotor_pos_body, float).ravel()
    gear, gear_r = gear_lowest_body(model)
    vf[L.VF_GEAR_POS : L.VF_GEAR_POS + 12] = gear.ravel()
    vf[L.VF_GEAR_R] = gear_r
