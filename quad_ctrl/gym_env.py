"""A Gymnasium environment over the same attitude task as :mod:`quad_ctrl.env` (dm_control).

``quad_ctrl.gym_env.AttitudeEnv(scenario)``, or ``gymnasium.make("quad_ctrl/Attitude-v0",
scenario=...)`` once this module is imported (``gymnasium.make("quad_ctrl.gym_env:quad_ctrl/
Attitude-v0")`` imports it), wraps the dm_control environment of :func:`quad_ctrl.env.load`:
the same physics, task, reward, randomisation and time limit.

* observation: a ``Dict`` of the same sensor readings as the dm_control environment, float64:
  ``gyro`` (3) [rad/s] in +-2 ``limits.omega_max``; ``quat`` (4, w x y z) in [-1, 1];
  ``accel`` (3) [m/s^2] in +-16 g (a MEMS accelerometer's range). Readings are clipped into
  these bounds. Flatten
  with ``gymnasium.wrappers.FlattenObservation`` for a policy that takes one vector.
* action: the same body torque (3) or rotor thrusts (4), normalised as Gymnasium's checker
  asks: torque in [-1, 1] per axis, a fraction of ``vehicle.torque_limit`` [N m]; rotor thrust in
  [0, 1], ``low + a (high - low)`` of the rotors' thrust range [N]. ``info["action_physical"]``
  and :meth:`AttitudeEnv.physical_action` give the action in N m or N. Actions outside the
  space are clipped into it; an action of another shape (a scalar, ``(1, 3)``) or a
  non-finite one raises ValueError, and the environment stays usable.
* ``terminated``: the body rate left the envelope ``limits.omega_max`` (the dm_control
  environment's discount 0); ``truncated``: the time limit was reached. Each is computed on its
  own, so both are True when the envelope is left on the time limit's step (Gymnasium's
  ``TimeLimit`` rule). The observation of a terminated step repeats the last reading the
  sensors took (the loop ends the episode before it samples them); a learner does not
  bootstrap from it (``terminated``: value 0).
* seeding: ``reset(seed=s)`` seeds the task's random state with ``s``, so its episode equals
  the first episode of ``quad_ctrl.env.load(scenario, seed=s)``; ``reset()`` draws the next one.
* ``render_mode="rgb_array"``: the track camera with the video's overlays (test stand,
  disturbance arrow, reference axes); needs an OpenGL context (EGL, selected at the first
  render unless ``MUJOCO_GL`` is set: :mod:`quad_ctrl.headless_gl`).

* construction arguments are checked as :func:`quad_ctrl.env.load` checks them (ValueError
  naming the argument and value); ``width``/``height`` are ints 1-4096 [px].
* after :meth:`AttitudeEnv.close`, ``reset``/``step``/``render`` raise RuntimeError.

Needs Gymnasium, the ``rl`` extra: ``pip install "quad_ctrl[rl]"``.
"""

from __future__ import annotations

from typing import Any, ClassVar

try:
    import gymnasium
    from gymnasium import spaces
except ImportError:  # pragma: no cover - depends on the installation
    raise ImportError(
        'quad_ctrl.gym_env needs Gymnasium (the "rl" extra): pip install "quad_ctrl[rl]"'
    ) from None
import numpy as np
from dm_env import specs
from numpy.typing import NDArray

from quad_ctrl.env import check_action, load
from quad_ctrl.env_task import episode_time
from quad_ctrl.headless_gl import use_headless_gl

__all__ = ["ENV_ID", "VEC_ENV_ID", "AttitudeEnv", "attitude_spaces", "to_physical"]

#: the id under which :class:`AttitudeEnv` is registered with Gymnasium
ENV_ID = "quad_ctrl/Attitude-v0"
#: the id of the vector environment (:class:`quad_ctrl.vector_env.AttitudeVecEnv`)
VEC_ENV_ID = "quad_ctrl/AttitudeVec-v0"
#: accelerometer range [m/s^2] (16 g)
ACCEL_RANGE = 16 * 9.80665


def attitude_spaces(omega_max: float, rotors: bool, n: int) -> tuple[spaces.Box, spaces.Dict]:
    """(action space, observation space) of one vehicle (see the module's description).

    Args:
        omega_max: the scenario's ``limits.omega_max`` [rad/s] (the gyro's bound is twice it).
        rotors: rotor thrusts (in [0, 1]) rather than body torques (in [-1, 1]).
        n: the action's length (3 torques or 4 thrusts).
    """
    if rotors:  # thrust = low + a (high - low), a in [0, 1]
        action = spaces.Box(0.0, 1.0, (n,), dtype=np.float32)
    else:  # torque = a * limit, a in [-1, 1]
        action = spaces.Box(-1.0, 1.0, (n,), dtype=np.float32)
    w_max = 2.0 * omega_max
    obs = spaces.Dict(
        {
            "gyro": spaces.Box(-w_max, w_max, (3,), dtype=np.float64),
            "quat": spaces.Box(-1.0, 1.0, (4,), dtype=np.float64),
            "accel": spaces.Box(-ACCEL_RANGE, ACCEL_RANGE, (3,), dtype=np.float64),
        }
    )
    return action, obs


def to_physical(
    a: NDArray[np.float64], space: spaces.Box, rotors: bool, low: Any, high: Any
) -> NDArray[np.float64]:
    """Normalised actions (..., n), clipped into ``space``, in N m (torque) or N (thrust).

    ``low``/``high`` are the actuators' bounds: ``low + a (high - low)`` for rotors, ``a high``
    for torques.
    """
    a = np.clip(a, space.low, space.high)
    if rotors:
        return low + a * (high - low)
    return a * high


def clipped_observation(readings: Any, space: spaces.Dict) -> dict[str, NDArray[np.float64]]:
    """The readings (a mapping of arrays) as float64, clipped into the observation space."""
    return {
        k: np.clip(np.asarray(readings[k], dtype=np.float64), sp.low, sp.high)
        for k, sp in space.spaces.items()
    }


class AttitudeEnv(gymnasium.Env):
    """Regulate the attitude to the identity against the scenario's disturbances (Gymnasium).

    Args:
        scenario: a shipped scenario name or a scenario file path.
        time_limit: episode length [s] (default: the scenario's duration), rounded up to a
            whole number of control periods (:func:`quad_ctrl.env.load`).
        render_mode: None or ``"rgb_array"``.
        width, height: rendered image size [px].
        **task_kwargs: passed to :class:`quad_ctrl.env.AttitudeTask` (``max_initial_angle``
            [rad], ``max_initial_rate`` [rad/s], ``inertia_scale_range`` [-]).

    Raises:
        ValueError: ideal-torque actuation without ``vehicle.torque_limit`` (an RL action
            space must be bounded), or an unknown ``render_mode``.
    """

    #: render_fps is set per instance: one frame per control step (real time)
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 1000}

    def __init__(
        self,
        scenario: str = "paper",
        *,
        time_limit: float | None = None,
        render_mode: str | None = None,
        width: int = 320,
        height: int = 240,
        **task_kwargs: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: valid: None, 'rgb_array'")
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= 4096:
                raise ValueError(f"{name}: must be an int 1-4096 [px], got {v!r}")
        self._env = load(scenario, seed=None, time_limit=time_limit, **task_kwargs)
        task = self._env.task
        sf = task.scenario.file
        spec = self._env.action_spec()
        if not isinstance(spec, specs.BoundedArray):
            raise ValueError(
                f"scenario {scenario}: vehicle.torque_limit is not set, but a Gymnasium action "
                "space must be bounded: add vehicle.torque_limit [N m] to the scenario"
            )
        self._low = np.array(spec.minimum, dtype=np.float64)
        self._high = np.array(spec.maximum, dtype=np.float64)
        self.rotors = task.rotors
        self.action_space, self.observation_space = attitude_spaces(
            sf.limits.omega_max, self.rotors, spec.shape[0]
        )
        self.metadata = {**self.metadata, "render_fps": 1.0 / sf.control.period}
        self.render_mode = render_mode
        self._size = (int(height), int(width))
        self._renderer: Any = None
        self._done = True
        self._closed = False

    @property
    def dm_env(self) -> Any:
        """The wrapped ``dm_control.rl.control.Environment``."""
        return self._env

    def physical_action(self, action: NDArray[Any]) -> NDArray[np.float64]:
        """The action in physical units: body torque [N m] or rotor thrusts [N].

        Args:
            action: a normalised action (clipped into the action space first).
        """
        a = check_action(action, self.action_space.shape, "AttitudeEnv")
        return to_physical(a, self.action_space, self.rotors, self._low, self._high)

    def _obs(self, ts: Any) -> dict[str, NDArray[np.float64]]:
        return clipped_observation(ts.observation, self.observation_space)

    def _info(self, action_physical: NDArray[np.float64] | None) -> dict[str, Any]:
        physics = self._env.physics
        h = float(physics.model.opt.timestep)
        info: dict[str, Any] = {
            "time": float(episode_time(round(float(physics.data.time) / h), h)),
            "attitude_error": physics.attitude_error(),
        }
        if action_physical is not None:
            info["action_physical"] = action_physical.copy()
        return info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[np.float64]], dict[str, Any]]:
        """Start an episode; with ``seed``, the task's random state is seeded with it first."""
        self._require_open()
        super().reset(seed=seed)
        if seed is not None:
            self._env.task.random.seed(seed)
        ts = self._env.reset()
        self._done = False
        return self._obs(ts), self._info(None)

    def step(
        self, action: NDArray[Any]
    ) -> tuple[dict[str, NDArray[np.float64]], float, bool, bool, dict[str, Any]]:
        """One control period of the scenario with the (normalised) action.

        Raises:
            ValueError: the action's shape is not the action space's, or it is not finite
                (nothing is stepped; the episode goes on).
            RuntimeError: no episode is running, or the environment is closed.
        """
        self._require_open()
        if self._done:
            raise RuntimeError("the episode is over (or never started): call reset() first")
        u = self.physical_action(action)
        ts = self._env.step(u)
        terminated = bool(ts.last() and ts.discount == 0.0)  # each on its own: both may hold
        truncated = bool(ts.last() and self._env.truncated())
        self._done = terminated or truncated
        return self._obs(ts), float(ts.reward), terminated, truncated, self._info(u)

    def render(self) -> NDArray[np.uint8] | None:
        """An RGB image (H, W, 3) of the vehicle with the overlays, or None without a mode."""
        self._require_open()
        if self.render_mode is None:
            return None
        import mujoco

        from quad_ctrl.outputs.video import configure_scene, draw_overlays

        physics = self._env.physics
        if self._renderer is None:
            use_headless_gl()  # EGL unless the user chose MUJOCO_GL (quad_ctrl.headless_gl)
            model = physics.model.ptr
            configure_scene(model)
            try:
                self._renderer = mujoco.Renderer(model, *self._size)
            except Exception as exc:  # no GL context, or a size beyond the framebuffer
                raise RuntimeError(
                    f"cannot create the offscreen renderer (set MUJOCO_GL=egl?): {exc}"
                ) from None
            self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        r = self._renderer
        r.update_scene(physics.data.ptr, camera="track")
        draw_overlays(
            r.scene,
            physics.quad(),
            physics.data.ptr,
            torque_world=self._env.task.disturbance_torque_world(physics),
            quat_ref_wxyz=np.array([1.0, 0.0, 0.0, 0.0]),
        )
        return r.render()

    def _require_open(self) -> None:
        if self._closed:
            raise RuntimeError("the environment is closed: make a new one")

    def close(self) -> None:
        """Free the renderer and the episode; later use raises RuntimeError (safe twice)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if not self._closed:
            self._closed = True
            self._done = True
            self._env.close()


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="quad_ctrl.gym_env:AttitudeEnv")
if VEC_ENV_ID not in gymnasium.registry:
    gymnasium.register(id=VEC_ENV_ID, vector_entry_point="quad_ctrl.vector_env:AttitudeVecEnv")
