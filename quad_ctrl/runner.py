"""The runner: one scenario, one controller, one typed result with a termination reason.

Timing (zero-order hold). The physics step is h = ``physics.timestep``; the controller runs
every ``n_sub = control.period / h`` steps. Before physics step i (time t_i = i h) the runner

1. checks the health of the state the previous step produced (MuJoCo warnings, time equal to
   i h, finite state, |omega| below ``limits.omega_max``);
2. on a control step, gives the controller the sensor readings that MuJoCo computed at the
   start of the step just taken, i.e. of the state at t_i - h (one physics step old; at t = 0 the
   readings of the initial state from ``mj_forward``), plus the torque applied over the previous
   period; the command is held until the next control step;
3. applies the disturbance evaluated at t_i, held over the step: body-frame torques through the
   rotational dofs of ``qfrc_applied`` (body frame for ball and free joints), world-frame torques
   through ``xfrc_applied``;
4. calls ``mj_step``.

The CSV row of a control step holds the true state at t_i (from qpos/qvel), the command, the
applied torque and the true disturbance over the following hold.

Built-in H-infinity-family controllers run through a compiled loop (same law as their
``compute``); any other controller is called from Python through the contract in
:mod:`quad_ctrl.controllers.base`. Both paths share the compiled health checks and recording.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from quad_ctrl import rotations
from quad_ctrl.controllers import Controller, Observation
from quad_ctrl.controllers import _kernels as K
from quad_ctrl.metrics import Metrics, compute_metrics
from quad_ctrl.mixer import Mixer
from quad_ctrl.model import QuadModel, build_model
from quad_ctrl.scenario import ControllerSpec, Scenario

__all__ = ["TERMINATIONS", "RunResult", "Simulation", "run", "run_scenario"]

F64 = NDArray[np.float64]

#: status code -> termination name (``completed`` is the only normal end).
TERMINATIONS = {
    K.COMPLETED: "completed",
    K.DIVERGED: "diverged",
    K.MUJOCO_WARNING: "mujoco_warning",
    K.NONFINITE_STATE: "nonfinite_state",
    K.OUT_OF_ENVELOPE: "out_of_envelope",
    K.CONTROLLER_NONFINITE: "controller_nonfinite",
    K.DISTURBANCE_NONFINITE: "disturbance_nonfinite",
    K.CONTROLLER_ERROR: "controller_error",
}
_WARNING_NAMES = sorted(
    (n for n in mujoco.mjtWarning.__members__ if n != "mjNWARNING"),
    key=lambda n: int(mujoco.mjtWarning.__members__[n]),
)


@dataclass(frozen=True)
class RunResult:
    """Everything one run produced (arrays have one row per executed control step).

    Attributes:
        label: controller label in the scenario; controller: registered name.
        termination: ``completed`` or a snake_case failure name.
        termination_time: sim time the failure was detected [s] (None when completed).
        message: human-readable detail of the termination.
        t: (N,) control-step times [s].
        quat_wxyz: (N, 4) true attitude; omega_body: (N, 3) true body rate [rad/s].
        pos_world: (N, 3) true CoM position [m] (fixed on the test stand).
        torque_cmd_body, torque_body: (N, 3) requested and applied body torque [N m].
        dist_body: (N, 3) true disturbance in the body frame [N m].
        dhat_body: (N, 3) observer estimate [N m] or None.
        rotor_thrust: (N, 4) rotor thrusts [N] or None (ideal torque actuation).
        plant_inertia, controller_inertia: diagonals [kg m^2] (controller's may be None).
        metrics: the run's metrics; wall_time_s: wall-clock time of the loop [s].
        quat_ref_wxyz: (N, 4) attitude reference.
        quat_meas_wxyz, quat_est_wxyz: (N, 4) attitude sensor (with noise) and estimator output
            (equal to the sensor without an estimator).
        gyro_meas_body: (N, 3) gyro reading the controller got (noise and bias included).
        rotor_thrust_actual: (N, 4) thrust MuJoCo's rotors produced in the last physics step
            (after lag, delay and faults) [N]; thrust_collective: (N,) requested collective [N].
        saturated: (N,) the mixer could not meet the request; saturation_counts: (4,) control
            steps each rotor sat on a limit.
    """

    label: str
    controller: str
    termination: str
    termination_time: float | None
    message: str
    t: F64
    quat_wxyz: F64
    omega_body: F64
    pos_world: F64
    torque_cmd_body: F64
    torque_body: F64
    dist_body: F64
    dhat_body: F64 | None
    rotor_thrust: F64 | None
    plant_inertia: F64
    controller_inertia: F64 | None
    metrics: Metrics
    wall_time_s: float = field(default=0.0, compare=False)
    quat_ref_wxyz: F64 | None = None
    quat_meas_wxyz: F64 | None = None
    quat_est_wxyz: F64 | None = None
    gyro_meas_body: F64 | None = None
    rotor_thrust_actual: F64 | None = None
    thrust_collective: F64 | None = None
    saturated: NDArray[np.bool_] | None = None
    saturation_counts: NDArray[np.int64] | None = None

    @property
    def completed(self) -> bool:
        """True for a normal end."""
        return self.termination == "completed"

    def lyapunov(self, c: float | None, a: float, b: float) -> F64:
        """V(x) of eq. (9) per step: (c |Y|^2 - 2 b Y.J omega + a omega.J omega) / 2 [N m].

        Uses the controller's nominal J (or the plant's if the controller has none).
        """
        j = self.controller_inertia if self.controller_inertia is not None else self.plant_inertia
        y = rotations.vee_y(rotations.quat_to_matrix(self.quat_wxyz))
        jw = self.omega_body * j
        cc = 0.0 if c is None else c
        return 0.5 * (
            cc * np.sum(y * y, axis=1)
            - 2 * b * np.sum(y * jw, axis=1)
            + a * np.sum(self.omega_body * jw, axis=1)
        )

    @property
    def att_err(self) -> F64:
        """(N,) geodesic attitude error to the reference [rad]."""
        return rotations.geodesic_angle(self.quat_wxyz, self.quat_ref_wxyz)


def sensor_noise(cfg: Any, n_rows: int, rng: np.random.Generator) -> F64:
    """Seeded noise per control step (n_rows, 9): gyro (noise + bias), attitude rotvec, accel."""
    out = np.zeros((n_rows, K.N_LEN))
    bias = np.asarray(cfg.gyro_bias, dtype=float)
    if cfg.gyro_bias_std > 0:
        bias = bias + rng.normal(0.0, cfg.gyro_bias_std, 3)
    if cfg.gyro_noise_std > 0:
        out[:, K.N_GYRO : K.N_GYRO + 3] = rng.normal(0.0, cfg.gyro_noise_std, (n_rows, 3))
    out[:, K.N_GYRO : K.N_GYRO + 3] += bias
    if cfg.attitude_noise_std > 0:
        out[:, K.N_ATT : K.N_ATT + 3] = rng.normal(0.0, cfg.attitude_noise_std, (n_rows, 3))
    if cfg.accel_noise_std > 0:
        out[:, K.N_ACCEL : K.N_ACCEL + 3] = rng.normal(0.0, cfg.accel_noise_std, (n_rows, 3))
    return out


def reference_track(scenario: Scenario, n_rows: int) -> F64:
    """Attitude reference per control step (n_rows, 4): identity, then the step of [reference]."""
    ref = scenario.file.reference
    out = np.tile([1.0, 0.0, 0.0, 0.0], (n_rows, 1))
    if any(v != 0.0 for v in ref.euler_zyx):
        t = np.arange(n_rows) * scenario.file.control.period
        out[t >= ref.t_step - 1e-12] = rotations.euler_zyx_to_quat(ref.euler_zyx)
    return out


def initial_state(scenario: Scenario) -> tuple[F64, F64]:
    """(quat_wxyz (4,), omega_body (3,) [rad/s]) from the scenario's ``[initial]`` table."""
    ini = scenario.file.initial
    q0 = rotations.euler_zyx_to_quat(ini.euler_zyx)
    if ini.omega_body is not None:
        w0 = np.array(ini.omega_body, dtype=float)
    elif ini.euler_rates_zyx is not None:
        w0 = rotations.euler_rates_to_omega_body(ini.euler_zyx, ini.euler_rates_zyx)
    else:
        w0 = np.zeros(3)
    return q0, w0


class Simulation:
    """A compiled model, data and buffers for one scenario and controller; :meth:`run` once.

    Args:
        scenario: the validated scenario.
        spec: the controller entry to run.
        force_python: run built-ins through ``compute`` from Python (for tests and benchmarks).
    """

    def __init__(
        self, scenario: Scenario, spec: ControllerSpec, *, force_python: bool = False
    ) -> None:
        sf = scenario.file
        self.scenario, self.spec = scenario, spec
        inertia = sf.plant.inertia
        self.model = build_model(
            sf.vehicle.mount,
            inertia=inertia,
            inertia_scale=None if inertia is not None else sf.plant.scale3(),
            timestep=sf.physics.timestep,
            integrator=sf.physics.integrator,
            rotor_time_constant=sf.rotors.time_constant,
            rotor_delay=sf.rotors.delay,
            sensor_delay=sf.sensors.delay,
            payload_mass=sf.plant.payload_mass,
            payload_offset=sf.plant.payload_offset,
        )
        self.quad = QuadModel.from_model(self.model)
        self.data = mujoco.MjData(self.model)
        self.h = float(self.model.opt.timestep)
        self.n_sub = scenario.n_sub
        self.n_steps = scenario.n_steps
        self.n_rows = self.n_steps // self.n_sub
        self.rotors = sf.vehicle.actuation == "rotors"
        self.mixer = Mixer.from_model(self.model) if self.rotors else None
        self.thrust = (
            sf.vehicle.collective_thrust
            if sf.vehicle.collective_thrust is not None
            else self.quad.hover_thrust()
        )
        self.controller: Controller = spec.cls(spec.params, dt=sf.control.period, batch_size=1)
        kp = None if force_python else self.controller.compiled_kernel_params()
        self.mode = K.MODE_INTERNAL if kp is not None else K.MODE_EXTERNAL
        self.cparams = kp if kp is not None else np.zeros(K.P_LEN)
        # disturbances for every physics step time t_i = i h (i = 0..n)
        rng = np.random.default_rng(sf.seed)
        t_steps = np.arange(self.n_steps + 1) * self.h
        self.dist_body, self.dist_world = scenario.disturbance_tracks(t_steps, rng)
        self.noise = sensor_noise(sf.sensors, self.n_rows + 1, rng)
        self.qref = reference_track(scenario, self.n_rows + 1)
        self.faults = sorted(
            ((round(f.t / self.h), f) for f in sf.faults), key=lambda x: (x[0], x[1].rotor)
        )
        self._arm()

    def _arm(self) -> None:
        m, d, q = self.model, self.data, self.quad
        mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
        q0, w0 = initial_state(self.scenario)
        d.qpos[q.qpos_quat_adr : q.qpos_quat_adr + 4] = q0
        d.qvel[q.qvel_rot_adr : q.qvel_rot_adr + 3] = w0
        d.ctrl[:] = 0.0
        if self.rotors:
            assert self.mixer is not None
            f, _ = self.mixer.allocate(self.thrust, np.zeros(3))
            d.ctrl[list(q.rotor_ids)] = f
            for aid, fi in zip(q.rotor_ids, f, strict=True):
                if m.actuator_dyntype[aid] != mujoco.mjtDyn.mjDYN_NONE:
                    d.act[m.actuator_actadr[aid]] = fi
                ns = int(m.actuator_history[aid, 0])
                if ns > 0:  # a delayed rotor starts from a history of the hover command
                    mujoco.mj_initCtrlHistory(m, d, aid, None, np.full((ns, 1), fi))
        mujoco.mj_forward(m, d)
        for name in ("gyro", "accel", "quat"):  # a delayed sensor starts from the initial state
            sid = m.sensor(name).id
            ns = int(m.sensor_history[sid, 0])
            if ns > 0:
                dim = int(m.sensor_dim[sid])
                now = d.sensordata[m.sensor_adr[sid] : m.sensor_adr[sid] + dim].copy()
                mujoco.mj_initSensorHistory(m, d, sid, None, np.tile(now, (ns, 1)), 0.0)
                mujoco.mj_forward(m, d)
        self.controller.reset()
        iadr = np.zeros(K.I_LEN, dtype=np.int64)
        iadr[K.I_GYRO], iadr[K.I_ACCEL], iadr[K.I_QUAT] = q.gyro_adr, q.accel_adr, q.quat_adr
        iadr[K.I_QPOS_QUAT], iadr[K.I_QVEL_ROT], iadr[K.I_BODY] = (
            q.qpos_quat_adr,
            q.qvel_rot_adr,
            q.body_id,
        )
        iadr[K.I_NSUB], iadr[K.I_NSTEPS], iadr[K.I_MODE] = self.n_sub, self.n_steps, self.mode
        iadr[K.I_ACTUATION] = K.ACT_ROTORS if self.rotors else K.ACT_TORQUE
        iadr[K.I_ROTOR0 : K.I_ROTOR0 + 4] = q.rotor_ids
        iadr[K.I_TORQUE0 : K.I_TORQUE0 + 3] = q.torque_ids
        sf = self.scenario.file
        dyn = any(
            m.actuator_dyntype[a] != mujoco.mjtDyn.mjDYN_NONE or m.actuator_history[a, 0] > 0
            for a in q.rotor_ids
        )
        iadr[K.I_ROTOR_DYN] = 1 if (dyn or sf.faults) else 0
        iadr[K.I_MIXER] = K.MIX_PRIORITIZED if sf.rotors.mixer == "prioritized" else K.MIX_CLIP
        iadr[K.I_ALT] = 1 if sf.altitude is not None else 0
        iadr[K.I_POS] = int(m.sensor("pos").adr[0])
        iadr[K.I_VEL] = int(m.sensor("vel").adr[0])
        iadr[K.I_EST] = 1 if sf.sensors.estimator == "complementary" else 0
        self.iadr = iadr
        fcfg = np.zeros(K.F_LEN)
        fcfg[K.F_H] = self.h
        fcfg[K.F_OMEGA_MAX] = sf.limits.omega_max
        fcfg[K.F_THRUST] = self.thrust
        fcfg[K.F_MASS] = q.mass  # the vehicle's nominal mass: a payload is not known to it
        fcfg[K.F_G] = float(np.linalg.norm(m.opt.gravity))
        if sf.altitude is not None:
            fcfg[K.F_ZREF], fcfg[K.F_KPZ], fcfg[K.F_KDZ], fcfg[K.F_KIZ] = (
                sf.altitude.z_ref,
                sf.altitude.kp,
                sf.altitude.kd,
                sf.altitude.ki,
            )
        fcfg[K.F_KACC], fcfg[K.F_KHEAD] = sf.sensors.k_acc, sf.sensors.k_att
        self.fcfg = fcfg
        self.cparams[K.P_DT] = sf.control.period
        lims = np.empty((7, 2))
        for j, aid in enumerate((*q.rotor_ids, *q.torque_ids)):
            if m.actuator_ctrllimited[aid]:
                lims[j] = m.actuator_ctrlrange[aid]
            else:
                lims[j] = (-np.inf, np.inf)
        self.lims = lims
        if self.mixer is not None:
            self.alloc, self.alloc_inv = self.mixer.alloc, self.mixer.alloc_inv
        else:
            self.alloc, self.alloc_inv = np.zeros((4, 4)), np.zeros((4, 4))
        self.cstate = np.zeros(K.S_LEN)
        self.cmd_ext = np.zeros(8)  # torque (3), dhat (3), thrust, thrust given
        self.meas = np.zeros(K.M_LEN)
        self.satcount = np.zeros(5, dtype=np.int64)
        self.log = np.zeros((self.n_rows, K.L_LEN))
        self.info = np.zeros(4, dtype=np.int64)
        self.error = ""
        self._k_rate = np.asarray(sf.rate_loop.k_rate, dtype=float)
        self._j_rate = np.asarray(sf.rate_loop.inertia, dtype=float)

    def _args(self) -> tuple[Any, ...]:
        d = self.data
        return (
            d.sensordata, d.qpos, d.qvel, d.ctrl, d.qfrc_applied, d.xfrc_applied,
            d.warning.number, d.actuator_force, self.iadr, self.fcfg, self.cparams, self.cstate,
            self.cmd_ext, self.dist_body, self.dist_world, self.alloc, self.alloc_inv, self.lims,
            self.noise, self.qref, self.meas, self.satcount, self.log, self.info,
        )  # fmt: skip

    def _apply_faults(self, i: int, pending: list[tuple[int, Any]]) -> int:
        """Inject the faults due at step ``i``; returns the step of the next one (-1: none).

        Loss of effectiveness scales the rotor's gain (the force MuJoCo applies).
        """
        while pending and pending[0][0] == i:
            fault = pending.pop(0)[1]
            aid = self.quad.rotor_ids[fault.rotor - 1]
            self.model.actuator_gainprm[aid, 0] *= fault.effectiveness
        return pending[0][0] if pending else -1

    def step_loop(self) -> int:
        """Run the physics loop to the end or the first failure; returns the status code."""
        m, d = self.model, self.data
        kern = K.step_kernel
        a = self._args()
        step = mujoco.mj_step
        n = self.n_steps
        status = K.OK
        faults = list(self.faults)
        next_fault = self._apply_faults(-1, faults)
        if self.mode == K.MODE_INTERNAL:
            for i in range(n + 1):
                if i == next_fault:
                    next_fault = self._apply_faults(i, faults)
                status = kern(i, K.PH_FULL, d.time, *a)
                if status:
                    break
                step(m, d)
            return status
        meas = self.meas
        for i in range(n + 1):
            if i == next_fault:
                next_fault = self._apply_faults(i, faults)
            status = kern(i, K.PH_CHECK, d.time, *a)
            if status:
                break
            if i % self.n_sub == 0:
                row = i // self.n_sub
                obs = Observation(
                    gyro_body=meas[K.M_GYRO : K.M_GYRO + 3].reshape(1, 3).copy(),
                    quat_wxyz=meas[K.M_QUAT : K.M_QUAT + 4].reshape(1, 4).copy(),
                    accel_body=meas[K.M_ACCEL : K.M_ACCEL + 3].reshape(1, 3).copy(),
                    torque_applied_body=self.cstate[K.S_TAUPREV0 : K.S_TAUPREV0 + 3]
                    .reshape(1, 3)
                    .copy(),
                    quat_ref_wxyz=self.qref[row : row + 1].copy(),
                    dt=self.scenario.file.control.period,
                    t=i * self.h,
                )
                try:
                    cmd = self.controller.compute(obs)
                    if cmd.rate_body is not None:
                        # inner rate loop: tau = J k (rate_cmd - gyro) + omega x J omega
                        rate = np.asarray(cmd.rate_body, dtype=float).reshape(-1)
                        if rate.shape != (3,):
                            raise ValueError(
                                f"returned rate of shape {np.shape(cmd.rate_body)}, expected (1, 3)"
                            )
                        g = obs.gyro_body[0]
                        tau = self._j_rate * self._k_rate * (rate - g) + np.cross(
                            g, self._j_rate * g
                        )
                    else:
                        tau = np.asarray(cmd.torque_body, dtype=float).reshape(-1)
                    if tau.shape != (3,):
                        raise ValueError(
                            f"returned torque of shape {np.shape(cmd.torque_body)}, expected (1, 3)"
                        )
                    if cmd.thrust is not None:
                        self.cmd_ext[6] = float(np.asarray(cmd.thrust, dtype=float).reshape(-1)[0])
                        self.cmd_ext[7] = 1.0
                    dhat = (
                        np.zeros(3)
                        if cmd.dhat_body is None
                        else np.asarray(cmd.dhat_body, float).reshape(3)
                    )
                except Exception as exc:  # a plugin's bug ends its run, named, not the process
                    self.error = f"{type(exc).__name__}: {exc}"
                    self.info[:3] = (K.CONTROLLER_ERROR, i, 0)
                    return K.CONTROLLER_ERROR
                self.cmd_ext[:3] = tau
                self.cmd_ext[3:6] = dhat
            status = kern(i, K.PH_APPLY, d.time, *a)
            if status:
                break
            step(m, d)
        return status

    def run(self) -> RunResult:
        """Simulate and return the typed result."""
        t0 = time.perf_counter()
        status = self.step_loop()
        wall = time.perf_counter() - t0
        return self._result(status, wall)

    def _result(self, status: int, wall: float) -> RunResult:
        i_stop, detail = int(self.info[1]), int(self.info[2])
        rows = min(self.n_rows, -(-i_stop // self.n_sub))  # control steps before step i_stop
        if status in (K.DISTURBANCE_NONFINITE,) and i_stop % self.n_sub == 0:
            rows = min(self.n_rows, i_stop // self.n_sub + 1)
        name = TERMINATIONS.get(status, "unknown")
        t_stop = i_stop * self.h
        message = _describe(status, detail, t_stop, self.spec.label)
        if status == K.CONTROLLER_ERROR:
            message = f"controller {self.spec.label!r} raised at t = {t_stop:.6g} s: {self.error}"
        log = self.log[:rows]
        ctrl = self.controller
        dhat = log[:, K.L_DHAT : K.L_DHAT + 3].copy() if ctrl.has_observer else None
        f = log[:, K.L_F : K.L_F + 4].copy() if self.rotors else None
        pos = log[:, K.L_POS : K.L_POS + 3].copy()
        if self.quad.mount == "stand":
            pos[:] = self.model.body_pos[self.quad.body_id]
        rows_ref = self.qref[:rows].copy()
        extra = dict(
            quat_ref_wxyz=rows_ref,
            quat_meas_wxyz=log[:, K.L_QMEAS : K.L_QMEAS + 4].copy(),
            quat_est_wxyz=log[:, K.L_QEST : K.L_QEST + 4].copy(),
            gyro_meas_body=log[:, K.L_GYRO : K.L_GYRO + 3].copy(),
            rotor_thrust_actual=log[:, K.L_FACT : K.L_FACT + 4].copy() if self.rotors else None,
            thrust_collective=log[:, K.L_THRUST].copy() if self.rotors else None,
            saturated=log[:, K.L_SAT] > 0.5 if self.rotors else None,
            saturation_counts=self.satcount[:4].copy() if self.rotors else None,
        )
        res_arrays = dict(
            t=log[:, K.L_T].copy(),
            quat_wxyz=log[:, K.L_QUAT : K.L_QUAT + 4].copy(),
            omega_body=log[:, K.L_OMEGA : K.L_OMEGA + 3].copy(),
            pos_world=pos,
            torque_cmd_body=log[:, K.L_TAUCMD : K.L_TAUCMD + 3].copy(),
            torque_body=log[:, K.L_TAU : K.L_TAU + 3].copy(),
            dist_body=log[:, K.L_D : K.L_D + 3].copy(),
            dhat_body=dhat,
            rotor_thrust=f,
        )
        metrics = compute_metrics(
            dt=self.scenario.file.control.period,
            settling_band=self.scenario.file.metrics.settling_band,
            quat_ref_wxyz=rows_ref,
            saturated=extra["saturated"],
            saturation_counts=extra["saturation_counts"],
            **res_arrays,
        )
        ci = ctrl.nominal_inertia()
        return RunResult(
            label=self.spec.label,
            controller=self.spec.name,
            termination=name,
            termination_time=None if status == K.COMPLETED else t_stop,
            message=message,
            plant_inertia=self.quad.inertia.copy(),
            controller_inertia=None if ci is None else np.asarray(ci, dtype=float),
            metrics=metrics,
            wall_time_s=wall,
            **res_arrays,
            **extra,
        )


def _describe(status: int, detail: int, t: float, label: str) -> str:
    if status == K.COMPLETED:
        return "completed"
    if status in (K.DIVERGED, K.MUJOCO_WARNING):
        if detail >= 0:
            w = _WARNING_NAMES[detail] if detail < len(_WARNING_NAMES) else str(detail)
            return f"MuJoCo warning {w} at t = {t:.6g} s (MuJoCo resets a diverged state)"
        return f"simulation time did not advance by one step at t = {t:.6g} s (silent reset)"
    if status == K.NONFINITE_STATE:
        return f"non-finite state (index {detail}) at t = {t:.6g} s"
    if status == K.OUT_OF_ENVELOPE:
        return f"body rate above limits.omega_max at t = {t:.6g} s"
    if status == K.CONTROLLER_NONFINITE:
        axis = "xyz"[detail]
        return f"controller {label!r} returned a non-finite torque (axis {axis}) at t = {t:.6g} s"
    if status == K.DISTURBANCE_NONFINITE:
        return f"disturbance is non-finite (axis {'xyz'[detail]}) at t = {t:.6g} s"
    return f"status {status} at t = {t:.6g} s"


def run(scenario: Scenario, label: str, *, force_python: bool = False) -> RunResult:
    """Run the scenario's controller ``label`` and return its result."""
    return Simulation(scenario, scenario.controller(label), force_python=force_python).run()


def run_scenario(scenario: Scenario, labels: list[str] | None = None) -> dict[str, RunResult]:
    """Run several (default: all) of the scenario's controllers, in file order."""
    chosen = labels or [c.label for c in scenario.controllers]
    return {lab: run(scenario, lab) for lab in chosen}
