"""Configuration of a group's vehicles: the loop's arrays, per-vehicle settings, outer loop.

Each function takes the group (:class:`quad_ctrl.sim.group.Group`) whose arrays it fills (the
group's constructor sets its fields; these write into its arrays' rows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from quad_ctrl import rotations
from quad_ctrl.controllers import rotation_kernels as R
from quad_ctrl.disturbances.library import gust_k_flap
from quad_ctrl.scenario import Scenario
from quad_ctrl.scenario.schema_vehicle import NOISE_SENSORS
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.battery import configure_battery
from quad_ctrl.sim.ground import configure_ground
from quad_ctrl.sim.initial import place_free_vehicle
from quad_ctrl.sim.mixer import Mixer
from quad_ctrl.sim.seeded import configure_imu, configure_seeded
from quad_ctrl.sim.setup import Member, initial_state
from quad_ctrl.vehicle.quadmodel import QuadModel

if TYPE_CHECKING:
    from quad_ctrl.sim.group import Group

__all__ = [
    "ModelFacts",
    "assign_slots",
    "clear_vehicle",
    "configure_imu",
    "configure_outer",
    "configure_vehicle",
    "model_facts",
    "sensor_age",
    "site_position",
]

F64 = NDArray[np.float64]


#: the streamed metrics' values before a run's first control step (the others start at zero)
_ACC_START = ((L.AC_LAST_OUT, -1.0), (L.AC_POS_LAST_OUT, -1.0), (L.AC_ALT_MIN, np.inf))

#: the per-vehicle arrays :class:`~quad_ctrl.sim.group.Group` allocates (leading axis B), all
#: zero at the start
_ROWS = ("vi", "vf", "vs", "meas", "sring", "rring", "rng", "falloc", "alloc", "alloc_inv",
         "faults", "obs", "out", "cparams", "cstate", "acc", "status", "pos0")  # fmt: skip


def clear_vehicle(g: Group, k: int) -> None:
    """Vehicle k's rows of the loop's arrays as the group allocated them.

    Before :func:`configure_vehicle` runs again for the vehicle: an agent's new episode.
    """
    for name in _ROWS:
        getattr(g, name)[k] = 0
    for col, value in _ACC_START:
        g.acc[k, col] = value
    g.settling[k] = None


def track_key(sc: Scenario) -> str:
    """What a run's disturbance wrench depends on: the models, their parameters and the seed."""
    models = [(d.cls.__module__, d.cls.__qualname__, d.params) for d in sc.disturbances]
    return repr((models, sc.file.seed))


def reference_key(g: Group, k: int) -> str:
    """What vehicle k's reference track depends on (after :func:`configure_vehicle`)."""
    sf = g.members[k].scenario.file
    return repr((sf.reference, sf.altitude, g.pos0[k].tolist(), float(g.vf[k, L.VF_G])))


def assign_slots(g: Group) -> tuple[list[int], list[int], F64, F64, int]:
    """Share the disturbance and reference windows of runs that have the same ones.

    Sets ``vi[:, VI_TRACK]``/``vi[:, VI_REF]`` and returns the group's ``track_owner`` and
    ``ref_owner`` (the vehicle whose scenario fills each slot), its zero ``track`` (slots x
    fill x TR_LEN) and ``ref`` (slots x fill // nsub + 1 x RF_LEN), and ``fill``, the physics
    steps of one track fill (:func:`fill_steps`). A sweep varying only inertia or seeds of
    other things evaluates (and keeps in memory) one copy instead of one per run.
    """
    slots: dict[tuple[str, str], int] = {}
    track_owner: list[int] = []
    ref_owner: list[int] = []
    for k, mem in enumerate(g.members):
        key_t = ("t", track_key(mem.scenario))
        if key_t not in slots:
            slots[key_t] = len(track_owner)
            track_owner.append(k)
        g.vi[k, L.VI_TRACK] = slots[key_t]
        key_r = ("r", reference_key(g, k))
        if key_r not in slots:
            slots[key_r] = len(ref_owner)
            ref_owner.append(k)
        g.vi[k, L.VI_REF] = slots[key_r]
        g.vi[k, L.VI_REF_STEP] = 1
    fill = fill_steps(g.window, len(track_owner), g.n_max + 1)
    track = np.zeros((len(track_owner), fill, L.TR_LEN))
    ref = np.zeros((len(ref_owner), fill // g.nsub + 1, L.RF_LEN))
    return track_owner, ref_owner, track, ref, fill


def fill_steps(window: int, slots: int, n_steps: int) -> int:
    """Physics steps of one track fill: whole windows, within :data:`~L.FILL_SLOT_STEPS`.

    As many ``window``-step windows as ``slots`` disturbance slots fit in the budget, at most
    :data:`~L.WINDOW_STEPS` steps (one window when the window is longer) and no more windows
    than the ``n_steps`` steps of the run need.
    """
    per_fill = min(L.WINDOW_STEPS // window, L.FILL_SLOT_STEPS // max(1, slots * window))
    return window * max(1, min(per_fill, -(-n_steps // window)))


def sensor_age(sc: Scenario) -> int:
    """Age of the readings [physics steps]: the latency plus ``sensors.delay``."""
    sf = sc.file
    latency = getattr(sf.sensors, "latency", "one_step")
    return (1 if latency == "one_step" else 0) + round(sf.sensors.delay / sf.physics.timestep)


@dataclass
class ModelFacts:
    """What configuring a vehicle reads of its compiled model (the same for every vehicle on it).

    Attributes:
        quad: the model's QuadModel; mixer: its Mixer (rotors only).
        imu: the gyro's site id; site_r: that site's rotation (3, 3) from the loop's kernel.
        rotor_lo, rotor_hi, rotor_gain: per rotor ctrl range (0, inf unlimited) and gain.
        falloc: (3, 4) body-z force per rotor thrust; hover: rotor thrusts by collective [N].
    """

    quad: QuadModel
    mixer: Mixer | None
    imu: int
    site_r: F64
    rotor_lo: F64
    rotor_hi: F64
    rotor_gain: F64
    falloc: F64
    hover: dict[float, F64]


def model_facts(g: Group, m: Any) -> ModelFacts:
    """The :class:`ModelFacts` of model ``m`` of group ``g``, read once per model.

    A group's models do not change while its vehicles are configured, and a batch on one base
    shares one model: its numbers are read once, not once per vehicle.
    """
    memo = g.facts_by_model
    hit = memo.get(id(m))
    if hit is not None and hit[0] is m:
        return hit[1]
    q = QuadModel.from_model(m)
    mixer = Mixer.from_model(m) if g.rotors else None
    imu = int(m.sensor("gyro").objid[0])
    site_r = np.empty((3, 3))
    R.quat_to_mat(np.array(m.site_quat[imu], dtype=float), site_r)  # the loop's rotation kernel
    lo, hi, gain, falloc = np.zeros(4), np.zeros(4), np.zeros(4), np.zeros((3, 4))
    if mixer is not None:
        for j, aid in enumerate(g.quad.rotor_ids):
            lo[j], hi[j] = m.actuator_ctrlrange[aid] if m.actuator_ctrllimited[aid] else (0, np.inf)
            gain[j] = m.actuator_gainprm[aid, 0]
            falloc[:, j] = mixer.alloc[0, j] * np.array([0.0, 0.0, 1.0])
    facts = ModelFacts(q, mixer, imu, site_r, lo, hi, gain, falloc, {})
    memo[id(m)] = (m, facts)
    return facts


def configure_vehicle(g: Group, k: int, mem: Member) -> None:
    """Vehicle k's configuration, actuators and initial state in group ``g``."""
    sc, sf = mem.scenario, mem.scenario.file
    q, m = g.quad, g.models[k]
    vi, vf, vs = g.vi[k], g.vf[k], g.vs[k]
    vi[L.VI_NSUB], vi[L.VI_NSTEPS] = g.nsub, sc.n_steps
    vi[L.VI_ROTORS] = 1 if g.rotors else 0
    # a wrench vehicle's channels are independent: the pseudo-inverse and clip (mixer 0) is
    # exact, the prioritized mixer's common collective shift assumes rotors
    vi[L.VI_MIXER] = 1 if sf.rotors.mixer == "prioritized" and not g.wrench else 0
    vi[L.VI_ALT] = 1 if sf.altitude is not None else 0
    vi[L.VI_EST] = {"none": 0, "complementary": 1, "mekf": 2}[sf.sensors.estimator]
    vi[L.VI_SDELAY] = sensor_age(sc)
    vi[L.VI_RDELAY] = round(sf.rotors.delay / g.h)
    vi[L.VI_NFAULT] = len(sf.faults)
    vi[L.VI_EXTERNAL] = 1 if g.external else 0
    s = sf.sensors
    std = {name: s.noise_std(name, g.period) for name in NOISE_SENSORS}  # per sample
    vi[L.VI_NOISE] = 1 if any(v > 0.0 for v in std.values()) else 0
    thrust = sf.vehicle.collective_thrust
    vf[L.VF_H], vf[L.VF_DT] = g.h, g.period
    vf[L.VF_OMEGA_MAX] = sf.limits.omega_max
    vf[L.VF_THRUST] = thrust if thrust is not None else q.hover_thrust()
    vf[L.VF_MASS_NOMINAL] = q.mass
    vf[L.VF_MASS_PLANT] = float(m.body_subtreemass[q.body_id])
    vf[L.VF_G] = float(np.linalg.norm(m.opt.gravity))
    if sf.altitude is not None:
        a = sf.altitude
        vf[L.VF_Z_REF], vf[L.VF_KP_Z], vf[L.VF_KD_Z], vf[L.VF_KI_Z] = a.z_ref, a.kp, a.kd, a.ki
    else:
        vf[L.VF_Z_REF] = float(m.key("hover").qpos[2]) if q.mount == "free" else 0.0
    vf[L.VF_K_ACC], vf[L.VF_K_ATT], vf[L.VF_K_BIAS] = s.k_acc, s.k_att, s.k_bias
    mf = model_facts(g, m)
    qm, mixer = mf.quad, mf.mixer
    tau = sf.rotors.time_constant
    if tau is None:
        tau = float(qm.rotor_time_constant_mjcf) if g.rotors else 0.0
    vf[L.VF_LAG_E] = math.exp(-g.h / tau) if tau > 0 else 0.0
    vf[L.VF_GYRO_STD], vf[L.VF_ATT_STD] = std["gyro"], std["attitude"]
    vf[L.VF_ACCEL_STD] = std["accel"]
    vf[L.VF_POS_STD], vf[L.VF_VEL_STD] = std["pos"], std["vel"]
    vf[L.VF_K_RATE : L.VF_K_RATE + 3] = sf.rate_loop.k_rate
    vf[L.VF_J_RATE : L.VF_J_RATE + 3] = sf.rate_loop.inertia
    vf[L.VF_T_AFTER] = sf.acceptance.max_att_err_after
    lim = getattr(sf.vehicle, "torque_limit", None)
    vf[L.VF_TORQUE_LIM] = np.inf if lim is None else float(lim)
    vf[L.VF_COM_BODY : L.VF_COM_BODY + 3] = getattr(qm, "com_body", np.zeros(3))
    if q.mount != "free":
        vf[L.VF_STAND_POS : L.VF_STAND_POS + 3] = m.body_pos[q.body_id]
    vf[L.VF_SITE_POS : L.VF_SITE_POS + 3] = m.site_pos[mf.imu]
    vf[L.VF_SITE_QUAT : L.VF_SITE_QUAT + 4] = m.site_quat[mf.imu]
    vf[L.VF_SITE_R : L.VF_SITE_R + 9] = mf.site_r.ravel()
    configure_seeded(g, k, sc)
    # actuators: nothing from the keyframe's controls (ideal torque flies no rotor thrust)
    g.ctrl[k, :] = 0.0
    vs[L.VS_EFF : L.VS_EFF + 4] = 1.0
    if mixer is not None:
        g.alloc[k], g.alloc_inv[k] = mixer.alloc, mixer.alloc_inv
        vf[L.VF_ROTOR_LO : L.VF_ROTOR_LO + 4] = mf.rotor_lo
        vf[L.VF_ROTOR_HI : L.VF_ROTOR_HI + 4] = mf.rotor_hi
        vf[L.VF_ROTOR_GAIN : L.VF_ROTOR_GAIN + 4] = mf.rotor_gain
        g.falloc[k] = mf.falloc
        thrust_n = float(vf[L.VF_THRUST])
        if thrust_n not in mf.hover:
            mf.hover[thrust_n] = mixer.allocate(thrust_n, np.zeros(3))[0]
        f0 = mf.hover[thrust_n]
        vs[L.VS_F_CMD : L.VS_F_CMD + 4] = f0
        vs[L.VS_F_ACT : L.VS_F_ACT + 4] = f0
        vs[L.VS_THRUST] = vf[L.VF_THRUST]
        g.rring[k, :, :] = f0
        g.ctrl[k, list(q.rotor_ids)] = f0 / vf[L.VF_ROTOR_GAIN : L.VF_ROTOR_GAIN + 4]
    for fi, f in enumerate(sorted(sf.faults, key=lambda f: (round(f.t / g.h), f.rotor))):
        g.faults[k, fi] = (round(f.t / g.h), f.rotor - 1, f.effectiveness)
    # initial state
    q0, w0 = initial_state(sc)
    g.qpos[k, q.qpos_quat_adr : q.qpos_quat_adr + 4] = q0
    g.qvel[k, q.qvel_rot_adr : q.qvel_rot_adr + 3] = w0
    if q.mount == "free":  # initial.position / velocity, or the reference's start
        site, qa, va = vf[L.VF_SITE_POS : L.VF_SITE_POS + 3], q.qpos_quat_adr, q.qvel_rot_adr
        origin, vel = g.qpos[k, qa - 3 : qa], g.qvel[k, va - 3 : va]
        if place_free_vehicle(sf, origin, vel, site, q0, w0) and sf.altitude is None:
            vf[L.VF_Z_REF] = origin[2] + (rotations.quat_to_matrix(q0) @ site)[2]  # site's z
    if mem.law is not None:
        g.cparams[k, : mem.law.params.shape[0]] = mem.law.params
    configure_ground(g, k, m, sc)
    configure_battery(g, k, m, sc)
    configure_outer(g, k, mem, q0)


def site_position(g: Group, k: int, r_world_body: F64) -> F64:
    """World position [m] of vehicle k's imu site at attitude ``r_world_body`` (its qpos).

    Free flight: origin + R r_site; on the stand: pivot + R (r_site - c), c the centre of mass.
    """
    vf, q = g.vf[k], g.quad
    site = vf[L.VF_SITE_POS : L.VF_SITE_POS + 3]
    if q.mount == "free":
        return g.qpos[k, 0:3] + r_world_body @ site
    com = vf[L.VF_COM_BODY : L.VF_COM_BODY + 3]
    return vf[L.VF_STAND_POS : L.VF_STAND_POS + 3] + r_world_body @ (site - com)


def configure_outer(g: Group, k: int, mem: Member, q0: F64) -> None:
    """Outer loop, drag and flapping coefficients, and the step of the metrics."""
    from quad_ctrl.position.gains import altitude_gains, position_gains
    from quad_ctrl.references import step_spec
    from quad_ctrl.scenario.schema_flight import POSITION_REFERENCES
    from quad_ctrl.settling import settling_rule

    sc, sf = mem.scenario, mem.scenario.file
    vi, vf = g.vi[k], g.vf[k]
    # where the imu site starts (the reference's start point)
    r0 = rotations.quat_to_matrix(q0)
    g.pos0[k] = site_position(g, k, r0)
    posref = sf.reference.type in POSITION_REFERENCES
    vi[L.VI_POSREF] = 1 if posref else 0
    mass = vf[L.VF_MASS_NOMINAL]
    if posref:
        vf[L.VF_OUTER_GAINS : L.VF_OUTER_GAINS + 8] = position_gains(sf.position, mass)
    elif sf.altitude is not None:
        vf[L.VF_OUTER_GAINS : L.VF_OUTER_GAINS + 8] = altitude_gains(sf.altitude, mass)
    # aerodynamics: the vehicle's drag (one path, quad_ctrl.vehicle.aero) and the gusts'
    # flapping moment per air-relative speed (the largest k_flap over the gust entries)
    drag = sc.drag
    vf[L.VF_DRAG : L.VF_DRAG + 3] = drag.coeff_body
    vi[L.VI_DRAG] = 1 if drag.applied_by_loop else 0
    flaps = [gust_k_flap(d.params) for d in sc.disturbances if d.cls.moves_air]
    vf[L.VF_K_FLAP] = max([*flaps, 0.0])
    step = step_spec(sc, g.pos0[k])
    rule = g.settling[k] = settling_rule(sc, step)
    vf[L.VF_BAND], vf[L.VF_SETTLE_T0] = rule.band, rule.event_time
    vf[L.VF_POS_BAND] = np.inf if rule.position_band is None else rule.position_band
    g.acc[k, [L.AC_PROG_PREV, L.AC_T_PREV, L.AC_T10, L.AC_T90]] = np.nan
    g.acc[k, L.AC_PROG_MAX] = -np.inf
    if step is None:
        vi[L.VI_STEP] = 0
    elif hasattr(step, "axis_body"):
        vi[L.VI_STEP] = 1
        vf[L.VF_STEP_T], vf[L.VF_STEP_ANGLE] = step.t_step, step.angle
        half = -0.5 * step.angle
        back = np.concatenate([[np.cos(half)], np.sin(half) * np.asarray(step.axis_body)])
        vf[L.VF_STEP_Q_BEFORE : L.VF_STEP_Q_BEFORE + 4] = rotations.quat_mul(step.quat_after, back)
        vf[L.VF_STEP_AXIS : L.VF_STEP_AXIS + 3] = np.asarray(step.axis_body) / np.linalg.norm(
            step.axis_body
        )
    else:
        vi[L.VI_STEP] = 2
        vf[L.VF_STEP_T] = step.t_step
        vf[L.VF_STEP_P0 : L.VF_STEP_P0 + 3] = step.start_world
        vf[L.VF_STEP_P1 : L.VF_STEP_P1 + 3] = step.target_world
