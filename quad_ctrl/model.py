"""Build the simulated vehicle from the MJCF (mount, plant inertia) and read it by name."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from quad_ctrl.paths import models_dir

__all__ = ["QuadModel", "base_inertia", "build_model"]

Mount = Literal["stand", "free"]

ROTORS = ("rotor1", "rotor2", "rotor3", "rotor4")
TORQUES = ("torque_x", "torque_y", "torque_z")


@functools.lru_cache(maxsize=1)
def base_inertia() -> tuple[float, float, float]:
    """The MJCF's diagonal inertia of body ``quad`` [kg m^2] (x, y, z)."""
    spec = mujoco.MjSpec.from_file(str(models_dir() / "quadrotor" / "quadrotor.xml"))
    j = [float(v) for v in spec.body("quad").inertia]
    return (j[0], j[1], j[2])


def build_model(
    mount: Mount = "stand",
    *,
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
    """Compile the quadrotor scene with the requested mount and plant inertia.

    Args:
        mount: ``"stand"`` replaces the free joint by a ball joint at the centre of mass (the
            paper's pure rotational dynamics); ``"free"`` keeps the free joint.
        inertia_scale: per-axis factors (x, y, z) applied to the MJCF's diagonal inertia.
        inertia: explicit plant diagonal inertia [kg m^2] (replaces the MJCF's; exclusive with
            ``inertia_scale``).
        timestep: physics step [s] (default: the MJCF's).
        integrator: ``"RK4"``, ``"Euler"``, ``"implicit"`` or ``"implicitfast"``.
        rotor_time_constant: first-order motor lag [s] (0: none; default: the MJCF's).
        rotor_delay: transport delay of the rotor commands [s], rounded to whole physics steps
            (MuJoCo actuator ``delay`` with an ``nsample`` history buffer; tested in steps).
        sensor_delay: delay of the gyro, accelerometer and attitude sensor [s] (whole steps;
            MuJoCo sensor ``delay`` with an ``nsample`` history).
        payload_mass: a point payload [kg] added as a welded child body ``payload``.
        payload_offset: its position in the body frame [m].

    Returns:
        The compiled model. MuJoCo's own compile error (e.g. "inertia must satisfy A + B >= C")
        propagates as ValueError.
    """
    spec = mujoco.MjSpec.from_file(str(models_dir() / "quadrotor" / "scene.xml"))
    body = spec.body("quad")
    if inertia is not None and inertia_scale is not None:
        raise ValueError("give inertia or inertia_scale, not both")
    if inertia is not None:
        body.inertia = np.asarray(inertia, dtype=float)
    elif inertia_scale is not None:
        body.inertia = np.asarray(body.inertia, dtype=float) * np.asarray(inertia_scale, float)
    if mount == "stand":
        root = spec.joint("root")
        spec.delete(root)
        body.add_joint(name="stand", type=mujoco.mjtJoint.mjJNT_BALL, pos=[0, 0, 0])
        key = spec.key("hover")
        key.qpos = [1.0, 0.0, 0.0, 0.0]
    elif mount != "free":
        raise ValueError(f"unknown mount {mount!r}; valid: free, stand")
    if timestep is not None:
        spec.option.timestep = timestep
    h = spec.option.timestep
    for name in ROTORS:
        act = spec.actuator(name)
        if rotor_time_constant is not None:
            if rotor_time_constant > 0:
                act.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
                act.dynprm[0] = rotor_time_constant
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
    if rotor_time_constant is not None and rotor_time_constant <= 0:
        key = spec.key("hover")
        key.act = []
    if payload_mass > 0:
        # a solid 2 cm sphere, welded to the body: mass and centre of mass change in the model
        r = 0.02
        j = 0.4 * payload_mass * r * r
        pay = body.add_body(name="payload", pos=list(payload_offset))
        pay.mass = payload_mass
        pay.ipos = [0.0, 0.0, 0.0]
        pay.iquat = [1.0, 0.0, 0.0, 0.0]
        pay.inertia = [j, j, j]
        pay.explicitinertial = True
        pay.add_geom(
            name="payload",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[r, 0, 0],
            contype=0,
            conaffinity=0,
            group=2,
            density=0,
            rgba=[0.9, 0.5, 0.1, 1],
        )
    if integrator is not None:
        spec.option.integrator = _INTEGRATORS[integrator]
    return spec.compile()


_INTEGRATORS = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


@dataclass(frozen=True, slots=True)
class QuadModel:
    """Named read-only view of a compiled quadrotor model (addresses and physical numbers).

    Attributes:
        model: the compiled MjModel.
        mount: ``"stand"`` or ``"free"``.
        body_id: id of body ``quad``.
        qpos_quat_adr: qpos address of the body's (w, x, y, z) orientation.
        qvel_rot_adr: qvel address of the body-frame angular velocity.
        gyro_adr, accel_adr, quat_adr: sensordata addresses.
        rotor_ids: actuator ids of rotor1..4; torque_ids: ids of torque_x..z.
        mass: body mass [kg]; inertia: plant diagonal inertia [kg m^2] (x, y, z).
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
    inertia: NDArray[np.float64]

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> QuadModel:
        """Read addresses by name from ``model``."""
        body = model.body("quad")
        if model.njnt != 1:
            raise ValueError(f"expected one joint on the quadrotor, found {model.njnt}")
        jnt = model.joint(0)
        if jnt.type[0] == mujoco.mjtJoint.mjJNT_FREE:
            mount, qa, va = "free", int(jnt.qposadr[0]) + 3, int(jnt.dofadr[0]) + 3
        elif jnt.type[0] == mujoco.mjtJoint.mjJNT_BALL:
            mount, qa, va = "stand", int(jnt.qposadr[0]), int(jnt.dofadr[0])
        else:
            raise ValueError("the quadrotor joint must be free or ball")
        return cls(
            model=model,
            mount=mount,
            body_id=int(body.id),
            qpos_quat_adr=qa,
            qvel_rot_adr=va,
            gyro_adr=int(model.sensor("gyro").adr[0]),
            accel_adr=int(model.sensor("accel").adr[0]),
            quat_adr=int(model.sensor("quat").adr[0]),
            rotor_ids=tuple(int(model.actuator(n).id) for n in ROTORS),
            torque_ids=tuple(int(model.actuator(n).id) for n in TORQUES),
            mass=float(body.mass[0]),
            inertia=np.array(body.inertia, dtype=float),
        )

    def hover_thrust(self) -> float:
        """Collective thrust that balances gravity, m |g| [N]."""
        return self.mass * float(np.linalg.norm(self.model.opt.gravity))
