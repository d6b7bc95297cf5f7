"""The closed loop of B >= 1 vehicles: set-up, windows of physics steps, and outcomes.

:func:`run_loop` is the only way a scenario is simulated (``run``, ``sweep``, ``analyze``,
``bench`` and the environments' reference runs go through it). Runs that can share one
``mujoco.batch.Batch`` (same model structure, control period and law) form a group; a group of
one steps a plain ``MjData``. Per-vehicle differences a group carries: plant inertia, initial
state, disturbances, reference, sensor noise/bias/delay, rotor lag/delay/faults, mixer,
altitude hold, limits, controller parameters (compiled laws) and the run's duration.

Disturbances and references are evaluated window by window (a few thousand physics steps), so
memory does not grow with the duration except for the optional per-control-step log.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import mujoco
import numpy as np
from mujoco import batch as mjbatch
from numpy.typing import NDArray

from quad_ctrl import rotations
from quad_ctrl.controllers import Command, Controller, Observation
from quad_ctrl.controllers import kernel_api as KA
from quad_ctrl.mixer import Mixer
from quad_ctrl.model import QuadModel
from quad_ctrl.scenario import Scenario
from quad_ctrl.sim import drivers
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.outcome import (
    TERMINATIONS,
    Outcome,
    command_into,
    describe,
    metrics_from_acc,
)
from quad_ctrl.sim.setup import (
    Member,
    initial_state,
    member,
    plant_models,
    structure,
)

__all__ = ["TERMINATIONS", "Outcome", "initial_state", "run_loop"]

F64 = NDArray[np.float64]

#: physics steps per window (disturbance and reference tracks are evaluated per window)
WINDOW_STEPS = 2048


#: reference track columns: (offset in ``ref``, key of quad_ctrl.references.reference_tracks, width)
_REF_COLUMNS = (
    (L.RF_QUAT, "quat_ref_wxyz", 4),
    (L.RF_OMEGA, "omega_ref_body", 3),
    (L.RF_ALPHA, "alpha_ref_body", 3),
    (L.RF_POS, "pos_ref_world", 3),
    (L.RF_VEL, "vel_ref_world", 3),
    (L.RF_ACC, "acc_ref_world", 3),
    (L.RF_JERK, "jerk_ref_world", 3),
    (L.RF_SNAP, "snap_ref_world", 3),
    (L.RF_YAW, "yaw_ref", 1),
    (L.RF_YAW_RATE, "yaw_rate_ref", 1),
    (L.RF_YAW_ACC, "yaw_acc_ref", 1),
)


def _failed_before_start(m: Member) -> Outcome:
    """The outcome of a run whose controller could not even be built (a plugin's error)."""
    acc = np.zeros(L.AC_LEN)
    sf = m.scenario.file
    spec = m.scenario.controller(m.label)
    return Outcome(
        label=m.label,
        controller=spec.name,
        termination="controller_error",
        termination_time=0.0,
        message=f"controller {m.label!r} raised before the run: {m.error}",
        metrics=metrics_from_acc(acc, sf.control.period, sf.metrics.settling_band, False, False),
        peak_error_after=float("nan"),
        altitude_peak_error=float("nan"),
        altitude_min=None,
        quat_final_wxyz=np.full(4, np.nan),
        log=None,
        plant_inertia=np.full(3, np.nan),
        controller_inertia=None,
        has_observer=bool(spec.cls.has_observer),
        rotors=sf.vehicle.actuation == "rotors",
    )


class _PythonLawError(Exception):
    """A Python controller raised inside a batch (the batch is rerun run by run)."""


def run_loop(
    runs: Sequence[tuple[Scenario, str]],
    *,
    record: bool = False,
    nthread: int = 0,
    force_python: bool = False,
    batch: bool = True,
    poll: Callable[[], None] | None = None,
) -> list[Outcome]:
    """Simulate each (scenario, controller label) run; outcomes in the order given.

    Args:
        runs: the runs.
        record: keep the per-control-step log (single runs, outputs); sweeps stream metrics only.
        nthread: threads of ``mujoco.batch`` (0: all cores).
        force_python: run every law through its numpy ``compute`` (tests, benchmarks).
        batch: group runs into batches (False: every run alone, B = 1).
        poll: called between windows of physics steps; default
            :func:`quad_ctrl.signals.raise_if_requested` (a pending SIGINT/SIGTERM ends the
            run there, as :class:`~quad_ctrl.signals.Interrupted`).
    """
    if poll is None:
        from quad_ctrl import signals

        poll = signals.raise_if_requested
    members = [member(sc, lab, force_python) for sc, lab in runs]
    groups: dict[Any, list[int]] = {}
    out: list[Outcome | None] = [None] * len(members)
    for idx, m in enumerate(members):
        if m.error is not None:
            out[idx] = _failed_before_start(m)
            continue
        key = structure(m) if batch else ("alone", idx)
        groups.setdefault(key, []).append(idx)
    for idxs in groups.values():
        try:
            res = _Group([members[j] for j in idxs], record, nthread, poll).run()
        except _PythonLawError:
            # attribute the error: the same runs one at a time
            res = [_Group([members[j]], record, nthread, poll).run()[0] for j in idxs]
        for j, r in zip(idxs, res, strict=True):
            out[j] = r
    return [r for r in out if r is not None]


# --------------------------------------------------------------------------------------------
# one group


class _Group:
    """B runs of one structure: the model, the batch (or MjData) and the loop's arrays."""

    def __init__(
        self,
        members: list[Member],
        record: bool,
        nthread: int,
        poll: Callable[[], None] | None,
        *,
        agent: tuple[mujoco.MjModel, mujoco.MjData] | None = None,
    ) -> None:
        self.members = members
        self.poll = poll
        self.B = n = len(members)
        sc0 = members[0].scenario
        # each run's model made the same way alone or in a batch: bit-identical numbers
        if agent is not None:  # a Session: the caller's model and data, the caller's commands
            self.models, one_base = [agent[0]], True
        else:
            self.models, one_base = plant_models([mem.scenario for mem in members])
        self.inertias = [
            np.array(mk.body_inertia[QuadModel.from_model(mk).body_id]) for mk in self.models
        ]
        self.model = self.models[0]
        self.quad = QuadModel.from_model(self.model)
        self.rotors = sc0.file.vehicle.actuation == "rotors"
        self.nsub = sc0.n_sub
        self.period = sc0.file.control.period
        self.h = float(self.model.opt.timestep)
        self.n_steps = np.array([m.scenario.n_steps for m in members], dtype=np.int64)
        self.n_max = int(self.n_steps.max())
        law = members[0].law
        self.law = law
        self.external = law is None
        if agent is not None:
            self.has_observer = False
            self.pyctrl = None
        else:
            spec0 = sc0.controller(members[0].label)
            self.has_observer = bool(spec0.cls.has_observer)
        if agent is not None:
            pass
        elif self.external:  # one numpy controller for the whole batch
            self.pyctrl: Controller | None = spec0.cls(spec0.params, dt=self.period, batch_size=n)
            self.pyctrl.reset()
        else:
            self.pyctrl = None
        m = self.model
        if n == 1:
            self.batch = None
            self.data = mujoco.MjData(m) if agent is None else agent[1]
            d = self.data
            if agent is None:
                mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
            self.qpos, self.qvel = d.qpos.reshape(1, -1), d.qvel.reshape(1, -1)
            self.ctrl = d.ctrl.reshape(1, -1)
            self.qfrc = d.qfrc_applied.reshape(1, -1)
            self.xfrc = d.xfrc_applied.reshape(1, m.nbody, 6)
            self.warn = d.warning.number.reshape(1, -1)
            self.time = np.zeros(1)
        else:
            self.data = None
            b = mjbatch.Batch(m, nsim=n, nthread=nthread)
            if len({id(mk) for mk in self.models}) > 1:
                if one_base:
                    # one model, per-run inertia (mj_setConst per run, as a single run's model
                    # is made): the cheaper batch layout, the same numbers
                    inert = b.expand("body_inertia")
                    for k, jk in enumerate(self.inertias):
                        inert[k, self.quad.body_id] = jk
                    b.set_const()
                else:
                    b.set_models(self.models)
            b.reset(keyframe=m.key("hover").id)
            self.batch = b
            self.qpos, self.qvel, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
            self.qfrc, self.xfrc = b.bind("qfrc_applied"), b.bind("xfrc_applied")
            self.time = b.bind("time")
            self.warn = b.warning[:, :, 1]
        self._arrays(record)
        for k, mem in enumerate(members):
            self._setup(k, mem)
        if self.batch is not None:
            self.batch.forward()
        else:
            mujoco.mj_forward(m, self.data)

    # -- arrays ---------------------------------------------------------------------------------
    def _arrays(self, record: bool) -> None:
        n, q = self.B, self.quad
        mem = self.members
        adr = np.zeros(L.AD_LEN, dtype=np.int64)
        adr[L.AD_QPOS_QUAT], adr[L.AD_QVEL_ROT] = q.qpos_quat_adr, q.qvel_rot_adr
        adr[L.AD_BODY], adr[L.AD_FREE] = q.body_id, 1 if q.mount == "free" else 0
        adr[L.AD_ROTOR : L.AD_ROTOR + 4] = q.rotor_ids
        adr[L.AD_TORQUE : L.AD_TORQUE + 3] = q.torque_ids
        self.adr = adr
        self.vi = np.zeros((n, L.VI_LEN), dtype=np.int64)
        self.vf = np.zeros((n, L.VF_LEN))
        self.vs = np.zeros((n, L.VS_LEN))
        self.meas = np.zeros((n, L.MS_LEN))
        sdelay = [self._sensor_age(m.scenario) for m in mem]
        rdelay = [round(m.scenario.file.rotors.delay / self.h) for m in mem]
        self.sring = np.zeros((n, max(sdelay) + 1, L.SR_LEN))
        self.rring = np.zeros((n, max(rdelay) + 1, 4))
        self.rng = np.zeros(n, dtype=np.uint64)
        self.falloc = np.zeros((n, 3, 4))
        self.alloc = np.zeros((n, 4, 4))
        self.alloc_inv = np.zeros((n, 4, 4))
        nf = max([len(m.scenario.file.faults) for m in mem] + [1])
        self.faults = np.zeros((n, nf, 3))
        self.window = max(1, WINDOW_STEPS // self.nsub) * self.nsub
        self.track = np.zeros((n, self.window, L.TR_LEN))
        self.ref = np.zeros((n, self.window // self.nsub + 1, L.RF_LEN))
        self.obs = np.zeros((n, KA.OBS_LEN))
        self.out = np.zeros((n, KA.OUT_LEN))
        law = self.law
        np_ = 1 if law is None else law.params.shape[0]
        ns = 1 if law is None else max(law.state_size, 1)
        self.cparams = np.zeros((n, np_))
        self.cstate = np.zeros((n, ns))
        self.acc = np.zeros((n, L.AC_LEN))
        self.acc[:, L.AC_LAST_OUT] = -1.0
        self.acc[:, L.AC_ALT_MIN] = np.inf
        rows = self.n_max // self.nsub if record else 0
        self.log = np.zeros((n, rows, L.LG_LEN))
        self.status = np.zeros((n, L.ST_LEN), dtype=np.int64)
        self.pos0 = np.zeros((n, 3))

    @staticmethod
    def _sensor_age(sc: Scenario) -> int:
        """Age of the readings [physics steps]: the latency plus ``sensors.delay``."""
        sf = sc.file
        latency = getattr(sf.sensors, "latency", "one_step")
        return (1 if latency == "one_step" else 0) + round(sf.sensors.delay / sf.physics.timestep)

    def _setup(self, k: int, mem: Member) -> None:
        sc, sf = mem.scenario, mem.scenario.file
        q, m = self.quad, self.models[k]
        vi, vf, vs = self.vi[k], self.vf[k], self.vs[k]
        vi[L.VI_NSUB], vi[L.VI_NSTEPS] = self.nsub, sc.n_steps
        vi[L.VI_ROTORS] = 1 if self.rotors else 0
        vi[L.VI_MIXER] = 1 if sf.rotors.mixer == "prioritized" else 0
        vi[L.VI_ALT] = 1 if sf.altitude is not None else 0
        vi[L.VI_EST] = 1 if sf.sensors.estimator == "complementary" else 0
        vi[L.VI_SDELAY] = self._sensor_age(sc)
        vi[L.VI_RDELAY] = round(sf.rotors.delay / self.h)
        vi[L.VI_NFAULT] = len(sf.faults)
        vi[L.VI_EXTERNAL] = 1 if self.external else 0
        s = sf.sensors
        vi[L.VI_NOISE] = 1 if (s.gyro_noise_std or s.attitude_noise_std or s.accel_noise_std) else 0
        thrust = sf.vehicle.collective_thrust
        vf[L.VF_H], vf[L.VF_DT] = self.h, self.period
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
        vf[L.VF_K_ACC], vf[L.VF_K_ATT] = s.k_acc, s.k_att
        tau = sf.rotors.time_constant
        if tau is None:
            tau = float(QuadModel.from_model(m).rotor_time_constant_mjcf) if self.rotors else 0.0
        vf[L.VF_LAG_E] = math.exp(-self.h / tau) if tau > 0 else 0.0
        vf[L.VF_GYRO_STD], vf[L.VF_ATT_STD] = s.gyro_noise_std, s.attitude_noise_std
        vf[L.VF_ACCEL_STD] = s.accel_noise_std
        vf[L.VF_K_RATE : L.VF_K_RATE + 3] = sf.rate_loop.k_rate
        vf[L.VF_J_RATE : L.VF_J_RATE + 3] = sf.rate_loop.inertia
        vf[L.VF_BAND] = sf.metrics.settling_band
        vf[L.VF_T_AFTER] = sf.acceptance.max_att_err_after
        lim = getattr(sf.vehicle, "torque_limit", None)
        vf[L.VF_TORQUE_LIM] = np.inf if lim is None else float(lim)
        if q.mount != "free":
            vf[L.VF_STAND_POS : L.VF_STAND_POS + 3] = m.body_pos[q.body_id]
        imu = int(m.sensor("gyro").objid[0])
        vf[L.VF_SITE_POS : L.VF_SITE_POS + 3] = m.site_pos[imu]
        vf[L.VF_SITE_QUAT : L.VF_SITE_QUAT + 4] = m.site_quat[imu]
        # disturbances, then the per-run gyro bias, from the scenario's generator (file order)
        rng = np.random.default_rng(sf.seed)
        dists = [d.cls(d.params) for d in sc.disturbances]
        for dist in dists:
            dist.reset(rng)
        bias = np.asarray(s.gyro_bias, dtype=float)
        if s.gyro_bias_std > 0:
            bias = bias + rng.normal(0.0, s.gyro_bias_std, 3)
        vf[L.VF_GYRO_BIAS : L.VF_GYRO_BIAS + 3] = bias
        self.rng[k] = np.uint64(sf.seed) ^ np.uint64(0x5DEECE66D)
        # actuators
        vs[L.VS_EFF : L.VS_EFF + 4] = 1.0
        if self.rotors:
            mixer = Mixer.from_model(m)
            self.alloc[k], self.alloc_inv[k] = mixer.alloc, mixer.alloc_inv
            for j, aid in enumerate(q.rotor_ids):
                lo, hi = m.actuator_ctrlrange[aid] if m.actuator_ctrllimited[aid] else (0, np.inf)
                vf[L.VF_ROTOR_LO + j], vf[L.VF_ROTOR_HI + j] = lo, hi
                vf[L.VF_ROTOR_GAIN + j] = m.actuator_gainprm[aid, 0]
                self.falloc[k, :, j] = mixer.alloc[0, j] * np.array([0.0, 0.0, 1.0])
            f0, _ = mixer.allocate(vf[L.VF_THRUST], np.zeros(3))
            vs[L.VS_F_CMD : L.VS_F_CMD + 4] = f0
            vs[L.VS_F_ACT : L.VS_F_ACT + 4] = f0
            vs[L.VS_THRUST] = vf[L.VF_THRUST]
            self.rring[k, :, :] = f0
            self.ctrl[k, list(q.rotor_ids)] = f0 / vf[L.VF_ROTOR_GAIN : L.VF_ROTOR_GAIN + 4]
        for fi, f in enumerate(sorted(sf.faults, key=lambda f: (round(f.t / self.h), f.rotor))):
            self.faults[k, fi] = (round(f.t / self.h), f.rotor - 1, f.effectiveness)
        # initial state
        q0, w0 = initial_state(sc)
        self.qpos[k, q.qpos_quat_adr : q.qpos_quat_adr + 4] = q0
        self.qvel[k, q.qvel_rot_adr : q.qvel_rot_adr + 3] = w0
        if mem.law is not None:
            self.cparams[k, : mem.law.params.shape[0]] = mem.law.params
        self._setup_outer(k, mem, q0)

    def _setup_outer(self, k: int, mem: Member, q0: F64) -> None:
        """Outer loop, gust drag, position/velocity noise and the step of the metrics."""
        from quad_ctrl.position import altitude_gains, position_gains
        from quad_ctrl.references import step_spec
        from quad_ctrl.scenario import POSITION_REFERENCES

        sc, sf = mem.scenario, mem.scenario.file
        vi, vf, q = self.vi[k], self.vf[k], self.quad
        # where the imu site starts (the reference's start point)
        r0 = rotations.quat_to_matrix(q0)
        origin = self.qpos[k, 0:3] if q.mount == "free" else vf[L.VF_STAND_POS : L.VF_STAND_POS + 3]
        self.pos0[k] = origin + r0 @ vf[L.VF_SITE_POS : L.VF_SITE_POS + 3]
        posref = sf.reference.type in POSITION_REFERENCES
        vi[L.VI_POSREF] = 1 if posref else 0
        mass = vf[L.VF_MASS_NOMINAL]
        if posref:
            vf[L.VF_OUTER_GAINS : L.VF_OUTER_GAINS + 8] = position_gains(sf.position, mass)
        elif sf.altitude is not None:
            vf[L.VF_OUTER_GAINS : L.VF_OUTER_GAINS + 8] = altitude_gains(sf.altitude, mass)
        s = sf.sensors
        vf[L.VF_POS_STD] = getattr(s, "pos_noise_std", 0.0)
        vf[L.VF_VEL_STD] = getattr(s, "vel_noise_std", 0.0)
        if vf[L.VF_POS_STD] > 0 or vf[L.VF_VEL_STD] > 0:
            vi[L.VI_NOISE] = 1
        w = sc.wrench_tracks(np.zeros(1), np.random.default_rng(sf.seed))
        vf[L.VF_DRAG : L.VF_DRAG + 3] = w.drag_coeff_body
        vi[L.VI_DRAG] = 1 if np.any(w.drag_coeff_body > 0) else 0
        step = step_spec(sc, self.pos0[k])
        self.acc[k, [L.AC_PROG_PREV, L.AC_T_PREV, L.AC_T10, L.AC_T90]] = np.nan
        self.acc[k, L.AC_PROG_MAX] = -np.inf
        if step is None:
            vi[L.VI_STEP] = 0
        elif hasattr(step, "axis_body"):
            vi[L.VI_STEP] = 1
            vf[L.VF_STEP_T], vf[L.VF_STEP_ANGLE] = step.t_step, step.angle
            half = -0.5 * step.angle
            back = np.concatenate([[np.cos(half)], np.sin(half) * np.asarray(step.axis_body)])
            vf[L.VF_STEP_Q_BEFORE : L.VF_STEP_Q_BEFORE + 4] = rotations.quat_mul(
                step.quat_after, back
            )
            vf[L.VF_STEP_AXIS : L.VF_STEP_AXIS + 3] = np.asarray(step.axis_body) / np.linalg.norm(
                step.axis_body
            )
        else:
            vi[L.VI_STEP] = 2
            vf[L.VF_STEP_T] = step.t_step
            vf[L.VF_STEP_P0 : L.VF_STEP_P0 + 3] = step.start_world
            vf[L.VF_STEP_P1 : L.VF_STEP_P1 + 3] = step.target_world

    # -- tracks -----------------------------------------------------------------------------------
    def _fill_window(self, i0: int, i_end: int) -> None:
        """Disturbance wrench of steps i0 .. i_end - 1 and reference of their control rows."""
        from quad_ctrl.references import reference_tracks

        t = np.arange(i0, i_end) * self.h
        row0 = i0 // self.nsub
        rows = (i_end - 1) // self.nsub - row0 + 1
        t_rows = (row0 + np.arange(rows)) * self.period
        n = len(t)
        self.track[:] = 0.0
        self.ref[:] = 0.0
        for k, mem in enumerate(self.members):
            sc = mem.scenario
            # the same draws as at set-up: a fresh generator from the seed, in file order
            w = sc.wrench_tracks(t, np.random.default_rng(sc.file.seed))
            tk = self.track[k]
            tk[:n, L.TR_TORQUE_BODY : L.TR_TORQUE_BODY + 3] = w.torque_body
            tk[:n, L.TR_TORQUE_WORLD : L.TR_TORQUE_WORLD + 3] = w.torque_world
            tk[:n, L.TR_FORCE_BODY : L.TR_FORCE_BODY + 3] = w.force_body
            tk[:n, L.TR_FORCE_WORLD : L.TR_FORCE_WORLD + 3] = w.force_world
            tk[:n, L.TR_WIND : L.TR_WIND + 3] = w.wind_world
            tr = reference_tracks(sc, t_rows, pos0_world=self.pos0[k], g=float(self.vf[k, L.VF_G]))
            rk = self.ref[k]
            for col, key, width in _REF_COLUMNS:
                rk[:rows, col : col + width] = np.asarray(tr[key]).reshape(rows, width)

    def _args(self, i0: int) -> tuple[Any, ...]:
        return (
            self.qpos, self.qvel, self.ctrl, self.qfrc, self.xfrc, self.warn, self.adr, self.vi,
            self.vf, self.vs, self.meas, self.sring, self.rring, self.rng, self.falloc,
            self.alloc, self.alloc_inv, self.faults, self.track, i0, self.ref,
            i0 // self.nsub, self.obs, self.out, self.cparams, self.cstate, self.acc, self.log,
            self.status, self.has_observer,
        )  # fmt: skip

    # -- Python laws ----------------------------------------------------------------------------
    def _python_command(self, i: int) -> None:
        """One ``compute`` for the whole batch into ``out``; raises _PythonLawError on failure."""
        assert self.pyctrl is not None
        o = self.obs
        n = self.B
        obs = Observation(
            gyro_body=o[:, KA.OBS_GYRO : KA.OBS_GYRO + 3].copy(),
            quat_wxyz=o[:, KA.OBS_QUAT : KA.OBS_QUAT + 4].copy(),
            accel_body=o[:, KA.OBS_ACCEL : KA.OBS_ACCEL + 3].copy(),
            torque_applied_body=o[:, KA.OBS_TAU_PREV : KA.OBS_TAU_PREV + 3].copy(),
            quat_ref_wxyz=o[:, KA.OBS_QUAT_REF : KA.OBS_QUAT_REF + 4].copy(),
            dt=self.period,
            t=i * self.h,
            omega_ref_body=o[:, KA.OBS_OMEGA_REF : KA.OBS_OMEGA_REF + 3].copy(),
            alpha_ref_body=o[:, KA.OBS_ALPHA_REF : KA.OBS_ALPHA_REF + 3].copy(),
        )
        try:
            cmd = self.pyctrl.compute(obs)
            if not isinstance(cmd, Command):
                raise TypeError(f"compute returned {type(cmd).__name__}, not a Command")
            command_into(cmd, self.out, n)
        except (Exception, SystemExit) as exc:  # a plugin's bug ends its run, named
            raise _PythonLawError(f"{type(exc).__name__}: {exc}") from exc

    # -- the loop -------------------------------------------------------------------------------
    def run(self) -> list[Outcome]:
        """Simulate to the end (or every vehicle's failure) and return the outcomes."""
        import time

        t0 = time.perf_counter()
        law = drivers.no_law if self.law is None else self.law.update
        error = ""
        i = 0
        done = False
        while not done and i <= self.n_max:
            i0 = i
            i_end = min(i0 + self.window, self.n_max + 1)
            self._fill_window(i0, i_end)
            a = self._args(i0)
            if self.batch is None:
                d = self.data
                resume = False
                while True:
                    code, i = drivers.drive_single(
                        law, self.model._address, d._address, i, i_end, resume, self.time, a
                    )
                    if code != L.NEED_COMMAND:
                        break
                    try:
                        self._python_command(i)
                    except _PythonLawError as exc:
                        error = str(exc)
                        self.status[0] = (L.CONTROLLER_ERROR, i, 0)
                        code = L.CONTROLLER_ERROR
                        break
                    resume = True
                done = code != L.OK
            else:
                b = self.batch
                for i in range(i0, i_end):
                    alive, need = drivers.drive_batch(law, i, False, self.time, a)
                    if need == L.NEED_COMMAND:
                        if self.B == 1:
                            raise AssertionError("unreachable")
                        self._python_command(i)  # raises _PythonLawError: rerun one by one
                        alive, _ = drivers.drive_batch(law, i, True, self.time, a)
                    if alive == 0:
                        done = True
                        break
                    b.step()
                else:
                    i = i_end
            if self.poll is not None:
                self.poll()
        wall = time.perf_counter() - t0
        return [self._outcome(k, wall, error) for k in range(self.B)]

    def _outcome(self, k: int, wall: float, error: str) -> Outcome:
        mem = self.members[k]
        code, step, detail = (int(v) for v in self.status[k])
        if code == L.OK:  # ran out of steps without the final check (cannot happen)
            code = L.COMPLETED
        t_stop = step * self.h
        name = TERMINATIONS.get(code, "unknown")
        message = describe(code, detail, t_stop, mem.label)
        if code == L.CONTROLLER_ERROR:
            message = f"controller {mem.label!r} raised at t = {t_stop:.6g} s: {error}"
        acc = self.acc[k]
        rows = int(acc[L.AC_ROWS])
        ci = mem.controller.nominal_inertia() if mem.controller is not None else None
        return Outcome(
            label=mem.label,
            controller=mem.scenario.controller(mem.label).name
            if mem.controller is not None
            else mem.label,
            termination=name,
            termination_time=None if code == L.COMPLETED else t_stop,
            message=message,
            metrics=metrics_from_acc(
                acc,
                self.period,
                float(self.vf[k, L.VF_BAND]),
                self.has_observer,
                self.rotors,
                step=int(self.vi[k, L.VI_STEP]) != 0,
                position=int(self.vi[k, L.VI_POSREF]) != 0,
            ),
            peak_error_after=float(acc[L.AC_PEAK_AFTER]),
            altitude_peak_error=float(acc[L.AC_ALT_PEAK]),
            altitude_min=float(acc[L.AC_ALT_MIN]) if math.isfinite(acc[L.AC_ALT_MIN]) else None,
            quat_final_wxyz=acc[L.AC_QUAT_FINAL : L.AC_QUAT_FINAL + 4].copy()
            if rows
            else np.full(4, np.nan),
            log=self.log[k, :rows].copy() if self.log.shape[1] else None,
            plant_inertia=self.inertias[k].copy(),
            controller_inertia=None if ci is None else np.asarray(ci, dtype=float),
            has_observer=self.has_observer,
            rotors=self.rotors,
            wall_time_s=wall,
        )
