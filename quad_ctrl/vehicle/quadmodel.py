"""Reading a compiled vehicle back: :class:`QuadModel` and :class:`VehicleInfo`.

:class:`QuadModel` is read from the compiled model and its metadata; :class:`VehicleInfo` holds
the plain numbers a scenario sees at load time.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from quad_ctrl.vehicle.constants import _META, F64, ROTORS, TORQUES, WRENCH
from quad_ctrl.vehicle.geometry import _allocation, _composite, _site_in_body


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
        form: ``"rotors"`` (four rotor actuators ``rotor1..4``) or ``"wrench"`` (one body
            thrust and three body moments, :mod:`quad_ctrl.vehicle.wrench`; ``rotor_ids`` are
            then the ids of thrust, moment_x..z, the four actuators the mixer drives, their
            yaw coefficients 0 and their thrust limits those of the thrust channel only).
        wrench_limits: per wrench actuator (lo, hi, source) in ctrl units (empty for rotors).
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
    form: str = "rotors"
    wrench_limits: tuple[tuple[float, float, str], ...] = ()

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
        form = str(meta.get("form", "rotors"))
        rotor_ids = tuple(
            int(model.actuator(n).id) for n in (WRENCH if form == "wrench" else ROTORS)
        )
        pos, axis, yaw, tmin, tmax = [], [], [], [], []
        for a in rotor_ids:
            site = int(model.actuator_trnid[a, 0])
            p, r = _site_in_body(model, site)
            g = np.asarray(model.actuator_gear[a], dtype=float)
            pos.append(p)
            axis.append(r[:, 2])
            yaw.append(g[5] / g[2] if form == "rotors" else 0.0)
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
            form=form,
            wrench_limits=tuple(
                (float(v[0]), float(v[1]), str(v[2])) for v in meta.get("wrench_limits", ())
            ),
        )

    def hover_thrust(self) -> float:
        """Collective thrust that balances gravity, m |g| [N]."""
        return self.mass * float(np.linalg.norm(self.model.opt.gravity))

    def authority(self, thrust: float | None = None) -> F64:
        """Largest |torque| per body axis (x, y, z) [N m] the rotors make at ``thrust`` [N].

        Args:
            thrust: collective thrust (default: hover, m |g|).
        """
        from quad_ctrl.vehicle.authority import torque_authority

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
        rotor_layout: per rotor (quad_ctrl's index 1..4): the file's actuator name, the site
            position in the body frame [m], the spin ("CCW"/"CW" seen from above: a negative
            yaw coefficient is a CCW rotor) and the signed yaw coefficient [m].
        fluid_density [kg/m^3], fluid_viscosity [Pa s]: the file's ``<option>`` fluid (used as
            the drag only with ``[vehicle] drag = "mjcf_fluid"``).
        form: ``"rotors"`` or ``"wrench"`` (:mod:`quad_ctrl.vehicle.wrench`); wrench: per
            wrench actuator its role, gear, ctrlrange, limit [N or N m] and the limit's source.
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
    rotor_layout: tuple[dict[str, Any], ...] = ()
    fluid_density: float = 0.0
    fluid_viscosity: float = 0.0
    form: str = "rotors"
    wrench: tuple[dict[str, Any], ...] = ()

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
            **(
                {}
                if self.shipped or self.form == "wrench"
                else {"rotor_layout": [dict(r) for r in self.rotor_layout]}
            ),
            **(
                {
                    "actuation_form": "wrench",
                    "wrench_actuators": [dict(w) for w in self.wrench],
                    "torque_authority_hover": list(self.authority_hover),
                }
                if self.form == "wrench"
                else {}
            ),
        }

    def layout_text(self) -> str:
        """The rotor layout as read, one line (printed once for a file not shipped)."""
        if self.form == "wrench":
            shown = [
                f"{w['actuator']} = {w['file_actuator']!r}, limit "
                f"[{w['limit'][0]:.4g}, {w['limit'][1]:.4g}] {'N' if i == 0 else 'N m'} "
                f"({w['limit_source']})"
                for i, w in enumerate(self.wrench)
            ]
            return (
                "wrench form as read (one body thrust and three body moments, no rotors; "
                f"role = actuator in the file, limit and its source): {'; '.join(shown)}"
            )
        parts = [
            f"rotor{r['index']} = {r['actuator']!r} at "
            f"({', '.join(f'{v:+.4g}' for v in r['position_body'])}) m, {r['spin']}"
            for r in self.rotor_layout
        ]
        return (
            f"rotor layout as read (index = actuator in the file, site position in the body "
            f"frame, spin seen from above, from the sign of the yaw gear): {'; '.join(parts)}"
        )
