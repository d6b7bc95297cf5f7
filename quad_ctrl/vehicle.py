"""Any quadrotor MJCF as the testbed's vehicle: load, check, complete with MjSpec, and read back.

A vehicle is one MJCF file (a shipped name such as ``x2_class`` or a path). :func:`build_model`
loads it, checks that it is a quadrotor the testbed can fly, and adds with MjSpec what the
testbed needs and the file lacks:

* position and velocity sensors on the IMU site (``pos``, ``vel``);
* three ideal body-torque actuators at the centre of mass (``torque_x/y/z``);
* for the test stand, a ball joint **at the body's centre of mass** (whatever the body origin);
* a tracking camera ``track`` and a 1280x720 offscreen framebuffer;
* the ``hover`` keyframe (level, body at 1 m, rotors at hover thrust).

The compiled model always uses the canonical names (actuators ``rotor1..4`` and
``torque_x/y/z``; sensors ``gyro``, ``accel``, ``quat``, ``pos``, ``vel``): rotor actuators and
sensors the file names otherwise (``[vehicle.names]``) are renamed. The body keeps its name.
What was added, the file's names and its own rotor time constant are stored in the compiled
model (a custom text ``quad_ctrl``, JSON), so :meth:`QuadModel.from_model` recovers them.

Files are refused with a :class:`~quad_ctrl.errors.ConfigError` that names the file, the
element and the fix: not found or not parsable, no free-floating body, other joints, not four
rotor actuators, a rotor that is not a site-transmission thrust motor, a ctrlrange allowing
negative thrust, an allocation of rank < 4 (which rotors carry which yaw sign), missing or
misnamed elements (the ``[vehicle.names]`` key and the names the file has). Menagerie's
Crazyflie form (one body thrust and three body moments, ``cf2.xml``) is refused naming the
form: the testbed's mixer, saturation, motor lag and rotor faults need four rotors.
"""

from __future__ import annotations

import functools
import hashlib
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from quad_ctrl.errors import ConfigError
from quad_ctrl.paths import models_dir

__all__ = [
    "DEFAULT_NAMES",
    "NAME_KEYS",
    "ROTORS",
    "SHIPPED_VEHICLES",
    "TORQUES",
    "QuadModel",
    "VehicleInfo",
    "base_inertia",
    "build_model",
    "build_vehicle",
    "inspect_vehicle",
    "resolve_vehicle",
    "shipped_vehicles",
]

Mount = Literal["stand", "free"]
F64 = NDArray[np.float64]

ROTORS = ("rotor1", "rotor2", "rotor3", "rotor4")
TORQUES = ("torque_x", "torque_y", "torque_z")
SENSORS = ("gyro", "accel", "quat", "pos", "vel")
#: the vehicles shipped in models/ (models/<name>/<name>.xml and scene.xml)
SHIPPED_VEHICLES = ("quadrotor", "x2_class", "micro")
#: keys of ``[vehicle.names]``
NAME_KEYS = ("body", "rotors", "gyro", "accel", "quat", "pos", "vel")
DEFAULT_NAMES: dict[str, Any] = {
    "body": "quad",
    "rotors": ROTORS,
    "gyro": "gyro",
    "accel": "accel",
    "quat": "quat",
    "pos": "pos",
    "vel": "vel",
}
#: height of the hover keyframe and of the stand [m] (the IMU of a free vehicle, the CoM on
#: the stand)
HOVER_HEIGHT = 1.0
_META = "quad_ctrl"
_SENSOR_TYPES = {
    "gyro": mujoco.mjtSensor.mjSENS_GYRO,
    "accel": mujoco.mjtSensor.mjSENS_ACCELEROMETER,
    "quat": mujoco.mjtSensor.mjSENS_FRAMEQUAT,
    "pos": mujoco.mjtSensor.mjSENS_FRAMEPOS,
    "vel": mujoco.mjtSensor.mjSENS_FRAMELINVEL,
}
_SENSOR_KIND = {
    "gyro": "gyro",
    "accel": "accelerometer",
    "quat": "framequat",
    "pos": "framepos",
    "vel": "framelinvel",
}
_DYN_NAMES = {
    int(mujoco.mjtDyn.mjDYN_NONE): "none",
    int(mujoco.mjtDyn.mjDYN_FILTER): "filter",
    int(mujoco.mjtDyn.mjDYN_FILTEREXACT): "filterexact",
}
_INTEGRATORS = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


# --------------------------------------------------------------------------------------------
# where a vehicle comes from


def shipped_vehicles() -> dict[str, Path]:
    """Shipped vehicles by name -> their MJCF (``models/<name>/<name>.xml``)."""
    out = {}
    for name in SHIPPED_VEHICLES:
        p = models_dir() / name / f"{name}.xml"
        if p.is_file():
            out[name] = p
    return out


def resolve_vehicle(
    model: str | Path | None, base_dir: str | Path | None = None
) -> tuple[str, Path]:
    """(label, file) of a vehicle: a shipped name, or a path relative to ``base_dir``.

    Args:
        model: ``None`` (the default ``quadrotor``), a shipped name, or an MJCF path.
        base_dir: folder a relative path is taken from (the scenario file's folder); default
            the working directory.

    Returns:
        The label recorded in outputs (the shipped name, or the resolved path as text) and the
        MJCF file to load (a shipped vehicle's ``scene.xml``, which includes its model).

    Raises:
        ConfigError: the file does not exist or is a folder.
    """
    if model is None:
        model = "quadrotor"
    text = str(model)
    shipped = shipped_vehicles()
    if text in shipped and "/" not in text and not text.endswith(".xml"):
        scene = shipped[text].parent / "scene.xml"
        return text, scene if scene.is_file() else shipped[text]
    p = Path(text).expanduser()
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    if not p.exists():
        raise ConfigError(
            f"{p}: vehicle model file not found (a relative path is taken from the scenario "
            f"file's folder, or from the working directory for --vehicle; shipped vehicles: "
            f"{', '.join(shipped)})"
        )
    if p.is_dir():
        raise ConfigError(f"{p}: vehicle model is a folder, not an MJCF file")
    p = p.resolve()
    return str(p), p


_INCLUDE = re.compile(rb"<include\s+file\s*=\s*[\"']([^\"']+)[\"']")


def model_sha256(path: Path) -> str:
    """SHA-256 of an MJCF's text: the file, then every file it includes (depth first)."""
    h = hashlib.sha256()

    def feed(p: Path, depth: int) -> None:
        try:
            blob = p.read_bytes()
        except OSError:
            return  # reported by the parser
        h.update(blob)
        if depth < 16:
            for inc in _INCLUDE.findall(blob):
                feed(p.parent / inc.decode("utf-8", "replace"), depth + 1)

    feed(path, 0)
    return h.hexdigest()


# --------------------------------------------------------------------------------------------
# checking a file


def _names(names: Mapping[str, Any] | None, src: str) -> dict[str, Any]:
    out = dict(DEFAULT_NAMES)
    given: set[str] = set()
    for k, v in (names or {}).items():
        if k not in NAME_KEYS:
            raise ConfigError(
                f"{src}: [vehicle.names] {k}: unknown key; valid: {', '.join(NAME_KEYS)}"
            )
        if v is None:
            continue
        if k == "rotors":
            v = tuple(v)
            if len(v) != 4 or not all(isinstance(x, str) and x for x in v):
                raise ConfigError(
                    f"{src}: [vehicle.names] rotors: needs the names of exactly four rotor "
                    f"actuators (got {list(v)!r})"
                )
        elif not (isinstance(v, str) and v):
            raise ConfigError(f"{src}: [vehicle.names] {k}: must be a non-empty string (got {v!r})")
        out[k] = v
        given.add(k)
    out["_given"] = given
    return out


def _list(names: list[str]) -> str:
    shown = [repr(n) for n in names if n]
    return ", ".join(shown) if shown else "(none)"


def _obj_names(m: mujoco.MjModel, objtype: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(m, objtype, i) or "" for i in range(count)]


def _geom_mass_matters(spec: mujoco.MjSpec, geom: Any) -> bool:
    """Whether a geom's own volume enters its body's mass and inertia."""
    ifg = spec.compiler.inertiafromgeom
    body = geom.parent
    if ifg == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE:
        return False
    if ifg == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_AUTO and body.explicitinertial:
        return False
    mass = float(geom.mass)
    if not np.isnan(mass):
        return mass > 0
    return float(geom.density) > 0


def _drop_missing_assets(spec: mujoco.MjSpec, path: Path) -> list[str]:
    """Remove mesh and texture assets whose files are missing; refuse if mass depended on one.

    Returns:
        Warning messages (what was dropped).
    """
    base = Path(spec.modelfiledir or str(path.parent))
    warnings: list[str] = []
    missing_meshes = []
    for mesh in list(spec.meshes):
        if not mesh.file:
            continue
        f = base / (spec.meshdir or "") / mesh.file
        if not f.is_file():
            missing_meshes.append((mesh, f))
    for mesh, f in missing_meshes:
        users = [g for g in spec.geoms if g.meshname == mesh.name]
        for g in users:
            if _geom_mass_matters(spec, g):
                raise ConfigError(
                    f"{path}: mesh file {f} is missing and geom {g.name or '(unnamed)'!r} of "
                    f"body {g.parent.name!r} takes its mass and inertia from it: the inertia is "
                    "not computable (give the body an <inertial>, or a mass-less mesh geom)"
                )
        for g in users:
            spec.delete(g)
        spec.delete(mesh)
        warnings.append(
            f"mesh asset {f} is missing: dropped mesh {mesh.name!r} and its {len(users)} "
            "geom(s), which carry no mass (the inertias come from the other elements)"
        )
    for tex in list(spec.textures):
        if not tex.file:
            continue
        f = base / (spec.texturedir or "") / tex.file
        if not f.is_file():
            for mat in spec.materials:
                mat.textures = ["" if t == tex.name else t for t in mat.textures]
            spec.delete(tex)
            warnings.append(f"texture asset {f} is missing: dropped (visual only)")
    return warnings


def _load_spec(path: Path) -> mujoco.MjSpec:
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with the parser's message
        raise ConfigError(f"{path}: not a valid MJCF file: {_oneline(exc)}") from None


def _oneline(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _compile(spec: mujoco.MjSpec, path: Path) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as exc:
        raise ConfigError(f"{path}: MuJoCo cannot compile the model: {_oneline(exc)}") from None


def _find_body(spec: mujoco.MjSpec, m: mujoco.MjModel, nm: dict[str, Any], path: Path) -> str:
    free = [
        mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.jnt_bodyid[j])) or ""
        for j in range(m.njnt)
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
    ]
    if not free:
        raise ConfigError(
            f"{path}: no free-floating body (a body with a <freejoint/>): the testbed flies one "
            "free rigid body; bodies in the file: "
            f"{_list(_obj_names(m, mujoco.mjtObj.mjOBJ_BODY, m.nbody)[1:])}"
        )
    name = nm["body"]
    if "body" in nm["_given"]:
        if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name) < 0:
            raise ConfigError(
                f"{path}: body {name!r} ([vehicle.names] body) not found; free bodies in the "
                f"file: {_list(free)}"
            )
        if name not in free:
            raise ConfigError(
                f"{path}: body {name!r} ([vehicle.names] body) has no free joint; free bodies: "
                f"{_list(free)}"
            )
    elif name not in free:
        if len(free) != 1 or not free[0]:
            raise ConfigError(
                f"{path}: no body named {name!r} and {len(free)} free bodies "
                f"({_list(free)}): set [vehicle.names] body to the vehicle's body"
            )
        name = free[0]
    bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
    others = [
        mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint {j}"
        for j in range(m.njnt)
        if int(m.jnt_bodyid[j]) != bid or m.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE
    ]
    if others:
        raise ConfigError(
            f"{path}: joints besides the free joint of body {name!r}: {_list(others)}; the "
            "testbed simulates one rigid vehicle (weld other parts to the body)"
        )
    return name


def _in_vehicle(m: mujoco.MjModel, body_id: int, bid: int) -> bool:
    while bid > 0:
        if bid == body_id:
            return True
        bid = int(m.body_parentid[bid])
    return False


def _is_wrench_form(m: mujoco.MjModel) -> bool:
    """One actuator of pure force plus three of pure moment (Menagerie's cf2.xml)."""
    force = moment = 0
    for a in range(m.nu):
        g = np.asarray(m.actuator_gear[a])
        if np.allclose(g[3:], 0) and np.any(g[:3] != 0):
            force += 1
        elif np.allclose(g[:3], 0) and np.any(g[3:] != 0):
            moment += 1
    return force == 1 and moment >= 3


def _thrust_like(m: mujoco.MjModel) -> list[str]:
    out = []
    for a in range(m.nu):
        g = np.asarray(m.actuator_gear[a])
        if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_SITE and g[2] > 0 and np.allclose(g[:2], 0):
            if np.allclose(g[3:5], 0):
                out.append(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"#{a}")
    return out


def _check_rotors(m: mujoco.MjModel, nm: dict[str, Any], body_id: int, path: Path) -> list[int]:
    names = list(nm["rotors"])
    acts = _obj_names(m, mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu)
    ids = []
    for i, n in enumerate(names):
        a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n)
        if a < 0:
            if _is_wrench_form(m):
                raise ConfigError(
                    f"{path}: the file drives the body with one body-thrust and three body-moment "
                    "actuators (the 'wrench' form of Menagerie's Crazyflie cf2.xml), not four "
                    "rotors: quad_ctrl needs four rotor thrust actuators (its mixer, rotor "
                    "saturation, motor lag and rotor faults act on rotors); the shipped vehicle "
                    "'micro' is a Crazyflie 2.x-class quadrotor with four rotors"
                )
            thrust = _thrust_like(m)
            hint = f"; the file's actuators: {_list(acts)}" + (
                f" (thrust actuators among them: {_list(thrust)})" if thrust else ""
            )
            if "rotors" in nm["_given"]:
                raise ConfigError(
                    f"{path}: actuator {n!r} (rotor {i + 1} of [vehicle.names] rotors) not "
                    f"found{hint}"
                )
            if len(thrust) != 4 and thrust:
                raise ConfigError(
                    f"{path}: the file has {len(thrust)} thrust actuators ({_list(thrust)}); "
                    "quad_ctrl flies exactly four rotors"
                )
            raise ConfigError(
                f"{path}: no rotor actuator named {n!r}: set [vehicle.names] rotors to the "
                f"file's four rotor actuators{hint}"
            )
        ids.append(a)
    if len(set(ids)) != 4:
        raise ConfigError(f"{path}: [vehicle.names] rotors names an actuator twice ({names})")
    for n, a in zip(names, ids, strict=True):
        where = f"{path}: rotor actuator {n!r}"
        if m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_SITE:
            raise ConfigError(
                f"{where}: transmission is not a site (a rotor is a thrust force at its site: "
                "<motor site=... gear='0 0 1 0 0 +-k'/>)"
            )
        site = int(m.actuator_trnid[a, 0])
        if not _in_vehicle(m, body_id, int(m.site_bodyid[site])):
            raise ConfigError(f"{where}: its site is not on the vehicle body")
        g = np.asarray(m.actuator_gear[a], dtype=float)
        if not (g[2] > 0 and np.allclose(g[[0, 1, 3, 4]], 0, atol=1e-12)):
            raise ConfigError(
                f"{where}: gear {g.tolist()} is not a thrust along the site's z axis with a yaw "
                "reaction torque (needs '0 0 c 0 0 k' with c > 0)"
            )
        if (
            m.actuator_gaintype[a] != mujoco.mjtGain.mjGAIN_FIXED
            or m.actuator_biastype[a] != mujoco.mjtBias.mjBIAS_NONE
            or abs(float(m.actuator_gainprm[a, 0]) - 1.0) > 1e-12
        ):
            raise ConfigError(
                f"{where}: not a plain thrust motor (needs gaintype fixed with gain 1 and no "
                "bias: the thrust per unit ctrl is read from the gear)"
            )
        if int(m.actuator_dyntype[a]) not in _DYN_NAMES:
            raise ConfigError(
                f"{where}: dyntype {mujoco.mjtDyn(int(m.actuator_dyntype[a])).name} is not a rotor "
                "model (none, filter or filterexact: a first-order motor lag)"
            )
        if not m.actuator_ctrllimited[a]:
            raise ConfigError(
                f"{where}: ctrl is not limited, so its thrust range is unknown (give ctrlrange="
                "'0 F_max')"
            )
        lo, hi = (float(v) for v in m.actuator_ctrlrange[a])
        if lo < 0:
            raise ConfigError(
                f"{where}: ctrlrange [{lo:g}, {hi:g}] allows negative thrust (a fixed-pitch rotor "
                "cannot push; use '0 F_max')"
            )
    return ids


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


def _rank_message(
    m: mujoco.MjModel, ids: list[int], names: list[str], alloc: F64, path: Path
) -> str:
    rank = int(np.linalg.matrix_rank(alloc))
    pos = np.array([_site_in_body(m, int(m.actuator_trnid[a, 0]))[0] for a in ids])
    k = np.array([float(m.actuator_gear[a, 5]) for a in ids])
    rows = []
    for n, p, kk in zip(names, pos, k, strict=True):
        rows.append(f"{n} at ({p[0]:+.3g}, {p[1]:+.3g}) yaw gear {kk:+.4g}")
    # the diagonal partner of each rotor: the one farthest away in the rotor plane
    pairs = []
    for i in range(4):
        j = int(np.argmax(np.linalg.norm(pos[:, :2] - pos[i, :2], axis=1)))
        if i < j:
            same = np.sign(k[i]) == np.sign(k[j])
            pairs.append(f"{names[i]}+{names[j]} {'share' if same else 'differ'}")
    return (
        f"{path}: the rotors cannot be allocated: the allocation [T; tau_x; tau_y; tau_z] = A f "
        f"has rank {rank} < 4 ({'; '.join(rows)}). A rank-4 quadrotor needs diagonal rotors "
        f"sharing a yaw-gear sign and adjacent rotors opposite signs; here the diagonal pairs "
        f"{', '.join(pairs)}"
    )


def _check_sensor(
    m: mujoco.MjModel, key: str, name: str, body_id: int, nm: dict, path: Path
) -> int | None:
    """Sensor id of ``key`` (gyro, accel, quat, pos, vel), or None if absent (pos/vel only)."""
    want = _SENSOR_TYPES[key]
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
    same_type = [
        mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, s) or f"#{s}"
        for s in range(m.nsensor)
        if m.sensor_type[s] == want
    ]
    if sid < 0:
        if key in ("pos", "vel") and key not in nm["_given"]:
            return None
        given = key in nm["_given"]
        raise ConfigError(
            f"{path}: {_SENSOR_KIND[key]} sensor {name!r} "
            f"({'named by ' if given else 'default name; set '}[vehicle.names] {key}) not found; "
            f"the file's {_SENSOR_KIND[key]} sensors: {_list(same_type)}"
        )
    if m.sensor_type[sid] != want:
        raise ConfigError(
            f"{path}: sensor {name!r} ([vehicle.names] {key}) is a "
            f"{mujoco.mjtSensor(int(m.sensor_type[sid])).name}, not a {_SENSOR_KIND[key]}; the "
            f"file's {_SENSOR_KIND[key]} sensors: {_list(same_type)}"
        )
    obj = int(m.sensor_objid[sid])
    objtype = int(m.sensor_objtype[sid])
    if objtype == mujoco.mjtObj.mjOBJ_SITE:
        on = _in_vehicle(m, body_id, int(m.site_bodyid[obj]))
    elif objtype == mujoco.mjtObj.mjOBJ_BODY or objtype == mujoco.mjtObj.mjOBJ_XBODY:
        on = _in_vehicle(m, body_id, obj)
    else:
        on = False
    if not on:
        raise ConfigError(
            f"{path}: sensor {name!r} ([vehicle.names] {key}) is not on the vehicle body"
        )
    if key in ("quat", "pos", "vel") and int(m.sensor_reftype[sid]) not in (0, -1):
        raise ConfigError(
            f"{path}: sensor {name!r} ([vehicle.names] {key}) is measured relative to another "
            "frame (reftype); the testbed needs world-frame readings"
        )
    return sid


# --------------------------------------------------------------------------------------------
# the vehicle as compiled from the file alone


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


@dataclass(frozen=True)
class _Checked:
    """What the first compile of a file tells (used to edit its spec)."""

    label: str
    path: Path
    sha256: str
    body: str
    rotor_names: tuple[str, ...]
    sensor_names: dict[str, str | None]
    com: F64
    mass: float
    hover_ctrl: F64
    torques_present: bool
    tau_mjcf: tuple[float, ...]
    dyn_mjcf: str
    warnings: tuple[str, ...]
    size: float


@functools.lru_cache(maxsize=32)
def _check_file(label: str, path: Path, sha: str, names_json: str) -> _Checked:
    nm = _names(json.loads(names_json), str(path))
    nm["_given"] = set(json.loads(names_json).keys())
    spec = _load_spec(path)
    warnings = _drop_missing_assets(spec, path)
    for key in list(spec.keys):  # the testbed makes its own hover keyframe
        spec.delete(key)
    m = _compile(spec, path)
    body = _find_body(spec, m, nm, path)
    bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
    ids = _check_rotors(m, nm, bid, path)
    mass, com, _ = _composite(m, bid)
    if mass <= 0:
        raise ConfigError(f"{path}: body {body!r} has no mass")
    alloc = _allocation(m, ids, com)
    if np.linalg.matrix_rank(alloc) < 4:
        raise ConfigError(_rank_message(m, ids, list(nm["rotors"]), alloc, path))
    sensors: dict[str, str | None] = {}
    for key in SENSORS:
        sid = _check_sensor(m, key, nm[key], bid, nm, path)
        sensors[key] = None if sid is None else nm[key]
    # canonical names must not be taken by other elements of the file
    mapping = {nm["rotors"][i]: ROTORS[i] for i in range(4)}
    for new in mapping.values():
        other = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, new)
        if other >= 0 and (
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, other) not in mapping
        ):
            raise ConfigError(
                f"{path}: actuator {new!r} is not one of the rotors ([vehicle.names] rotors = "
                f"{list(nm['rotors'])}), but the testbed names rotor {new[-1]} so; rename it"
            )
    for key, old in sensors.items():
        other = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, key)
        if other >= 0 and old != key and key not in [v for v in sensors.values() if v]:
            raise ConfigError(
                f"{path}: sensor {key!r} is not the vehicle's {_SENSOR_KIND[key]} "
                f"([vehicle.names] {key} = {old!r}), but the testbed uses that name; rename it"
            )
    torques = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in TORQUES]
    torques_present = all(t >= 0 for t in torques)
    if any(t >= 0 for t in torques):
        for j, t in enumerate(torques):
            g = np.asarray(m.actuator_gear[t]) if t >= 0 else None
            ok = (
                g is not None
                and m.actuator_trntype[t] == mujoco.mjtTrn.mjTRN_SITE
                and np.allclose(g[:3], 0)
                and np.allclose(np.delete(g[3:], j), 0)
                and g[3 + j] == 1
            )
            if ok:
                site = int(m.actuator_trnid[t, 0])
                _, rot = _site_in_body(m, site)
                ok = np.allclose(rot, np.eye(3), atol=1e-9)
            if not ok:
                raise ConfigError(
                    f"{path}: actuators named {', '.join(TORQUES)} must be the three ideal unit "
                    "body torques on a site aligned with the body (or absent: the testbed adds "
                    "them)"
                )
    # hover thrusts: least-norm allocation of [m g, 0, 0, 0], within the limits
    g = float(np.linalg.norm(m.opt.gravity))
    f = np.linalg.pinv(alloc) @ np.array([mass * g, 0.0, 0.0, 0.0])
    lo = np.array([m.actuator_ctrlrange[a, 0] for a in ids])
    hi = np.array([m.actuator_ctrlrange[a, 1] for a in ids])
    if np.any(f > hi + 1e-9):
        warnings.append(
            f"the rotors cannot hover the vehicle: hover needs {np.max(f):.4g} N on a rotor, the "
            f"limit is {np.min(hi):.4g} N"
        )
    taus = []
    dyns = set()
    for a in ids:
        dyn = int(m.actuator_dyntype[a])
        dyns.add(_DYN_NAMES[dyn])
        taus.append(float(m.actuator_dynprm[a, 0]) if dyn != mujoco.mjtDyn.mjDYN_NONE else 0.0)
    pos = np.array([_site_in_body(m, int(m.actuator_trnid[a, 0]))[0] for a in ids])
    size = float(np.max(np.linalg.norm(pos[:, :2] - com[:2], axis=1)))
    return _Checked(
        label=label,
        path=path,
        sha256=sha,
        body=body,
        rotor_names=tuple(nm["rotors"]),
        sensor_names=sensors,
        com=com,
        mass=mass,
        hover_ctrl=np.clip(f, lo, hi),
        torques_present=torques_present,
        tau_mjcf=tuple(taus),
        dyn_mjcf="/".join(sorted(dyns)),
        warnings=tuple(warnings),
        size=size,
    )


def _checked(vehicle: Any, names: Mapping[str, Any] | None) -> _Checked:
    if isinstance(vehicle, VehicleInfo):
        label, path = vehicle.model, Path(vehicle.path)
        names = vehicle.names_given if names is None else names
    elif isinstance(vehicle, _Resolved):
        label, path = vehicle.model, vehicle.path
    else:
        label, path = resolve_vehicle(vehicle)
    given = {
        k: (list(v) if k == "rotors" else v) for k, v in (names or {}).items() if v is not None
    }
    _names(given, str(path))  # key and shape errors first
    return _check_file(label, path, model_sha256(path), json.dumps(given, sort_keys=True))


# --------------------------------------------------------------------------------------------
# building


def build_model(
    mount: Mount = "stand",
    *,
    vehicle: str | Path | VehicleInfo | None = None,
    names: Mapping[str, Any] | None = None,
    inertia_scale: tuple[float, float, float] | None = None,
    inertia: tuple[float, float, float] | None = None,
    timestep: float | None = None,
    integrator: str | None = None,
    rotor_time_constant: float | None = None,
    rotor_delay: float = 0.0,
    sensor_delay: float = 0.0,
    payload_mass: float = 0.0,
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> mujoco.MjModel:
    """Compile a vehicle with the requested mount, plant inertia, rotor dynamics and payload.

    Args:
        mount: ``"stand"`` replaces the free joint by a ball joint at the vehicle's centre of
            mass (the paper's pure rotational dynamics); ``"free"`` keeps the free joint.
        vehicle: a shipped name (default ``"quadrotor"``), an MJCF path (relative to the
            working directory), or a :class:`VehicleInfo`.
        names: the file's element names (``[vehicle.names]``: body, rotors, gyro, accel, quat,
            pos, vel); default the canonical names.
        inertia_scale: per-axis factors (x, y, z) on the body's inertia tensor (diagonal terms
            by s_i, products by sqrt(s_i s_j)).
        inertia: explicit plant diagonal inertia [kg m^2] of the vehicle body (replaces the
            file's, products of inertia dropped; exclusive with ``inertia_scale``).
        timestep: physics step [s] (default: the file's).
        integrator: ``"RK4"``, ``"Euler"``, ``"implicit"`` or ``"implicitfast"``.
        rotor_time_constant: first-order motor lag [s] (0: none; default: the file's).
        rotor_delay: transport delay of the rotor commands [s], rounded to whole physics steps
            (MuJoCo actuator ``delay`` with an ``nsample`` history buffer).
        sensor_delay: delay of the gyro, accelerometer and attitude sensor [s] (whole steps;
            MuJoCo sensor ``delay`` with an ``nsample`` history).
        payload_mass: a point payload [kg] added as a welded child body ``payload``.
        payload_offset: its position in the body frame, from the vehicle's CoM [m].

    Returns:
        The compiled model, canonical names, metadata in custom text ``quad_ctrl``.

    Raises:
        ConfigError: the vehicle file is refused (see the module docstring).
        ValueError: MuJoCo refuses the edited model, e.g. "inertia must satisfy A + B >= C".
    """
    return _build(
        mount,
        vehicle,
        names,
        inertia_scale,
        inertia,
        timestep,
        integrator,
        rotor_time_constant,
        rotor_delay,
        sensor_delay,
        payload_mass,
        payload_offset,
    )


def build_vehicle(mount: Mount = "stand", **kwargs: Any) -> QuadModel:
    """:func:`build_model` and the :class:`QuadModel` view of the result."""
    return QuadModel.from_model(build_model(mount, **kwargs))


def _build(
    mount: str,
    vehicle: Any,
    names: Mapping[str, Any] | None,
    inertia_scale: Any,
    inertia: Any,
    timestep: float | None,
    integrator: str | None,
    rotor_time_constant: float | None,
    rotor_delay: float,
    sensor_delay: float,
    payload_mass: float,
    payload_offset: Any,
) -> mujoco.MjModel:
    if mount not in ("stand", "free"):
        raise ValueError(f"unknown mount {mount!r}; valid: free, stand")
    if inertia is not None and inertia_scale is not None:
        raise ValueError("give inertia or inertia_scale, not both")
    if integrator is not None and integrator not in _INTEGRATORS:
        raise ValueError(f"unknown integrator {integrator!r}; valid: {', '.join(_INTEGRATORS)}")
    ck = _checked(vehicle, names)
    spec = _load_spec(ck.path)
    _drop_missing_assets(spec, ck.path)
    added: list[str] = []
    for key in list(spec.keys):
        spec.delete(key)
    body = spec.body(ck.body)
    # rename the rotors and sensors to the canonical names (two phases: permutations are fine)
    for i, n in enumerate(ck.rotor_names):
        spec.actuator(n).name = f"__qc_rotor{i}"
    for i in range(4):
        spec.actuator(f"__qc_rotor{i}").name = ROTORS[i]
    present = {k: v for k, v in ck.sensor_names.items() if v is not None}
    for k, v in present.items():
        spec.sensor(v).name = f"__qc_{k}"
    for k in present:
        spec.sensor(f"__qc_{k}").name = k
    imu_site = _sensor_site_name(spec, "gyro")
    for k in ("pos", "vel"):
        if k not in present:
            spec.add_sensor(
                name=k,
                type=_SENSOR_TYPES[k],
                objtype=mujoco.mjtObj.mjOBJ_SITE,
                objname=imu_site,
            )
            added.append(f"{k} sensor ({_SENSOR_KIND[k]} on site {imu_site!r})")
    # the plant inertia of the body (the file's, scaled, or replaced)
    m0 = (
        _compile(_copy_for_inertia(spec), ck.path)
        if (inertia is not None or inertia_scale is not None)
        else None
    )
    if m0 is not None:
        bid0 = mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_BODY, ck.body)
        r = _quat2mat(m0.body_iquat[bid0])
        j = r @ np.diag(m0.body_inertia[bid0]) @ r.T
        if inertia is not None:
            j = np.diag(np.asarray(inertia, dtype=float))
        else:
            d = np.diag(np.sqrt(np.asarray(inertia_scale, dtype=float)))
            j = d @ j @ d
        body.explicitinertial = True
        body.mass = float(m0.body_mass[bid0])
        body.ipos = np.array(m0.body_ipos[bid0], dtype=float)
        if np.allclose(j - np.diag(np.diag(j)), 0, atol=1e-15):
            body.iquat = [1.0, 0.0, 0.0, 0.0]
            body.inertia = np.diag(j).copy()
            body.fullinertia = [np.nan, 0, 0, 0, 0, 0]
        else:
            body.fullinertia = [j[0, 0], j[1, 1], j[2, 2], j[0, 1], j[0, 2], j[1, 2]]
    # ideal torques at the CoM, on a site aligned with the body
    if not ck.torques_present:
        site = body.add_site(name="qc_com", pos=ck.com.tolist(), quat=[1, 0, 0, 0], group=4)
        del site
        for j, n in enumerate(TORQUES):
            gear = [0.0] * 6
            gear[3 + j] = 1.0
            act = spec.add_actuator(name=n, trntype=mujoco.mjtTrn.mjTRN_SITE, target="qc_com")
            act.gear = gear
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
            act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
            act.gainprm[0] = 1.0
        added.append("torque actuators torque_x/y/z (ideal body torques at the CoM)")
    # mount
    free = [jt for jt in spec.joints if jt.type == mujoco.mjtJoint.mjJNT_FREE]
    imu_pos = _site_pos(spec, imu_site)
    if mount == "stand":
        for jt in free:
            spec.delete(jt)
        body.add_joint(name="stand", type=mujoco.mjtJoint.mjJNT_BALL, pos=ck.com.tolist())
        body.pos = [0.0, 0.0, HOVER_HEIGHT - float(ck.com[2])]
        body.quat = [1.0, 0.0, 0.0, 0.0]
        added.append(
            "stand: ball joint at the centre of mass "
            f"({', '.join(f'{v:.4g}' for v in ck.com)}) m in the body frame"
        )
    # camera and framebuffer
    if not any(c.name == "track" for c in spec.cameras):
        s = max(ck.size, 0.02)
        body.add_camera(
            name="track",
            mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
            pos=[0.0, -5.3 * s, 2.65 * s],
            xyaxes=[1, 0, 0, 0, 0.45, 0.9],
        )
        added.append("track camera")
    glob = spec.visual.global_
    if glob.offwidth < 1280 or glob.offheight < 720:
        glob.offwidth, glob.offheight = max(glob.offwidth, 1280), max(glob.offheight, 720)
        added.append("offscreen framebuffer 1280x720")
    # physics options
    if timestep is not None:
        spec.option.timestep = timestep
    if integrator is not None:
        spec.option.integrator = _INTEGRATORS[integrator]
    h = spec.option.timestep
    for name in ROTORS:
        act = spec.actuator(name)
        if rotor_time_constant is not None:
            if rotor_time_constant > 0:
                act.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
                act.dynprm[0] = rotor_time_constant
                act.actearly = True
            else:
                act.dyntype = mujoco.mjtDyn.mjDYN_NONE
        n_delay = round(rotor_delay / h)
        if n_delay > 0:
            # measured in MuJoCo 4.0.1: a ZOH history of nsample = n + 1 samples with delay
            # (n + 1) h makes the force follow ctrl exactly n physics steps later
            act.nsample = n_delay + 1
            act.delay = (n_delay + 1) * h
    n_sdelay = round(sensor_delay / h)
    if n_sdelay > 0:
        for name in ("gyro", "accel", "quat"):
            sen = spec.sensor(name)
            sen.nsample = n_sdelay + 1
            sen.delay = n_sdelay * h
    if payload_mass > 0:
        # a solid 2 cm sphere, welded to the body: mass and centre of mass change in the model
        rad = 0.02
        jp = 0.4 * payload_mass * rad * rad
        pay = body.add_body(
            name="payload", pos=(ck.com + np.asarray(payload_offset, float)).tolist()
        )
        pay.mass = payload_mass
        pay.ipos = [0.0, 0.0, 0.0]
        pay.iquat = [1.0, 0.0, 0.0, 0.0]
        pay.inertia = [jp, jp, jp]
        pay.explicitinertial = True
        pay.add_geom(
            name="payload",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[rad, 0, 0],
            contype=0,
            conaffinity=0,
            group=2,
            density=0,
            rgba=[0.9, 0.5, 0.1, 1],
        )
    meta = {
        "vehicle": ck.label,
        "path": str(ck.path),
        "sha256": ck.sha256,
        "body": ck.body,
        "names": {
            "body": ck.body,
            "rotors": list(ck.rotor_names),
            **{k: ck.sensor_names[k] for k in SENSORS},
        },
        "added": added,
        "warnings": list(ck.warnings),
        "rotor_time_constants_mjcf": list(ck.tau_mjcf),
        "rotor_dyntype_mjcf": ck.dyn_mjcf,
        "com_body": ck.com.tolist(),
        "imu_site": imu_site,
        "imu_pos_body": imu_pos.tolist(),
    }
    for t in list(spec.texts):
        if t.name == _META:
            spec.delete(t)
    spec.add_text(name=_META, data=json.dumps(meta))
    # hover keyframe: level, at the hover height, rotors at hover thrust (and their filters)
    m1 = _compile_final(spec)
    key = spec.add_key(name="hover")
    qpos = np.array(m1.qpos0, dtype=float)
    jid = int(m1.body_jntadr[mujoco.mj_name2id(m1, mujoco.mjtObj.mjOBJ_BODY, ck.body)])
    qa = int(m1.jnt_qposadr[jid])
    if mount == "free":
        qpos[qa : qa + 3] = [0.0, 0.0, HOVER_HEIGHT - float(imu_pos[2])]
        qpos[qa + 3 : qa + 7] = [1.0, 0.0, 0.0, 0.0]
    else:
        qpos[qa : qa + 4] = [1.0, 0.0, 0.0, 0.0]
    key.qpos = qpos.tolist()
    ctrl = np.zeros(m1.nu)
    act_state = np.zeros(m1.na)
    for i, name in enumerate(ROTORS):
        a = mujoco.mj_name2id(m1, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        ctrl[a] = ck.hover_ctrl[i]
        if m1.actuator_dyntype[a] != mujoco.mjtDyn.mjDYN_NONE:
            act_state[m1.actuator_actadr[a]] = ck.hover_ctrl[i]
    key.ctrl = ctrl.tolist()
    key.act = act_state.tolist()
    return _compile_final(spec)


def _compile_final(spec: mujoco.MjSpec) -> mujoco.MjModel:
    return spec.compile()  # MuJoCo's own error (e.g. "A + B >= C") propagates as ValueError


def _copy_for_inertia(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    s = spec.copy()
    for k in list(s.keys):
        s.delete(k)
    return s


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


@functools.lru_cache(maxsize=1)
def base_inertia() -> tuple[float, float, float]:
    """The shipped ``quadrotor``'s diagonal inertia [kg m^2] (x, y, z)."""
    spec = mujoco.MjSpec.from_file(str(models_dir() / "quadrotor" / "quadrotor.xml"))
    j = [float(v) for v in spec.body("quad").inertia]
    return (j[0], j[1], j[2])


# --------------------------------------------------------------------------------------------
# reading a compiled model


def _meta(model: mujoco.MjModel) -> dict[str, Any] | None:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXT, _META)
    if i < 0:
        return None
    adr, size = int(model.text_adr[i]), int(model.text_size[i])
    raw = bytes(model.text_data[adr : adr + size]).rstrip(b"\x00")
    return json.loads(raw.decode("utf-8"))


def _numeric(model: mujoco.MjModel, name: str) -> F64 | None:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    if i < 0:
        return None
    adr, size = int(model.numeric_adr[i]), int(model.numeric_size[i])
    return np.array(model.numeric_data[adr : adr + size], dtype=float)


def _k_flap(model: mujoco.MjModel) -> float | None:
    v = _numeric(model, "quad_ctrl_k_flap")
    return None if v is None or v.size != 1 else float(v[0])


def _drag(model: mujoco.MjModel) -> F64 | None:
    v = _numeric(model, "quad_ctrl_drag_coefficient")
    if v is None:
        return None
    return np.full(3, v[0]) if v.size == 1 else v[:3].copy()


@dataclass(frozen=True, slots=True)
class QuadModel:
    """Named read-only view of a compiled vehicle (addresses and physical numbers).

    Attributes:
        model: the compiled MjModel.
        mount: ``"stand"`` or ``"free"``.
        body_id: id of the vehicle body.
        qpos_quat_adr: qpos address of the body's (w, x, y, z) orientation.
        qvel_rot_adr: qvel address of the body-frame angular velocity.
        gyro_adr, accel_adr, quat_adr, pos_adr, vel_adr: sensordata addresses.
        rotor_ids: actuator ids of rotor1..4; torque_ids: ids of torque_x..z.
        mass: vehicle mass [kg] (body and welded parts, without the testbed's payload).
        inertia: diagonal of the body-frame plant inertia tensor at the CoM [kg m^2] (x, y, z).
        inertia_full: the body-frame inertia tensor at the CoM (3, 3) [kg m^2].
        com_body: the vehicle's CoM in the body frame [m] (the stand's pivot).
        vehicle: shipped name or file path; sha256: of the MJCF text (file + includes).
        body_name: the body's name; names: {canonical key: the file's name (None: added)}.
        added: what the testbed added with MjSpec; warnings: what it dropped or doubts.
        imu_site_id, imu_pos_body [m], imu_quat_body (w, x, y, z): the gyro's site.
        rotor_pos_body (4, 3) [m], rotor_axis_body (4, 3): rotor sites and thrust axes.
        rotor_yaw_coefficient (4,) [m]: signed yaw torque per newton of rotor thrust.
        thrust_min, thrust_max (4,) [N]: rotor thrust limits (ctrlrange times gear).
        allocation (4, 4): [T; tau_x; tau_y; tau_z] = A f per unit ctrl, about the CoM.
        rotor_time_constant_mjcf: the file's own first-order rotor lag [s] (0: none), before
            any override; rotor_time_constants_mjcf (4,) per rotor; rotor_dyntype_mjcf.
        rotor_time_constant: the rotor lag in this compiled model [s] (0: none).
        k_flap: rotor flapping moment per airspeed [N m/(m/s)] (None: not stated).
        drag_coefficient: linear drag force per airspeed per body axis (3,) [N/(m/s)]
            (None: not stated).
    """

    model: mujoco.MjModel
    mount: str
    body_id: int
    qpos_quat_adr: int
    qvel_rot_adr: int
    gyro_adr: int
    accel_adr: int
    quat_adr: int
    rotor_ids: tuple[int, ...]
    torque_ids: tuple[int, ...]
    mass: float
    inertia: F64
    pos_adr: int = -1
    vel_adr: int = -1
    inertia_full: F64 | None = None
    com_body: F64 | None = None
    vehicle: str = "quadrotor"
    sha256: str = ""
    body_name: str = "quad"
    names: dict[str, Any] | None = None
    added: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    imu_site_id: int = -1
    imu_pos_body: F64 | None = None
    imu_quat_body: F64 | None = None
    rotor_pos_body: F64 | None = None
    rotor_axis_body: F64 | None = None
    rotor_yaw_coefficient: F64 | None = None
    thrust_min: F64 | None = None
    thrust_max: F64 | None = None
    allocation: F64 | None = None
    rotor_time_constant_mjcf: float = 0.0
    rotor_time_constants_mjcf: tuple[float, ...] = ()
    rotor_dyntype_mjcf: str = "none"
    rotor_time_constant: float = 0.0
    k_flap: float | None = None
    drag_coefficient: F64 | None = None

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> QuadModel:
        """Read addresses and numbers from ``model`` (built by :func:`build_model`)."""
        meta = _meta(model) or {}
        body_name = meta.get("body", "quad")
        body = model.body(body_name)
        bid = int(body.id)
        if model.njnt != 1:
            raise ValueError(f"expected one joint on the quadrotor, found {model.njnt}")
        jnt = model.joint(0)
        if jnt.type[0] == mujoco.mjtJoint.mjJNT_FREE:
            mount, qa, va = "free", int(jnt.qposadr[0]) + 3, int(jnt.dofadr[0]) + 3
        elif jnt.type[0] == mujoco.mjtJoint.mjJNT_BALL:
            mount, qa, va = "stand", int(jnt.qposadr[0]), int(jnt.dofadr[0])
        else:
            raise ValueError("the quadrotor joint must be free or ball")
        mass, com, j_full = _composite(model, bid)
        rotor_ids = tuple(int(model.actuator(n).id) for n in ROTORS)
        pos, axis, yaw, tmin, tmax = [], [], [], [], []
        for a in rotor_ids:
            site = int(model.actuator_trnid[a, 0])
            p, r = _site_in_body(model, site)
            g = np.asarray(model.actuator_gear[a], dtype=float)
            pos.append(p)
            axis.append(r[:, 2])
            yaw.append(g[5] / g[2])
            lo, hi = (
                model.actuator_ctrlrange[a] if model.actuator_ctrllimited[a] else (-np.inf, np.inf)
            )
            tmin.append(lo * g[2])
            tmax.append(hi * g[2])
        gyro = model.sensor("gyro")
        imu = int(gyro.objid[0]) if int(gyro.objtype[0]) == mujoco.mjtObj.mjOBJ_SITE else -1
        imu_pos, imu_rot = _site_in_body(model, imu) if imu >= 0 else (np.zeros(3), np.eye(3))
        imu_q = np.empty(4)
        mujoco.mju_mat2Quat(imu_q, imu_rot.reshape(-1))
        taus_mjcf = tuple(meta.get("rotor_time_constants_mjcf", ()))
        if not taus_mjcf:  # a model not built here: its rotors are the file's own
            taus_mjcf = tuple(
                float(model.actuator_dynprm[a, 0]) if model.actuator_dyntype[a] else 0.0
                for a in rotor_ids
            )
        taus_now = [
            float(model.actuator_dynprm[a, 0]) if model.actuator_dyntype[a] else 0.0
            for a in rotor_ids
        ]

        def sadr(name: str) -> int:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
            return int(model.sensor_adr[i]) if i >= 0 else -1

        return cls(
            model=model,
            mount=mount,
            body_id=bid,
            qpos_quat_adr=qa,
            qvel_rot_adr=va,
            gyro_adr=sadr("gyro"),
            accel_adr=sadr("accel"),
            quat_adr=sadr("quat"),
            rotor_ids=rotor_ids,
            torque_ids=tuple(int(model.actuator(n).id) for n in TORQUES),
            mass=mass,
            inertia=np.diag(j_full).copy(),
            pos_adr=sadr("pos"),
            vel_adr=sadr("vel"),
            inertia_full=j_full,
            com_body=com,
            vehicle=str(meta.get("vehicle", "quadrotor")),
            sha256=str(meta.get("sha256", "")),
            body_name=body_name,
            names=meta.get("names"),
            added=tuple(meta.get("added", ())),
            warnings=tuple(meta.get("warnings", ())),
            imu_site_id=imu,
            imu_pos_body=imu_pos,
            imu_quat_body=imu_q,
            rotor_pos_body=np.array(pos),
            rotor_axis_body=np.array(axis),
            rotor_yaw_coefficient=np.array(yaw),
            thrust_min=np.array(tmin),
            thrust_max=np.array(tmax),
            allocation=_allocation(model, list(rotor_ids), com),
            rotor_time_constant_mjcf=max(taus_mjcf) if taus_mjcf else 0.0,
            rotor_time_constants_mjcf=taus_mjcf,
            rotor_dyntype_mjcf=str(meta.get("rotor_dyntype_mjcf", "none")),
            rotor_time_constant=max(taus_now),
            k_flap=_k_flap(model),
            drag_coefficient=_drag(model),
        )

    def hover_thrust(self) -> float:
        """Collective thrust that balances gravity, m |g| [N]."""
        return self.mass * float(np.linalg.norm(self.model.opt.gravity))

    def authority(self, thrust: float | None = None) -> F64:
        """Largest |torque| per body axis (x, y, z) [N m] the rotors make at ``thrust`` [N].

        Args:
            thrust: collective thrust (default: hover, m |g|).
        """
        from quad_ctrl.authority import torque_authority

        assert self.allocation is not None
        t = self.hover_thrust() if thrust is None else float(thrust)
        ctrl_lo = np.array([self.model.actuator_ctrlrange[a, 0] for a in self.rotor_ids])
        ctrl_hi = np.array([self.model.actuator_ctrlrange[a, 1] for a in self.rotor_ids])
        return torque_authority(self.allocation, ctrl_lo, ctrl_hi, t)

    def summary(self) -> dict[str, Any]:
        """``summary.json``'s ``vehicle``: {model, sha256, mass, inertia, added}."""
        return {
            "model": self.vehicle,
            "sha256": self.sha256,
            "mass": self.mass,
            "inertia": [float(v) for v in self.inertia],
            "added": list(self.added),
        }


# --------------------------------------------------------------------------------------------
# what a scenario needs to know about its vehicle before any run


@dataclass(frozen=True)
class VehicleInfo:
    """A vehicle as a scenario sees it at load time (plain numbers; picklable).

    Attributes:
        model: shipped name or resolved file path (as text).
        path: the MJCF file loaded.
        names_given: the ``[vehicle.names]`` mapping given (empty: canonical names).
        sha256: of the MJCF text.
        mass: [kg]; inertia: body-frame diagonal [kg m^2]; com_body [m].
        hover_thrust: m |g| [N]; authority_hover: per-axis torque authority at hover [N m].
        thrust_max: per-rotor upper limit [N]; arm: largest rotor distance from the CoM [m].
        rotor_time_constant_mjcf: the file's own rotor lag [s].
        k_flap [N m/(m/s)], drag_coefficient [N/(m/s)]: gust coefficients (None: unstated).
        added, warnings: what building adds and warns of.
        shipped: True for a shipped vehicle.
    """

    model: str
    path: str
    names_given: dict[str, Any]
    sha256: str
    mass: float
    inertia: tuple[float, float, float]
    com_body: tuple[float, float, float]
    hover_thrust: float
    authority_hover: tuple[float, float, float]
    thrust_max: tuple[float, ...]
    arm: float
    rotor_time_constant_mjcf: float
    k_flap: float | None
    drag_coefficient: tuple[float, float, float] | None
    added: tuple[str, ...]
    warnings: tuple[str, ...]
    shipped: bool

    def __hash__(self) -> int:
        return hash(
            (self.model, self.path, self.sha256, json.dumps(self.names_given, sort_keys=True))
        )

    def summary(self) -> dict[str, Any]:
        """``summary.json``'s ``vehicle``: {model, sha256, mass, inertia, added}."""
        return {
            "model": self.model,
            "sha256": self.sha256,
            "mass": self.mass,
            "inertia": list(self.inertia),
            "added": list(self.added),
        }


def inspect_vehicle(
    model: str | Path | None,
    names: Mapping[str, Any] | None = None,
    *,
    base_dir: str | Path | None = None,
    mount: Mount = "free",
) -> VehicleInfo:
    """Check a vehicle file and read its numbers (ConfigError if refused).

    Args:
        model: shipped name or MJCF path (relative to ``base_dir``); None: ``quadrotor``.
        names: ``[vehicle.names]``.
        base_dir: folder of relative paths (the scenario file's).
        mount: the mount ``added`` describes.
    """
    label, path = resolve_vehicle(model, base_dir)
    given = {k: v for k, v in (names or {}).items() if v is not None}
    return _inspect(
        label,
        str(path),
        json.dumps({k: list(v) if k == "rotors" else v for k, v in given.items()}, sort_keys=True),
        model_sha256(path),
        mount,
    )


@functools.lru_cache(maxsize=32)
def _inspect(label: str, path: str, names_json: str, sha: str, mount: str) -> VehicleInfo:
    names = json.loads(names_json)
    ck = _check_file(label, Path(path), sha, names_json)
    q = QuadModel.from_model(
        _build(
            mount,
            _Resolved(label, Path(path)),
            names,
            None,
            None,
            None,
            None,
            None,
            0.0,
            0.0,
            0.0,
            (0.0, 0.0, 0.0),
        )
    )
    auth = q.authority()
    assert q.com_body is not None
    assert q.thrust_max is not None
    assert q.rotor_pos_body is not None
    arm = float(np.max(np.linalg.norm(q.rotor_pos_body[:, :2] - q.com_body[:2], axis=1)))
    return VehicleInfo(
        model=label,
        path=path,
        names_given=names,
        sha256=sha,
        mass=q.mass,
        inertia=(float(q.inertia[0]), float(q.inertia[1]), float(q.inertia[2])),
        com_body=(float(q.com_body[0]), float(q.com_body[1]), float(q.com_body[2])),
        hover_thrust=q.hover_thrust(),
        authority_hover=(float(auth[0]), float(auth[1]), float(auth[2])),
        thrust_max=tuple(float(v) for v in q.thrust_max),
        arm=arm,
        rotor_time_constant_mjcf=q.rotor_time_constant_mjcf,
        k_flap=q.k_flap,
        drag_coefficient=None
        if q.drag_coefficient is None
        else (
            float(q.drag_coefficient[0]),
            float(q.drag_coefficient[1]),
            float(q.drag_coefficient[2]),
        ),
        added=q.added,
        warnings=ck.warnings,
        shipped=label in SHIPPED_VEHICLES,
    )


@dataclass(frozen=True)
class _Resolved:
    model: str
    path: Path
