"""One scenario, one controller, one typed result with a termination reason.

A run is the B = 1 case of the one closed loop (:mod:`quad_ctrl.sim`): this module turns its
:class:`~quad_ctrl.sim.loop.Outcome` and per-control-step log into a :class:`RunResult`.

Timing (zero-order hold). The physics step is h = ``physics.timestep``; the controller runs
every ``n_sub = control.period / h`` steps. Before physics step i (time t_i = i h) the loop

1. checks the health of the state the previous step produced (MuJoCo warnings, time equal to
   i h, finite state, |omega| below ``limits.omega_max``);
2. on a control step, gives the controller the sensor readings of the state at
   t_i - (latency + delay) (``sensors.latency``: ``"one_step"`` = one physics step old, what
   MuJoCo's sensors give after ``mj_step``; ``"none"`` = the state at t_i), with noise, plus
   the torque applied over the previous period; the command is held until the next control step;
3. steps the rotors (delay, exact first-order lag, faults) and applies the disturbance
   evaluated at t_i, held over the step: body-frame torques through the rotational dofs of
   ``qfrc_applied`` (body frame for ball and free joints), world-frame torques and forces
   through ``xfrc_applied``;
4. calls ``mj_step``.

The CSV row of a control step holds the true state at t_i (from qpos/qvel), the command, the
torque applied over the following step and the true disturbance over the following hold.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quad_ctrl import rotations
from quad_ctrl.metrics import Metrics
from quad_ctrl.scenario import Scenario
from quad_ctrl.scenario.model import ControllerSpec
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.loop import TERMINATIONS, Outcome, initial_state, run_loop
from quad_ctrl.slots import fields

__all__ = ["TERMINATIONS", "RunResult", "Simulation", "initial_state", "run", "run_scenario"]

F64 = NDArray[np.float64]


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
        vel_world: (N, 3) true velocity of the body origin [m/s] (zeros on the test stand).
        pos_ref_world, vel_ref_world: (N, 3) position [m] and velocity [m/s] references.
        peak_error_after: peak attitude error from ``acceptance.max_att_err_after`` on [rad].
        altitude_peak_error: peak |z - z_ref| in free flight [m].
        quat_nom_wxyz: (N, 4) nominal attitude of the reference (position references: the
            flat attitude of the trajectory; attitude references: ``quat_ref_wxyz``).
        battery_voltage: (N,) loaded pack voltage [V], battery_charge: (N,) state of charge
            [-] (None without a ``[battery]``).
        extra: the controller's extra signals, name -> (N,) values as it returned them
            (``Controller.extra_signals``, in their order); extra_units: name -> unit (None:
            not declared). Empty when it declares none.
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
    vel_world: F64 | None = None
    pos_ref_world: F64 | None = None
    vel_ref_world: F64 | None = None
    peak_error_after: float | None = None
    altitude_peak_error: float | None = None
    quat_nom_wxyz: F64 | None = None
    battery_voltage: F64 | None = None
    battery_charge: F64 | None = None
    extra: dict[str, F64] = field(default_factory=dict, compare=False)
    extra_units: dict[str, str | None] = field(default_factory=dict, compare=False)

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


#: logged columns that a run has only with the Outcome flag named (else the field is None)
_LOGGED_WHEN = {
    "dhat_body": "has_observer",
    "rotor_thrust": "rotors",
    "rotor_thrust_actual": "rotors",
    "thrust_collective": "rotors",
    "saturated": "rotors",
    "battery_voltage": "battery",
    "battery_charge": "battery",
}


def result_from_outcome(o: Outcome) -> RunResult:
    """The typed result of one recorded run.

    Its per-control-step arrays are the log's columns named by the layout's table
    (``layout.LG``: each slot's ``field`` is the RunResult field it fills).
    """
    nx = len(o.extra_signals)
    log = o.log if o.log is not None else np.zeros((0, L.LG_LEN + nx))
    logged: dict[str, Any] = {}
    for name, at, width in fields(L.LG):
        flag = _LOGGED_WHEN.get(name)
        if flag is not None and not getattr(o, flag):
            logged[name] = None
        else:
            logged[name] = (log[:, at] if width == 1 else log[:, at : at + width]).copy()
    if logged["saturated"] is not None:
        logged["saturated"] = logged["saturated"] > 0.5
    return RunResult(
        label=o.label,
        controller=o.controller,
        termination=o.termination,
        termination_time=o.termination_time,
        message=o.message,
        **logged,
        plant_inertia=o.plant_inertia,
        controller_inertia=o.controller_inertia,
        metrics=o.metrics,
        wall_time_s=o.wall_time_s,
        saturation_counts=np.array(o.metrics.saturation_counts, dtype=np.int64)
        if o.metrics.saturation_counts is not None
        else None,
        peak_error_after=o.peak_error_after,
        altitude_peak_error=o.altitude_peak_error,
        extra={n: log[:, L.LG_EXTRA + j].copy() for j, n in enumerate(o.extra_signals)},
        extra_units=dict(zip(o.extra_signals, o.extra_units, strict=True)),
    )


class Simulation:
    """One scenario and controller entry, run once by :meth:`run` (the loop with B = 1).

    Args:
        scenario: the validated scenario.
        spec: the controller entry to run.
        force_python: run the law through its numpy ``compute`` even if it has a compiled form.
        max_memory: ``--max-memory`` [bytes] (None: the default cap), which sets the budget of
            a compiled law's state (:func:`quad_ctrl.plugin_guard.law_budget_bytes`).
    """

    def __init__(
        self,
        scenario: Scenario,
        spec: ControllerSpec,
        *,
        force_python: bool = False,
        max_memory: int | None = None,
    ) -> None:
        self.scenario, self.spec, self.force_python = scenario, spec, force_python
        self.max_memory = max_memory
        self.n_steps = scenario.n_steps

    def run(self) -> RunResult:
        """Simulate and return the typed result."""
        o = run_loop(
            [(self.scenario, self.spec.label)],
            record=True,
            force_python=self.force_python,
            max_memory=self.max_memory,
        )[0]
        return result_from_outcome(o)


def run(scenario: Scenario, label: str, *, force_python: bool = False) -> RunResult:
    """Run the scenario's controller ``label`` and return its result."""
    return Simulation(scenario, scenario.controller(label), force_python=force_python).run()


def run_scenario(scenario: Scenario, labels: list[str] | None = None) -> dict[str, RunResult]:
    """Run several (default: all) of the scenario's controllers, in file order."""
    chosen = labels or [c.label for c in scenario.controllers]
    return {lab: run(scenario, lab) for lab in chosen}
