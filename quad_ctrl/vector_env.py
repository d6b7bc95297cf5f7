"""A Gymnasium ``VectorEnv`` of B vehicles on the batched closed loop (the attitude task).

``quad_ctrl.vector_env.AttitudeVecEnv(num_envs, scenario)``, or
``gymnasium.make_vec("quad_ctrl/AttitudeVec-v0", num_envs=256, scenario="paper")`` once
:mod:`quad_ctrl.gym_env` is imported: B independent copies of the Gymnasium environment
:class:`quad_ctrl.gym_env.AttitudeEnv`, stepped together by the one closed loop's batched
machinery (:class:`quad_ctrl.sim.agents.AgentBatch`: the shards' mjBatch, no Python per vehicle
and step).

* spaces: each vehicle's are :class:`~quad_ctrl.gym_env.AttitudeEnv`'s (``single_*``); the
  batched ones (``observation_space``, ``action_space``) lead with B. Actions (B, 3) torques in
  [-1, 1] of ``vehicle.torque_limit`` or (B, 4) thrusts in [0, 1] of the rotors' range, clipped
  into the space; another shape or a non-finite action raises ValueError (nothing stepped).
* task: the same draws, reward, termination and truncation as the single environment
  (:mod:`quad_ctrl.env_task`): ``terminated`` and ``truncated`` each on its own (both True when
  the envelope is left on the time limit's step), and a terminated vehicle's observation is
  the last reading its sensors took. Vehicle k's task random state is seeded with ``seed + k`` by
  ``reset(seed=seed)`` (or with ``seed[k]`` for a list), so its episodes are those of
  ``AttitudeEnv`` reset with that seed: the observations and rewards are bitwise equal
  (tested), except the reward of a terminal step on which the loop ended the vehicle between
  two control steps (a control period of several physics steps): the batch steps the ended
  vehicle's physics to the control step, the single environment stops.
* autoreset (``autoreset_mode``): ``NEXT_STEP`` (Gymnasium's default): the step after a
  vehicle's episode ended (``terminated`` or ``truncated``) starts its next episode: its action
  is ignored, its observation is the new episode's first, with reward 0 and both flags False.
  ``SAME_STEP`` (what stable-baselines3's vector environments do): the step that ends an episode
  starts the next one and returns its first observation, with the ended episode's last in
  ``info["final_obs"]`` (an object array, None for the others) and its info in
  ``info["final_info"]``, each with its ``_key`` mask.
* ``info``: ``time`` (each vehicle's episode time [s], on the physics-step grid),
  ``attitude_error`` (true geodesic error [rad]), ``action_physical`` (B, n) [N m or N] on
  steps, each with its ``_key`` mask (all True).
* after :meth:`AttitudeVecEnv.close`, ``reset``/``step`` raise RuntimeError.
"""

from __future__ import annotations

from typing import Any, ClassVar

import mujoco
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from quad_ctrl.env import check_action
from quad_ctrl.env_task import (
    TaskOptions,
    attitude_reward,
    check_actuation,
    check_plant_options,
    check_scenario_argument,
    check_time_limit,
    draw_episode,
    episode_scenario,
    episode_time,
    step_limit,
)
from quad_ctrl.gym_env import attitude_spaces, clipped_observation, to_physical
from quad_ctrl.rotations import geodesic_angle
from quad_ctrl.scenario import load_scenario
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.agents import AgentBatch, Episode

__all__ = ["MAX_ENVS", "AttitudeVecEnv"]

#: the most vehicles one vector environment steps
MAX_ENVS = 65536

_QPOS, _QVEL = mujoco.mjtState.mjSTATE_QPOS, mujoco.mjtState.mjSTATE_QVEL


class AttitudeVecEnv(VectorEnv):
    """B vehicles regulating their attitude against the scenario's disturbances (Gymnasium).

    Args:
        num_envs: B, the number of vehicles (1 .. :data:`MAX_ENVS`).
        scenario: a shipped scenario name or a scenario file path.
        time_limit: episode length [s] (default: the scenario's duration; ``inf``: none).
        nthread: threads of the batch (0: the usable cores).
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` or ``SAME_STEP`` (or their values).
        **task_kwargs: the task's keywords (``max_initial_angle`` [rad],
            ``max_initial_rate`` [rad/s], ``inertia_scale_range`` [-]).

    Raises:
        ValueError: an argument out of range (named with its value), or an unbounded action
            (ideal torque without ``vehicle.torque_limit``). ConfigError: the scenario.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": [],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 16,
        scenario: str = "paper",
        *,
        time_limit: float | None = None,
        nthread: int = 0,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **task_kwargs: Any,
    ) -> None:
        modes = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in modes:
            raise ValueError(
                f"autoreset_mode: must be AutoresetMode.NEXT_STEP or SAME_STEP (or "
                f"{modes[0].value!r}, {modes[1].value!r}), got {autoreset_mode!r}"
            )
        self.autoreset_mode = mode
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise ValueError(f"num_envs: must be an int 1-{MAX_ENVS}, got {num_envs!r}")
        if not 1 <= num_envs <= MAX_ENVS:
            raise ValueError(f"num_envs: must be an int 1-{MAX_ENVS}, got {num_envs!r}")
        if isinstance(nthread, bool) or not isinstance(nthread, (int, np.integer)) or nthread < 0:
            raise ValueError(f"nthread: must be an int >= 0 (0: all cores), got {nthread!r}")
        check_scenario_argument(scenario)
        self.options = TaskOptions.checked(**task_kwargs)
        sc = load_scenario(scenario)
        sf = sc.file
        check_actuation(sf, scenario)
        limit = check_time_limit(sf, time_limit)
        self.time_limit = sf.duration if limit is None else limit
        self._step_limit = step_limit(self.time_limit, sf.control.period, sf.physics.timestep)
        self.rotors = sf.vehicle.actuation == "rotors"
        if not self.rotors and sf.vehicle.torque_limit is None:
            raise ValueError(
                f"scenario {scenario}: vehicle.torque_limit is not set, but a Gymnasium action "
                "space must be bounded: add vehicle.torque_limit [N m] to the scenario"
            )
        self.scenario = sc
        self.num_envs = n = int(num_envs)
        self._batch = AgentBatch(sc, n, nthread=int(nthread))
        try:  # the plant's principal inertia (each vehicle's: one scenario)
            check_plant_options(self.options, sf.limits.omega_max, self._batch.g.principal[0])
        except ValueError:
            self._batch.close()
            raise
        if not self._batch.expanded and self.options.inertia_scale_range != (1.0, 1.0):
            self._batch.close()
            raise ValueError(
                f"inertia_scale_range: {self.options.inertia_scale_range!r}: this vehicle's "
                "principal axes are not its body axes, so the vector environment cannot draw "
                "its inertia per vehicle: use (1, 1)"
            )
        g = self._batch.g
        q = g.quad
        if self.rotors:
            ids = list(q.rotor_ids)
            self._low = np.array(g.model.actuator_ctrlrange[ids, 0], dtype=np.float64)
            self._high = np.array(g.model.actuator_ctrlrange[ids, 1], dtype=np.float64)
        else:
            lim = float(sf.vehicle.torque_limit)  # type: ignore[arg-type]
            self._low, self._high = np.full(3, -lim), np.full(3, lim)
        self.single_action_space, self.single_observation_space = attitude_spaces(
            sf.limits.omega_max, self.rotors, 4 if self.rotors else 3
        )
        self.action_space = batch_space(self.single_action_space, n)
        self.observation_space = batch_space(self.single_observation_space, n)
        self._qa, self._va = q.qpos_quat_adr, q.qvel_rot_adr
        self._randoms = [np.random.RandomState() for _ in range(n)]
        self._count = np.zeros(n, dtype=np.int64)
        self._done = np.zeros(n, dtype=bool)
        self._started = False
        self.closed = False

    # -- episodes ---------------------------------------------------------------------------------
    def _begin(self, ks: Any) -> None:
        """New episodes of vehicles ``ks`` from each one's task random state."""
        eps = []
        for k in ks:
            d = draw_episode(self._randoms[k], self.options)
            eps.append(
                Episode(episode_scenario(self.scenario, d.seed), d.inertia_scale,
                        d.quat0_wxyz, d.omega0_body)
            )  # fmt: skip
        self._batch.begin(list(ks), eps)
        self._count[list(ks)] = 0

    def _seed(self, seed: Any) -> None:
        n = self.num_envs
        if isinstance(seed, (list, tuple, np.ndarray)):
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed: a list of {n} ints (one per vehicle), got {len(seeds)}")
        else:
            seeds = [int(seed) + k for k in range(n)]
        for k, s in enumerate(seeds):
            if isinstance(s, (bool, np.bool_)) or not isinstance(s, (int, np.integer)):
                raise ValueError(f"seed: must be an int, a list of ints or None, got {s!r}")
            self._randoms[k].seed(int(s))

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[np.float64]], dict[str, Any]]:
        """New episodes of every vehicle; ``seed``: vehicle k's random state seeded ``seed + k``.

        Raises:
            RuntimeError: the environment is closed. ValueError: a bad seed.
        """
        self._require_open()
        if isinstance(seed, (list, tuple, np.ndarray)):
            self._seed(seed)
            super().reset(seed=int(seed[0]))
        else:
            if seed is not None:
                if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
                    raise ValueError(f"seed: must be an int, a list of ints or None, got {seed!r}")
                self._seed(seed)
            super().reset(seed=seed)
        self._begin(range(self.num_envs))
        self._done[:] = False
        self._started = True
        return self._obs(), self._info(None)

    # -- stepping ---------------------------------------------------------------------------------
    def step(
        self, actions: Any
    ) -> tuple[
        dict[str, NDArray[np.float64]],
        NDArray[np.float64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        dict[str, Any],
    ]:
        """One control period of every vehicle with its (normalised) action.

        Raises:
            ValueError: the actions' shape is not the action space's, or one is not finite
                (nothing is stepped). RuntimeError: not reset yet, or closed.
        """
        self._require_open()
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = check_action(actions, self.action_space.shape, "AttitudeVecEnv")
        u = to_physical(a, self.single_action_space, self.rotors, self._low, self._high)
        same = self.autoreset_mode is AutoresetMode.SAME_STEP
        resetting = np.zeros_like(self._done) if same else self._done.copy()
        live = ~resetting
        if self.rotors:
            self._batch.command(rotor_thrust=u)
        else:
            self._batch.command(torque_body=u)
        self._batch.step()
        self._count[live] += 1
        # each on its own (Gymnasium's TimeLimit rule): both True when the envelope is left on
        # the time limit's step
        truncated = live & (self._count >= self._step_limit)
        terminated = live & (self._batch.codes != L.OK)
        qpos, qvel = self._batch.component(_QPOS), self._batch.component(_QVEL)
        quat = qpos[:, self._qa : self._qa + 4]
        err = geodesic_angle(quat)
        reward = attitude_reward(quat, qvel[:, self._va : self._va + 3], err)
        reward[resetting] = 0.0
        done = terminated | truncated
        final: dict[str, Any] = {}
        if same and done.any():  # the ended episodes' last observation and info, then reset
            last, last_info = self._obs(), self._info(u, err)
            obs_list = np.full(self.num_envs, None, dtype=object)
            for k in np.flatnonzero(done):
                obs_list[k] = {key: v[k].copy() for key, v in last.items()}
            final = {"final_obs": obs_list, "_final_obs": done.copy()}
            final["final_info"] = {
                key: v for key, v in last_info.items() if not key.startswith("_")
            }
            final["final_info"].update({f"_{key}": done.copy() for key in final["final_info"]})
            final["_final_info"] = done.copy()
            resetting = done
        if resetting.any():
            self._begin(np.flatnonzero(resetting))
            err = None  # the new episodes' attitudes
        self._done = np.zeros_like(done) if same else done
        return self._obs(), reward, terminated, truncated, {**self._info(u, err), **final}

    def _obs(self) -> dict[str, NDArray[np.float64]]:
        m = self._batch.meas
        readings = {
            "gyro": m[:, L.MS_GYRO : L.MS_GYRO + 3],
            "quat": m[:, L.MS_QUAT : L.MS_QUAT + 4],
            "accel": m[:, L.MS_ACCEL : L.MS_ACCEL + 3],
        }
        return clipped_observation(readings, self.observation_space)

    def _info(
        self, action_physical: NDArray[np.float64] | None, error: NDArray[np.float64] | None = None
    ) -> dict[str, Any]:
        """The step's info; ``error``: the attitude errors if known (of the current attitudes)."""
        if error is None:
            error = geodesic_angle(self._batch.component(_QPOS)[:, self._qa : self._qa + 4])
        info: dict[str, Any] = {
            "time": episode_time(self._batch.steps(), self._batch.h),
            "attitude_error": error,
        }
        if action_physical is not None:
            info["action_physical"] = action_physical.copy()
        for key in list(info):
            info[f"_{key}"] = np.ones(self.num_envs, dtype=bool)
        return info

    # -- closing ----------------------------------------------------------------------------------
    def _require_open(self) -> None:
        if self.closed:
            raise RuntimeError("the environment is closed: make a new one")

    def close_extras(self, **kwargs: Any) -> None:
        """Free the batch and its threads (``close()``; safe twice)."""
        self._batch.close()
