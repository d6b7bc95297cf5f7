"""Building the vehicle with MjSpec edits (:func:`build_model`).

Canonical names, added sensors, torque actuators, the stand's ball joint at the CoM, camera,
plant inertia, rotor dynamics, payload and the hover keyframe.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from quad_ctrl.errors import ConfigError
from quad_ctrl.paths import models_dir
from quad_ctrl.vehicle.checked import _checked
from quad_ctrl.vehicle.constants import (
    _INTEGRATORS,
    _META,
    _SENSOR_KIND,
    _SENSOR_TYPES,
    HOVER_HEIGHT,
    ROTORS,
    SENSORS,
    TORQUES,
    WRENCH,
    Mount,
)
from quad_ctrl.vehicle.geometry import _quat2mat, _sensor_site_name, _site_pos
from quad_ctrl.vehicle.mjcf import _compile, _drop_missing_assets, _load_spec, _load_spec_files
from quad_ctrl.vehicle.model_cache import clean_compile, keep_model, load_model, model_key
from quad_ctrl.vehicle.quadmodel import QuadModel, VehicleInfo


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
    fluid: bool = True,
    ground: bool = False,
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
        rotor_delay: transport delay of the rotor commands [s], a whole number of physics
            steps (MuJoCo actuator ``delay`` with an ``nsample`` history buffer; ValueError
            otherwise).
        sensor_delay: delay of the gyro, accelerometer and attitude sensor [s] (whole steps;
            MuJoCo sensor ``delay`` with an ``nsample`` history; ValueError otherwise).
        payload_mass: a point payload [kg] added as a welded child body ``payload``.
        payload_offset: its position in the body frame, from the vehicle's CoM [m].
        fluid: keep the file's fluid model (``<option density= viscosity=>``); False sets
            both to 0 (``[vehicle] drag`` other than ``"mjcf_fluid"``,
            :mod:`quad_ctrl.vehicle.aero`).
        ground: add a floor plane at z = 0 and landing-gear spheres, the only geoms that touch
            (``[vehicle] ground``, free flight; :mod:`quad_ctrl.vehicle.ground`).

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
        fluid,
        ground,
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
    fluid: bool = True,
    ground: bool = False,
) -> mujoco.MjModel:
    if mount not in ("stand", "free"):
        raise ValueError(f"unknown mount {mount!r}; valid: free, stand")
    if inertia is not None and inertia_scale is not None:
        raise ValueError("give inertia or inertia_scale, not both")
    if integrator is not None and integrator not in _INTEGRATORS:
        raise ValueError(f"unknown integrator {integrator!r}; valid: {', '.join(_INTEGRATORS)}")
    ck = _checked(vehicle, names)
    spec, files_sha256 = _load_spec_files(ck.path)
    edit = (inertia_scale, inertia, timestep, integrator, rotor_time_constant, rotor_delay)
    edit += (sensor_delay, payload_mass, payload_offset, fluid, ground)
    # the compile of the same files, check and edits, kept as MJB (quad_ctrl.vehicle.model_cache)
    key = model_key("build", files_sha256, (ck, mount, *edit))
    kept = load_model(key)
    if kept is not None:
        return kept
    first = [spec]  # a compile that warned is made again from the files (never kept)
    model, clean = clean_compile(
        lambda: _edited(first.pop() if first else _load_spec(ck.path), ck, mount, *edit)
    )
    if clean:
        keep_model(key, model)
    return model


def _edited(spec: mujoco.MjSpec, ck: Any, mount: str, *edit: Any) -> mujoco.MjModel:
    """The file's spec edited as :func:`build_model` says, compiled."""
    (inertia_scale, inertia, timestep, integrator, rotor_time_constant, rotor_delay) = edit[:6]
    (sensor_delay, payload_mass, payload_offset, fluid, ground) = edit[6:]
    _drop_missing_assets(spec, ck.path)
    added: list[str] = []
    for key in list(spec.keys):
        spec.delete(key)
    body = spec.body(ck.body)
    # rename the rotors (or the wrench form's actuators) and sensors to the canonical names
    # (two phases: permutations are fine)
    canon = WRENCH if ck.form == "wrench" else ROTORS
    for i, n in enumerate(ck.rotor_names):
        spec.actuator(n).name = f"__qc_rotor{i}"
    for i in range(4):
        spec.actuator(f"__qc_rotor{i}").name = canon[i]
    for i, (lo, hi, source) in enumerate(ck.wrench_limits):
        if source != "ctrlrange":  # a moment range from the file's rotor figures
            act = spec.actuator(canon[i])
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [lo, hi]
            added.append(f"ctrlrange [{lo:.4g}, {hi:.4g}] of {canon[i]} ({source})")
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
    if not fluid:  # one drag path: the loop's linear drag or none, not MuJoCo's fluid as well
        spec.option.density = 0.0
        spec.option.viscosity = 0.0
    h = float(spec.option.timestep)
    if not (np.isfinite(h) and h > 0):
        raise ConfigError(
            f"{ck.path}: physics time step {h!r} s (the file's <option timestep>, or the "
            "timestep given) must be a positive number"
        )
    from quad_ctrl.timesteps import whole_steps_error

    for what, value in (("rotor_delay", rotor_delay), ("sensor_delay", sensor_delay)):
        msg = whole_steps_error(value, h)
        if msg is not None:
            raise ValueError(f"{what}: {msg}")
    if ck.form == "wrench" and ((rotor_time_constant or 0.0) > 0 or rotor_delay > 0):
        raise ValueError(
            f"{ck.path}: a wrench-form vehicle has no rotors: no rotor time constant or delay"
        )
    for name in ROTORS if ck.form == "rotors" else ():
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
    if ground:
        if mount != "free":
            raise ValueError("ground = true needs the free mount")
        from quad_ctrl.vehicle.ground import add_floor_and_gear

        xy = np.array([_site_pos(spec, spec.actuator(n).target)[:2] for n in ROTORS])
        added += add_floor_and_gear(spec, body, xy)
    else:  # contacts stay off (quad_ctrl.vehicle.ground)
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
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
        **(
            {"form": "wrench", "wrench_limits": [list(v) for v in ck.wrench_limits]}
            if ck.form == "wrench"
            else {}
        ),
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
    for i, name in enumerate(canon):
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


@functools.lru_cache(maxsize=1)
def base_inertia() -> tuple[float, float, float]:
    """The shipped ``quadrotor``'s diagonal inertia [kg m^2] (x, y, z)."""
    spec = _load_spec(models_dir() / "quadrotor" / "quadrotor.xml")
    j = [float(v) for v in spec.body("quad").inertia]
    return (j[0], j[1], j[2])
