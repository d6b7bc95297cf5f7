"""A dm_control environment over the same vehicle, mixer, disturbances and uncertainty.

``quad_ctrl.env.load(scenario)`` returns a ``dm_control.rl.control.Environment`` whose Task
(suite style) regulates the attitude:

* observations (from the sensors only): ``gyro`` (3) [rad/s], ``quat`` (4, w x y z, with the
  scenario's attitude noise), ``accel`` (3) [m/s^2];
* actions: body torque (3) [N m] for ``actuation = "torque"`` or rotor thrusts (4) [N] for
  ``"rotors"``; the action spec's bounds are the vehicle's limits: ``vehicle.torque_limit``
  (per axis; no bounds when the scenario sets none) or the rotors' thrust range (the actuators'
  ``ctrlrange``), and MuJoCo clamps actions to them;
* reward: ``rewards.tolerance`` of the geodesic attitude error, 1 inside 0.05 rad, a Gaussian
  tail of 0.5 rad, times a small penalty on the body rate;
* per episode, from the task's random state: the initial attitude (uniform in a cone of
  ``max_initial_angle``) and body rate, a factor on the scenario's plant inertia (uniform in
  ``inertia_scale_range``), and the seed of the scenario's disturbances and sensor noise (the
  environment's control timestep is the scenario's control period);
* the physics is stepped by the one closed loop (:class:`quad_ctrl.sim.session.Session`): the
  action takes the controller's place, and the scenario's sensors (latency, delay, noise,
  estimator), mixer, rotor delay/lag/faults, disturbances and forces act as in a run;
* the episode ends at the time limit (discount 1: truncated) or when the body rate leaves the
  scenario's envelope ``limits.omega_max`` (discount 0: terminated, like a run's
  ``out_of_envelope``); a step that does both has discount 0 (the state is terminal).
  The observation of a terminal step repeats the last reading the sensors took: the loop
  ends the episode before it samples them (the rate that left the envelope is not read).

What it refuses (ValueError, nothing changed, the environment stays usable): an action of any
shape but the action spec's (no broadcasting of a scalar, no ``(1, 3)``), a non-numeric or
non-finite action, and construction arguments outside their range, named with the value
(``time_limit`` a number of seconds >= one control period, or ``inf`` for none; ``seed`` an
int or None; the task's keywords, with ``max_initial_rate`` at most ``limits.omega_max /
sqrt(3)`` and ``inertia_scale_range`` keeping the plant inertia within [1e-15, 1e10] kg m^2).
After ``close()`` every ``reset``/``step`` raises RuntimeError.
"""

from __future__ import annotations

import collections
import copy
import math
import os
from typing import Any

import mujoco
import numpy as np
from dm_env import specs
from numpy.typing import NDArray

from quad_ctrl.env_task import (
    TASK_KEYS,
    TaskOptions,
    attitude_reward,
    check_actuation,
    check_plant_options,
    check_scenario_argument,
    check_seed,
    check_time_limit,
    draw_episode,
    episode_scenario,
)
from quad_ctrl.headless_gl import dm_control_without_renderer
from quad_ctrl.rotations import geodesic_angle
from quad_ctrl.scenario import Scenario, load_scenario
from quad_ctrl.sim.session import Session
from quad_ctrl.sim.setup import plant_models
from quad_ctrl.vehicle.quadmodel import QuadModel

with dm_control_without_renderer():  # quad_ctrl renders through mujoco.Renderer only
    from dm_control.mujoco import Physics
    from dm_control.rl import control
    from dm_control.suite import base

__all__ = ["AttitudeTask", "QuadEnvironment", "QuadPhysics", "check_action", "load"]


def check_action(action: Any, shape: tuple[int, ...], what: str) -> NDArray[np.float64]:
    """``action`` as a float64 array of exactly ``shape``, finite; ValueError otherwise.

    No broadcasting: a scalar or an array of shape (1, 3) is refused for shape (3,).
    """
    try:
        raw = np.asarray(action)
        if raw.dtype.kind not in "iuf":  # no strings, None, objects, booleans, complex
            raise TypeError(raw.dtype)
        a = np.array(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"{what}: action must be {len(shape)}-D numbers of shape {shape}, got "
            f"{type(action).__name__} {str(action)[:60]!r}"
        ) from None
    if a.shape != shape:
        raise ValueError(f"{what}: action must have shape {shape}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: action must be finite, got {a.tolist()}")
    return a


class QuadPhysics(Physics):
    """dm_control Physics with named read-only accessors, stepped by the closed loop."""

    session: Session | None = None
    _quad_cache: tuple[Any, QuadModel] | None = None
    _error_cache: tuple[bytes, Any] | None = None  # (quaternion's bytes, its geodesic angle)

    def step(self, nstep: int = 1) -> None:
        """One control period of the loop (the task gave the command); ``nstep`` is implied."""
        if self.session is None:
            super().step(nstep)
            return
        self.session.step()

    def quad(self) -> QuadModel:
        """The named addresses of the model (read once per model: ids and addresses do not change).

        Its mass and inertia fields are those when it was read; the task's inertia draw reads
        it again (:meth:`forget_quad`). Reading it per step cost most of an env step.
        """
        ptr = self.model.ptr
        if self._quad_cache is None or self._quad_cache[0] is not ptr:
            self._quad_cache = (ptr, QuadModel.from_model(ptr))
        return self._quad_cache[1]

    def forget_quad(self) -> None:
        """Drop the cached :meth:`quad` (after the model's numbers were changed)."""
        self._quad_cache = None

    def attitude_error(self) -> float:
        """Geodesic attitude error of the true state [rad]."""
        return float(self.attitude_error_of_state())

    def attitude_error_of_state(self) -> np.float64:
        """:func:`~quad_ctrl.rotations.geodesic_angle` of the true attitude, as numpy computes it.

        Kept for the attitude it was computed of (the reward and ``info`` ask for it once each
        per step): a cache keyed by the quaternion's value, so never stale.
        """
        q = self.quad()
        quat = self.data.qpos[q.qpos_quat_adr : q.qpos_quat_adr + 4]
        key = quat.tobytes()
        if self._error_cache is None or self._error_cache[0] != key:
            self._error_cache = (key, geodesic_angle(quat))
        return self._error_cache[1]


class AttitudeTask(base.Task):
    """Regulate the attitude to the identity against the scenario's disturbances."""

    def __init__(
        self,
        scenario: Scenario,
        *,
        max_initial_angle: float = 0.5,
        max_initial_rate: float = 1.0,
        inertia_scale_range: tuple[float, float] = (1.0, 1.0),
        random: Any = None,
    ) -> None:
        self.options = TaskOptions.checked(
            max_initial_angle=max_initial_angle,
            max_initial_rate=max_initial_rate,
            inertia_scale_range=inertia_scale_range,
        )
        super().__init__(random=random)
        self.scenario = scenario
        self.max_initial_angle = self.options.max_initial_angle
        self.max_initial_rate = self.options.max_initial_rate
        self.inertia_scale_range = inertia_scale_range
        self.rotors = scenario.file.vehicle.actuation == "rotors"
        self._dist: tuple[np.ndarray, np.ndarray] | None = None
        self._plant_inertia: np.ndarray | None = None
        self._spec: tuple[Any, specs.Array] | None = None  # (model, its action spec)

    def action_spec(self, physics: QuadPhysics) -> specs.Array:
        """Torques (3) [N m] or rotor thrusts (4) [N], bounded by the actuators' ctrlrange.

        The bounds are the model's: the rotors' thrust range, or ``vehicle.torque_limit``
        written into the torque actuators by :func:`load`. Ideal torques without a limit give
        an unbounded ``specs.Array``.
        """
        ptr = physics.model.ptr
        if self._spec is not None and self._spec[0] is ptr:  # made once per model
            return self._spec[1]
        q = physics.quad()
        ids = list(q.rotor_ids if self.rotors else q.torque_ids)
        name = "rotor_thrust" if self.rotors else "body_torque"
        m = physics.model
        spec: specs.Array
        if not np.all(m.actuator_ctrllimited[ids]):
            spec = specs.Array((len(ids),), np.float64, name=name)
        else:
            lo = np.array(m.actuator_ctrlrange[ids, 0], dtype=np.float64)
            hi = np.array(m.actuator_ctrlrange[ids, 1], dtype=np.float64)
            spec = specs.BoundedArray((len(ids),), np.float64, lo, hi, name=name)
        self._spec = (ptr, spec)
        return spec

    def get_termination(self, physics: QuadPhysics) -> float | None:
        """0.0 (terminal, discount 0) when |omega| exceeds the envelope or the loop failed."""
        ses = physics.session
        if ses is not None and not ses.running and ses.termination != "completed":
            return 0.0
        q = physics.quad()
        w = physics.data.qvel[q.qvel_rot_adr : q.qvel_rot_adr + 3]
        ww = float(w.dot(w))  # np.linalg.norm(w) is sqrt(w . w): the same number
        if not math.isfinite(ww) or math.sqrt(ww) > self.scenario.file.limits.omega_max:
            return 0.0  # a NaN or infinite rate gives ww NaN or inf
        return None

    def initialize_episode(self, physics: QuadPhysics) -> None:
        """Draw the initial state, the plant inertia and the disturbances of this episode."""
        q = physics.quad()
        m = physics.model.ptr
        if self._plant_inertia is None:
            self._plant_inertia = m.body_inertia[q.body_id].copy()  # the scenario's plant
        draw = draw_episode(self.random, self.options)  # (quad_ctrl.env_task: shared draws)
        m.body_inertia[q.body_id] = self._plant_inertia * draw.inertia_scale
        physics.forget_quad()
        mujoco.mj_setConst(m, physics.data.ptr)  # before the state is set: it uses data as scratch
        with physics.reset_context():
            mujoco.mj_resetDataKeyframe(m, physics.data.ptr, m.key("hover").id)
            quat = draw.quat0_wxyz
            physics.data.qpos[q.qpos_quat_adr : q.qpos_quat_adr + 4] = quat
            physics.data.qvel[q.qvel_rot_adr : q.qvel_rot_adr + 3] = draw.omega0_body
        episode = episode_scenario(self.scenario, draw.seed)
        d = physics.data.ptr
        start = {
            "quat0_wxyz": quat,
            "omega0_body": d.qvel[q.qvel_rot_adr : q.qvel_rot_adr + 3].copy(),
            "max_steps": 2**62,
        }
        ses = physics.session
        if ses is not None and ses.model is m and ses.data is d:  # the loop's arrays reused
            ses.begin(episode, **start)
        else:
            physics.session = Session(episode, m, d, **start)

    def before_step(self, action: np.ndarray, physics: QuadPhysics) -> None:
        """Give the action to the loop as the command of this control step."""
        spec = self.action_spec(physics)
        a = check_action(action, spec.shape, spec.name)
        assert physics.session is not None
        if isinstance(spec, specs.BoundedArray):
            a = np.clip(a, spec.minimum, spec.maximum)
        if self.rotors:
            physics.session.command(rotor_thrust=a)
        else:
            physics.session.command(torque_body=a)

    def disturbance_torque_world(self, physics: QuadPhysics) -> np.ndarray:
        """The disturbance torque being applied, in the world frame (3,) [N m]."""
        q = physics.quad()
        r_world_body = physics.data.xmat[q.body_id].reshape(3, 3)
        tau_body = physics.data.qfrc_applied[q.qvel_rot_adr : q.qvel_rot_adr + 3]
        return r_world_body @ tau_body + physics.data.xfrc_applied[q.body_id, 3:]

    def get_observation(self, physics: QuadPhysics) -> collections.OrderedDict[str, np.ndarray]:
        """Sensor readings only: what the loop measured at this control step."""
        ses = physics.session
        if ses is None:  # before the first reset (dm_control asks for the spec's shapes)
            return collections.OrderedDict(
                gyro=np.zeros(3), quat=np.array([1.0, 0.0, 0.0, 0.0]), accel=np.zeros(3)
            )
        return collections.OrderedDict(gyro=ses.gyro, quat=ses.quat, accel=ses.accel)

    def get_reward(self, physics: QuadPhysics) -> float:
        """Attitude regulation reward in [0, 1] (:func:`quad_ctrl.env_task.attitude_reward`)."""
        q = physics.quad()
        quat = physics.data.qpos[q.qpos_quat_adr : q.qpos_quat_adr + 4]
        w = physics.data.qvel[q.qvel_rot_adr : q.qvel_rot_adr + 3]
        return float(attitude_reward(quat, w, physics.attitude_error_of_state()))


#: the keywords of :class:`AttitudeTask` that :func:`load` passes on
_TASK_KEYS = TASK_KEYS


class QuadEnvironment(control.Environment):
    """dm_control's Environment, checking actions up front and refusing use after close()."""

    _closed = False

    def _require_open(self) -> None:
        if self._closed:
            raise RuntimeError("the environment is closed: make a new one with quad_ctrl.env.load")

    def reset(self) -> Any:
        """Start an episode (RuntimeError once closed)."""
        self._require_open()
        return super().reset()

    def step(self, action: Any) -> Any:
        """One control period; ValueError (nothing changed) for a bad action."""
        self._require_open()
        if self._reset_next_step:  # the step only resets: the task's before_step checks otherwise
            spec = self.action_spec()
            check_action(action, spec.shape, spec.name)
        ts = super().step(action)
        # dm_control gives discount 1 on the time limit's step without asking the task; a state
        # that is also terminal (the envelope left on that step) keeps its discount 0
        if ts.last() and ts.discount != 0.0 and self.truncated():
            if self._task.get_termination(self._physics) == 0.0:
                ts = ts._replace(discount=0.0)
        return ts

    def truncated(self) -> bool:
        """Whether the last step reached the time limit (independent of termination)."""
        return bool(self._step_count >= self._step_limit)

    def close(self) -> None:
        """Free the session; later reset/step raise RuntimeError (safe to call twice)."""
        self._closed = True
        self.physics.session = None
        super().close()


def load(
    scenario: str | os.PathLike[str] = "paper",
    *,
    seed: int | None = None,
    time_limit: float | None = None,
    **task_kwargs: Any,
) -> QuadEnvironment:
    """A dm_control Environment for a scenario (file or shipped name).

    Args:
        scenario: a shipped scenario name or a scenario file.
        seed: seed of the task's random state (an int), or None.
        time_limit: episode length [s], at least one control period (``inf``: no limit;
            default: the scenario's duration); an episode ends at the first control step whose
            count reaches ``time_limit / period`` (dm_control's rule: a limit between two
            control steps is rounded up to the next one).
        **task_kwargs: :class:`AttitudeTask`'s keywords (this module's): ``max_initial_angle``
            [rad], ``max_initial_rate`` [rad/s], ``inertia_scale_range`` (lo, hi) [-].

    Raises:
        ConfigError: the scenario is invalid. ValueError: an argument is out of range.
    """
    check_seed(seed)
    check_scenario_argument(scenario)
    unknown = sorted(set(task_kwargs) - set(_TASK_KEYS))
    if unknown:
        raise TypeError(f"unknown argument {unknown[0]!r}; valid: {', '.join(_TASK_KEYS)}")
    sc = load_scenario(scenario)  # a path, or a shipped name (the CLI's rule)
    sf = sc.file
    check_actuation(sf, scenario)
    time_limit = check_time_limit(sf, time_limit)
    # the loop's own model of the plant (it steps rotor lag, delays and noise itself)
    model = copy.copy(plant_models([sc], batched=False)[0][0])
    if sf.vehicle.actuation == "torque" and sf.vehicle.torque_limit is not None:
        ids = list(QuadModel.from_model(model).torque_ids)  # the MJCF leaves them unlimited
        model.actuator_ctrllimited[ids] = 1
        model.actuator_ctrlrange[ids] = [-sf.vehicle.torque_limit, sf.vehicle.torque_limit]
    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)  # the compiled (MjSpec-edited) model, as MJB
    physics = QuadPhysics.from_byte_string(buf.tobytes())
    body = QuadModel.from_model(model).body_id
    options = TaskOptions.checked(**task_kwargs)
    check_plant_options(options, sf.limits.omega_max, model.body_inertia[body])
    task = AttitudeTask(sc, random=seed, **task_kwargs)
    return QuadEnvironment(
        physics,
        task,
        time_limit=time_limit if time_limit is not None else sf.duration,
        control_timestep=sf.control.period,
    )
