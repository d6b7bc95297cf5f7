"""The floor and the landing gear of ``[vehicle] ground = true``, and the rotor radius.

The floor is a plane at world z = 0; the gear is four spheres welded to the vehicle body,
under the rotor arms (at half the rotors' horizontal distance from the body origin), their
lowest points :data:`GEAR_CLEARANCE_M` below the lowest point of the vehicle's own geoms in the
level attitude. Only the gear touches the floor: every other geom of the file (the shipped
scenes' own floor plane and the airframe's collision box included) is made contact-free
(``contype = conaffinity = 0``), so a landing is the gear's. The floor is drawn only when the
file has no plane of its own (the shipped scenes have one at z = 0). The gear has no mass
(density 0): the vehicle's mass and inertia are the file's.

Without ``ground`` the compiled model has contacts switched off (MuJoCo's ``mjDSBL_CONTACT``):
no geom touches anything, whatever the file holds (a vehicle below z = 0 falls through the
scene's floor plane). No shipped scenario comes near it, and its results do not change.

Rotor radius R (the ground effect's length, :mod:`quad_ctrl.sim.ground`): a file's custom
numeric ``quad_ctrl_rotor_radius`` [m], else the shipped vehicle's figure
(:data:`SHIPPED_ROTOR_RADIUS`, from the radius of the file's propeller disc geoms), else
``[vehicle] rotor_radius``; the scenario key overrides either.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from quad_ctrl.errors import ConfigError
from quad_ctrl.vehicle.geometry import _quat2mat

__all__ = [
    "FLOOR_GEOM",
    "GEAR_CLEARANCE_M",
    "GEAR_GEOMS",
    "SHIPPED_ROTOR_RADIUS",
    "add_floor_and_gear",
    "gear_lowest_body",
    "rotor_radius",
]

#: name of the floor plane geom and of the four gear spheres
FLOOR_GEOM = "qc_floor"
GEAR_GEOMS = ("qc_gear1", "qc_gear2", "qc_gear3", "qc_gear4")
#: the gear's lowest point below the airframe's lowest geom point (level attitude) [m]
GEAR_CLEARANCE_M = 0.01
#: contact bit of the floor and the gear (every other geom has none in a ground model)
_CONTACT_BIT = 2

#: rotor radius [m] of the shipped vehicles and its source (the propeller disc geoms'
#: ``size[0]`` in each file: quadrotor prop1..4 0.075 m, a 6-inch class disc; x2_class 0.13 m;
#: micro 0.0225 m, the Crazyflie 2.x's 45 mm propellers)
SHIPPED_ROTOR_RADIUS = {
    "quadrotor": (0.075, "radius of the prop1..4 disc geoms of models/quadrotor/quadrotor.xml"),
    "x2_class": (0.13, "radius of the prop1..4 disc geoms of models/x2_class/x2_class.xml"),
    "micro": (0.0225, "radius of the prop1..4 disc geoms of models/micro/micro.xml (45 mm props)"),
}


def rotor_radius(model: mujoco.MjModel, vehicle: str, given: float | None) -> tuple[float, str]:
    """Rotor radius R [m] of the ground effect and where it comes from (see the module).

    Raises:
        ConfigError: no source states it (names ``[vehicle] rotor_radius``).
    """
    if given is not None:
        return float(given), "[vehicle] rotor_radius"
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, "quad_ctrl_rotor_radius")
    if i >= 0 and int(model.numeric_size[i]) >= 1:
        v = float(model.numeric_data[int(model.numeric_adr[i])])
        if np.isfinite(v) and v > 0:
            return v, "custom numeric quad_ctrl_rotor_radius of the vehicle file"
    if vehicle in SHIPPED_ROTOR_RADIUS:
        return SHIPPED_ROTOR_RADIUS[vehicle]
    raise ConfigError(
        f"@vehicle.rotor_radius: vehicle {vehicle} states no rotor radius (custom numeric "
        "'quad_ctrl_rotor_radius' in its MJCF); give [vehicle] rotor_radius [m] for ground = true"
    )


def _lowest_point_body(m: mujoco.MjModel, body_id: int) -> float:
    """Lowest z [m] of the body's geoms (and welded children's) in its own frame, level."""
    low = np.inf
    for gi in range(m.ngeom):
        b = int(m.geom_bodyid[gi])
        chain = b
        while chain > 0 and chain != body_id:
            chain = int(m.body_parentid[chain])
        if chain != body_id:
            continue
        r = _quat2mat(m.geom_quat[gi])
        pos = np.asarray(m.geom_pos[gi], dtype=float)
        if b != body_id:  # a welded child: its pose in the vehicle body (one level, as built)
            rb = _quat2mat(m.body_quat[b])
            r = rb @ r
            pos = rb @ pos + np.asarray(m.body_pos[b], dtype=float)
        c, half = m.geom_aabb[gi, :3], m.geom_aabb[gi, 3:]
        z = (pos + r @ c)[2] - float(np.abs(r[2]) @ half)
        low = min(low, z)
    return float(low) if np.isfinite(low) else 0.0


def add_floor_and_gear(spec: mujoco.MjSpec, body: Any, rotor_pos_xy: np.ndarray) -> list[str]:
    """Add the floor plane and the four gear spheres to ``spec`` (see the module docstring).

    Args:
        spec: the vehicle's spec (edited in place).
        body: the vehicle body of ``spec``.
        rotor_pos_xy: (4, 2) rotor site positions in the body frame [m].

    Returns:
        What was added, in words (for ``summary.json``'s ``vehicle.added``).
    """
    m0 = spec.copy().compile()
    planes = [gm for gm in spec.geoms if gm.type == mujoco.mjtGeom.mjGEOM_PLANE]
    for gm in spec.geoms:
        gm.contype, gm.conaffinity = 0, 0
    bid = mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_BODY, body.name)
    low = _lowest_point_body(m0, bid)
    arm = float(np.max(np.linalg.norm(rotor_pos_xy, axis=1)))
    radius = max(0.05 * arm, 0.002)
    z_centre = low - GEAR_CLEARANCE_M + radius
    for name, xy in zip(GEAR_GEOMS, 0.5 * np.asarray(rotor_pos_xy, dtype=float), strict=True):
        body.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[radius, 0.0, 0.0],
            pos=[float(xy[0]), float(xy[1]), z_centre],
            contype=_CONTACT_BIT,
            conaffinity=_CONTACT_BIT,
            condim=3,
            density=0.0,
            group=3,
            rgba=[0.2, 0.2, 0.2, 1.0],
        )
    spec.worldbody.add_geom(
        name=FLOOR_GEOM,
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0.0, 0.0, 0.05],
        pos=[0.0, 0.0, 0.0],
        contype=_CONTACT_BIT,
        conaffinity=_CONTACT_BIT,
        condim=3,
        rgba=[0.55, 0.6, 0.65, 0.0 if planes else 1.0],
    )
    return [
        f"floor plane at z = 0 and four landing-gear spheres (radius {radius:.4g} m, lowest "
        f"point {low - GEAR_CLEARANCE_M:.4g} m in the body frame); only they touch "
        "([vehicle] ground)"
    ]


def gear_lowest_body(model: mujoco.MjModel) -> tuple[np.ndarray, float]:
    """The gear spheres' centres (4, 3) in the body frame [m] and their radius [m].

    Raises:
        ConfigError: the model has no gear (built without ``ground``).
    """
    pos = np.zeros((4, 3))
    rad = 0.0
    for j, name in enumerate(GEAR_GEOMS):
        gi = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        if gi < 0:
            raise ConfigError(f"the vehicle model has no landing gear {name!r} (ground = true)")
        pos[j] = model.geom_pos[gi]
        rad = float(model.geom_size[gi, 0])
    return pos, rad
