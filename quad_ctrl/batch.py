"""Many runs stepped together: one ``mujoco.batch.Batch``, controllers over all vehicles at once.

The batched path covers runs that share a structure (mount, ideal-torque actuation, integrator,
step, control period, duration) with an H-infinity-family controller and ideal sensors; the
per-run differences it supports are the plant inertia (``expand("body_inertia")`` +
``set_const``), the initial attitude and rate, and the disturbances. Everything else runs
through the sequential runner, run by run. Both give the same numbers: MuJoCo's batch is
bit-identical to a loop over one MjData per simulation, and the compiled batch kernel calls the
same control law and observer as the single-run loop.

Metrics are accumulated per vehicle inside the kernel (no per-step arrays are kept), so memory
stays flat however long the runs are.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from mujoco import batch as mjbatch
from numpy.typing import NDArray

from quad_ctrl.controllers import _kernels as K
from quad_ctrl.model import QuadModel, base_inertia, build_model
from quad_ctrl.runner import TERMINATIONS, Simulation, initial_state
from quad_ctrl.scenario import Scenario

__all__ = ["batchable", "run_many"]

F64 = NDArray[np.float64]

# accumulated metrics per vehicle
A_IAE, A_ISE, A_ITAE, A_PEAK, A_LASTOUT, A_PEAKU, A_ENERGY, A_OBS, A_Z2, A_D2, A_FINAL = range(11)
A_ROWS, A_LEN = 11, 12


@numba.njit(cache=True)
def batch_kernel(
    i: int,
    t: np.ndarray,
    sd: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    ctrl: np.ndarray,
    qfrc: np.ndarray,
    xfrc: np.ndarray,
    warn: np.ndarray,
    iadr: np.ndarray,
    fcfg: np.ndarray,
    cparams: np.ndarray,
    cstate: np.ndarray,
    dist_body: np.ndarray,
    dist_world: np.ndarray,
    band: float,
    acc: np.ndarray,
    quat_final: np.ndarray,
    status: np.ndarray,
) -> int:
    """One physics step's work for every live vehicle; returns the number still running."""
    h = fcfg[K.F_H]
    nsub = iadr[K.I_NSUB]
    dt = cparams[K.P_DT]
    qa = iadr[K.I_QPOS_QUAT]
    va = iadr[K.I_QVEL_ROT]
    g0 = iadr[K.I_GYRO]
    q0 = iadr[K.I_QUAT]
    body = iadr[K.I_BODY]
    alive = 0
    qref = np.array([1.0, 0.0, 0.0, 0.0])
    r = np.empty((3, 3))
    tau = np.empty(3)
    for k in range(sd.shape[0]):
        if status[k, 0] != K.OK:
            continue
        # -- health of the last step: the single-run kernel's check (warn[k, :, 1] = counters)
        bad, _ = K.check_health(i, t[k], qpos[k], qvel[k], warn[k, :, 1], iadr, fcfg)
        if bad == K.OK and i >= iadr[K.I_NSTEPS]:
            bad = K.COMPLETED
        if bad != K.OK:
            status[k, 0] = bad
            status[k, 1] = i
            continue
        alive += 1
        if i % nsub == 0:
            row = i // nsub
            K.hinf_family_update(
                sd[k, g0 : g0 + 3], sd[k, q0 : q0 + 4], qref,
                cstate[k, K.S_TAUPREV0 : K.S_TAUPREV0 + 3], cparams, cstate[k], tau,
            )  # fmt: skip
            for j in range(3):
                if not math.isfinite(tau[j]):
                    bad = K.CONTROLLER_NONFINITE
            if bad != K.OK:
                status[k, 0] = bad
                status[k, 1] = i
                alive -= 1
                continue
            for j in range(3):
                ctrl[k, iadr[K.I_TORQUE0 + j]] = tau[j]
                cstate[k, K.S_TAUPREV0 + j] = tau[j]
            # metrics of this control step from the true state
            qw, qx, qy, qz = qpos[k, qa], qpos[k, qa + 1], qpos[k, qa + 2], qpos[k, qa + 3]
            e = 2.0 * math.atan2(math.sqrt(qx * qx + qy * qy + qz * qz), abs(qw))
            tt = i * h
            acc[k, A_IAE] += e * dt
            acc[k, A_ISE] += e * e * dt
            acc[k, A_ITAE] += tt * e * dt
            if e > acc[k, A_PEAK]:
                acc[k, A_PEAK] = e
            if e > band:
                acc[k, A_LASTOUT] = row
            u2 = tau[0] ** 2 + tau[1] ** 2 + tau[2] ** 2
            if u2 > acc[k, A_PEAKU]:
                acc[k, A_PEAKU] = u2
            acc[k, A_ENERGY] += u2 * dt
            K.quat_to_mat(qpos[k, qa : qa + 4], r)
            y0 = r[1, 2] - r[2, 1]
            y1 = r[2, 0] - r[0, 2]
            y2 = r[0, 1] - r[1, 0]
            w2 = qvel[k, va] ** 2 + qvel[k, va + 1] ** 2 + qvel[k, va + 2] ** 2
            acc[k, A_Z2] += (y0 * y0 + y1 * y1 + y2 * y2 + w2 + u2) * dt
            for j in range(3):
                dj = K.disturbance_body(r, dist_body[k, i], dist_world[k, i], j)
                acc[k, A_D2] += dj * dj * dt
                acc[k, A_OBS] += (dj - cstate[k, K.S_DHAT0 + j]) ** 2
            acc[k, A_FINAL] = e
            acc[k, A_ROWS] = row + 1
            for j in range(4):
                quat_final[k, j] = qpos[k, qa + j]
        for j in range(3):
            if not (math.isfinite(dist_body[k, i, j]) and math.isfinite(dist_world[k, i, j])):
                status[k, 0] = K.DISTURBANCE_NONFINITE
                status[k, 1] = i
        for j in range(3):
            qfrc[k, va + j] = dist_body[k, i, j]
            xfrc[k, body, 3 + j] = dist_world[k, i, j]
    return alive


def batchable(scenario: Scenario, label: str) -> bool:
    """True if this run can go through the batched path."""
    sf = scenario.file
    spec = scenario.controller(label)
    s = sf.sensors
    return (
        sf.vehicle.actuation == "torque"
        and not sf.faults
        and sf.plant.payload_mass == 0.0
        and all(v == 0.0 for v in sf.reference.euler_zyx)
        and s.gyro_noise_std == 0 and s.gyro_bias_std == 0 and not any(s.gyro_bias)
        and s.attitude_noise_std == 0 and s.accel_noise_std == 0 and s.delay == 0
        and s.estimator == "none"
        and spec.cls(spec.params, dt=sf.control.period).compiled_kernel_params() is not None
    )  # fmt: skip


def _structure(sc: Scenario) -> tuple[Any, ...]:
    sf = sc.file
    return (sf.vehicle.mount, sf.physics.timestep, sf.physics.integrator, sc.n_sub, sc.n_steps)


def _metrics_row(
    acc: F64,
    status: NDArray[np.int64],
    n_sub: int,
    h: float,
    dt: float,
    band: float,
    observer: bool,
) -> dict[str, Any]:
    rows = int(acc[A_ROWS])
    if rows == 0:
        nan = float("nan")
        m = dict(iae=nan, ise=nan, itae=nan, peak_error=nan, settling_time=None, peak_torque=nan,
                 control_energy=nan, observer_rms=None, l2_ratio=None, final_error=nan)  # fmt: skip
    else:
        last = int(acc[A_LASTOUT])
        if acc[A_PEAK] <= band:
            settling: float | None = 0.0
        elif last + 1 < rows:
            settling = (last + 1) * n_sub * h
        else:
            settling = None
        m = dict(
            iae=float(acc[A_IAE]), ise=float(acc[A_ISE]), itae=float(acc[A_ITAE]),
            peak_error=float(acc[A_PEAK]), settling_time=settling,
            peak_torque=float(np.sqrt(acc[A_PEAKU])), control_energy=float(acc[A_ENERGY]),
            observer_rms=float(np.sqrt(acc[A_OBS] / rows)) if observer else None,
            l2_ratio=float(np.sqrt(acc[A_Z2] / acc[A_D2])) if acc[A_D2] > 0 else None,
            final_error=float(acc[A_FINAL]),
        )  # fmt: skip
    code = int(status[0])
    m["termination"] = TERMINATIONS.get(code, "unknown")
    m["termination_time"] = None if code == K.COMPLETED else int(status[1]) * h
    m["settling_band"] = band
    return m


def _run_group(scenarios: list[Scenario], label: str, nthread: int) -> list[dict[str, Any]]:
    sc0 = scenarios[0]
    sf0 = sc0.file
    n = len(scenarios)
    # one Simulation provides the model, addresses and controller parameters
    proto = Simulation(sc0, sc0.controller(label))
    model = build_model(
        sf0.vehicle.mount, timestep=sf0.physics.timestep, integrator=sf0.physics.integrator
    )
    quad = QuadModel.from_model(model)
    b = mjbatch.Batch(model, nsim=n, nthread=nthread)
    inert = b.expand("body_inertia")
    base = np.asarray(base_inertia())
    for k, sc in enumerate(scenarios):
        p = sc.file.plant
        inert[k, quad.body_id] = (
            p.inertia if p.inertia is not None else base * np.asarray(p.scale3())
        )
    b.set_const()
    b.reset(keyframe=model.key("hover").id)
    qpos, qvel, ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
    qfrc, xfrc, t = b.bind("qfrc_applied"), b.bind("xfrc_applied"), b.bind("time")
    sd = b.bind("sensordata")
    cparams = np.stack(
        [
            sc.controller(label)
            .cls(sc.controller(label).params, dt=sc.file.control.period)
            .compiled_kernel_params()
            for sc in scenarios
        ]
    )
    if not np.all(cparams == cparams[0]):
        raise ValueError("controller parameters differ across the runs of one batch")
    nsteps = sc0.n_steps
    dist_b = np.zeros((n, nsteps + 1, 3))
    dist_w = np.zeros((n, nsteps + 1, 3))
    tgrid = np.arange(nsteps + 1) * sf0.physics.timestep
    for k, sc in enumerate(scenarios):
        dist_b[k], dist_w[k] = sc.disturbance_tracks(tgrid, np.random.default_rng(sc.file.seed))
        q0, w0 = initial_state(sc)
        qpos[k, quad.qpos_quat_adr : quad.qpos_quat_adr + 4] = q0
        qvel[k, quad.qvel_rot_adr : quad.qvel_rot_adr + 3] = w0
    ctrl[:] = 0.0
    b.forward()
    sd = b.bind("sensordata")
    warn = b.warning
    cstate = np.zeros((n, K.S_LEN))
    acc = np.zeros((n, A_LEN))
    qfin = np.zeros((n, 4))
    status = np.zeros((n, 2), dtype=np.int64)
    band = sf0.metrics.settling_band
    omega_max = np.array([sc.file.limits.omega_max for sc in scenarios])
    fcfg = proto.fcfg.copy()
    fcfg[K.F_OMEGA_MAX] = float(np.min(omega_max))
    for i in range(nsteps + 1):
        alive = batch_kernel(
            i,
            t,
            sd,
            qpos,
            qvel,
            ctrl,
            qfrc,
            xfrc,
            warn,
            proto.iadr,
            fcfg,
            cparams[0],
            cstate,
            dist_b,
            dist_w,
            band,
            acc,
            qfin,
            status,
        )
        if alive == 0:
            break
        b.step()
        warn = b.warning
    observer = proto.controller.has_observer
    out = []
    for k in range(n):
        row = _metrics_row(
            acc[k], status[k], sc0.n_sub, sf0.physics.timestep, sf0.control.period, band, observer
        )
        row["quat_final_wxyz"] = [float(v) for v in qfin[k]]
        out.append(row)
    return out


def _run_one(sc: Scenario, label: str) -> dict[str, Any]:
    r = Simulation(sc, sc.controller(label)).run()
    m = r.metrics.to_json()
    m.pop("time_saturated", None)
    m.pop("saturation_counts", None)
    m["termination"] = r.termination
    m["termination_time"] = r.termination_time
    m["quat_final_wxyz"] = [float(v) for v in r.quat_wxyz[-1]] if len(r.t) else [float("nan")] * 4
    return m


def run_many(
    scenarios: list[Scenario], label: str, *, nthread: int = 0, batch: bool = True
) -> list[dict[str, Any]]:
    """Metrics, termination and final attitude of each run, in order.

    Runs that share a batchable structure are stepped together; the others run one by one.
    """
    results: list[dict[str, Any] | None] = [None] * len(scenarios)
    groups: dict[tuple[Any, ...], list[int]] = {}
    for idx, sc in enumerate(scenarios):
        if batch and batchable(sc, label):
            groups.setdefault(_structure(sc), []).append(idx)
        else:
            results[idx] = _run_one(sc, label)
    for idxs in groups.values():
        for idx, res in zip(
            idxs, _run_group([scenarios[i] for i in idxs], label, nthread), strict=True
        ):
            results[idx] = res
    return [r for r in results if r is not None]
