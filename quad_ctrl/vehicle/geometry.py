"""Frames, allocation and composite inertia of the vehicle's body and its welded parts."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from quad_ctrl.errors import ConfigError
from quad_ctrl.vehicle.constants import F64


def _in_vehicle(m: mujoco.MjModel, body_id: int, bid: int) -> bool:
    while bid > 0:
        if bid == body_id:
            return True
        bid = int(m.body_parentid[bid])
    return False


def _vehicle_site(m: mujoco.MjModel, a: int, body_id: int, where: str, hint: str = "") -> int:
    """The site actuator ``a`` acts at, checked to be a site transmission on the vehicle body.

    Raises:
        ConfigError: naming ``where`` (the file and the actuator), with ``hint`` after the
            transmission message.
    """
    if m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_SITE:
        raise ConfigError(f"{where}: transmission is not a site{hint}")
    site = int(m.actuator_trnid[a, 0])
    if not _in_vehicle(m, body_id, int(m.site_bodyid[site])):
        raise ConfigError(f"{where}: its site is not on the vehicle body")
    return site


def _plain_gain(m: mujoco.MjModel, a: int) -> bool:
    """Whether actuator ``a`` is fixed gain 1 with no bias (its force per unit ctrl is the gear)."""
    return bool(
        m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
        and m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
        and abs(float(m.actuator_gainprm[a, 0]) - 1.0) <= 1e-12
    )


def _allocation(m: mujoco.MjModel, ids: list[int], com: F64) -> F64:
    """[T; tau_x; tau_y; tau_z] per unit ctrl about ``com`` (vehicle body frame) (4 x 4)."""
    cols = []
    for a in ids:
        site = int(m.actuator_trnid[a, 0])
        pos, rot = _site_in_body(m, site)
        g = np.asarray(m.actuator_gear[a], dtype=float)
        force = rot @ g[:3]
        torque = rot @ g[3:] + np.cross(pos - com, force)
        cols.append(np.concatenate([[force[2]], torque]))
    return np.array(cols).T


def _site_in_body(m: mujoco.MjModel, site: int) -> tuple[F64, F64]:
    """Site position and rotation in its vehicle's body frame (through welded children)."""
    pos = np.array(m.site_pos[site], dtype=float)
    rot = _quat2mat(m.site_quat[site])
    b = int(m.site_bodyid[site])
    while b > 0 and int(m.body_jntnum[b]) == 0 and int(m.body_parentid[b]) > 0:
        rb = _quat2mat(m.body_quat[b])
        pos = rb @ pos + m.body_pos[b]
        rot = rb @ rot
        b = int(m.body_parentid[b])
    return pos, rot


def _quat2mat(q: Any) -> F64:
    r = np.empty(9)
    mujoco.mju_quat2Mat(r, np.asarray(q, dtype=float))
    return r.reshape(3, 3)


def _composite(
    m: mujoco.MjModel, body_id: int, skip: tuple[str, ...] = ("payload",)
) -> tuple[float, F64, F64]:
    """Mass [kg], CoM (3,) [m] and inertia tensor (3, 3) at the CoM [kg m^2] of the vehicle.

    The vehicle is its body and every welded descendant except the testbed's payload, all in
    the vehicle body's frame.
    """
    parts = []
    for b in range(1, m.nbody):
        if not _in_vehicle(m, body_id, b):
            continue
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or ""
        if b != body_id and name in skip:
            continue
        if b != body_id and any(_is_ancestor(m, s, b) for s in _named(m, skip)):
            continue
        pos, rot = np.array(m.body_ipos[b], float), _quat2mat(m.body_iquat[b])
        c = b
        while c != body_id:
            rb = _quat2mat(m.body_quat[c])
            pos = rb @ pos + m.body_pos[c]
            rot = rb @ rot
            c = int(m.body_parentid[c])
        j = rot @ np.diag(m.body_inertia[b]) @ rot.T
        parts.append((float(m.body_mass[b]), pos, j))
    mass = sum(p[0] for p in parts)
    com = sum(p[0] * p[1] for p in parts) / mass if mass > 0 else np.zeros(3)
    inertia = np.zeros((3, 3))
    for mb, pb, jb in parts:
        r = pb - com
        inertia += jb + mb * (float(r @ r) * np.eye(3) - np.outer(r, r))
    # the principal-axis round trip leaves ~1e-19 kg m^2 of noise: drop it (1e-10 of a micro's J)
    return float(mass), np.round(np.asarray(com, dtype=float), 15), np.round(inertia, 15)


def _named(m: mujoco.MjModel, names: tuple[str, ...]) -> list[int]:
    return [i for i in (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in names) if i > 0]


def _is_ancestor(m: mujoco.MjModel, anc: int, b: int) -> bool:
    while b > 0:
        if b == anc:
            return True
        b = int(m.body_parentid[b])
    return False


def _sensor_site_name(spec: mujoco.MjSpec, sensor: str) -> str:
    sen = spec.sensor(sensor)
    if sen.objtype == mujoco.mjtObj.mjOBJ_SITE:
        return str(sen.objname)
    raise ConfigError(f"the gyro sensor {sensor!r} must be on a site")


def _site_pos(spec: mujoco.MjSpec, name: str) -> F64:
    site = spec.site(name)
    pos = np.array(site.pos, dtype=float)
    parent = site.parent
    # sites on welded child bodies: chain the child poses up to the vehicle body
    while parent is not None and len(parent.joints) == 0 and parent.parent is not None:
        if parent.parent.name == "world":
            break
        pos = _quat2mat(parent.quat) @ pos + np.asarray(parent.pos, float)
        parent = parent.parent
    return pos
