"""The PPO example's task and evaluation, without stable-baselines3 (importable by the suite).

:func:`make_env` is the task: quad_ctrl's attitude task (:mod:`quad_ctrl.env_task`) on the
vector environment :class:`quad_ctrl.vector_env.AttitudeVecEnv`, autoreset ``SAME_STEP``.
:func:`evaluate` flies each vehicle's first episode from the fixed evaluation seeds with a
policy ``act(obs) -> action`` (normalised actions, the Gymnasium space's), and measures:

* ``return``: the sum of the task's reward over the episode (in [0, 1] per control step,
  :func:`quad_ctrl.env_task.attitude_reward`);
* ``iae_rad_s``: IAE of the true geodesic attitude error e [rad]: period x sum of e(t_k) over
  the episode's control steps k = 0 .. N-1 (t_0 = 0, the reset state: the rectangle rule of
  :mod:`quad_ctrl.metrics`) [rad s];
* ``energy_n2m2s``: control energy, period x sum of |u_k|^2 of the applied torque [N^2 m^2 s]
  (:mod:`quad_ctrl.metrics`' ``control_energy``); ``peak_torque_n_m``: max |u_k| [N m];
* ``terminated``: the episode ended early (body rate beyond ``limits.omega_max``); its IAE and
  energy cover the time it flew.

:func:`hinf_policy` is the paper's law as such a policy: the scenario's ``[controllers.hinf]``
through the numpy form of :class:`quad_ctrl.controllers.laws.hinf.HinfController`, reading the
environment's observations (what the law reads in ``quad-ctrl run``: gyro, quaternion sensor).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from quad_ctrl.controllers import Observation
from quad_ctrl.vector_env import AttitudeVecEnv

#: evaluation episode k is vehicle k reset with seed EVAL_SEED + k (far from the training
#: resets' seeds, training seed + k)
EVAL_SEED = 1_000_000
#: observation keys, in the order the flat vector holds them
OBS_KEYS = ("gyro", "quat", "accel")
#: the per-policy means written to results.json (each finite)
MEAN_KEYS = ("mean_return", "mean_iae_rad_s", "mean_energy_n2m2s", "mean_peak_torque_n_m")

Policy = Callable[[dict[str, np.ndarray]], np.ndarray]


def make_env(
    num_envs: int,
    scenario: str = "paper",
    *,
    time_limit: float = 1.0,
    max_angle: float = 0.5,
    max_rate: float = 1.0,
    nthread: int = 1,
) -> AttitudeVecEnv:
    """The task's vector environment of ``num_envs`` vehicles (autoreset ``SAME_STEP``).

    Args:
        num_envs: vehicles B.
        scenario: a shipped scenario name or a scenario file.
        time_limit: episode length [s].
        max_angle: initial tilt bound [rad] (angle uniform in [0, max_angle], uniform axis).
        max_rate: initial body-rate bound [rad/s] per axis (uniform).
        nthread: threads of the batch (0: all cores).
    """
    return AttitudeVecEnv(
        num_envs,
        scenario,
        time_limit=time_limit,
        nthread=nthread,
        autoreset_mode="SameStep",
        max_initial_angle=max_angle,
        max_initial_rate=max_rate,
    )


def flatten(obs: dict[str, np.ndarray]) -> np.ndarray:
    """The Dict observation (B, ...) as one float32 vector per vehicle (B, 10)."""
    return np.concatenate([obs[k] for k in OBS_KEYS], axis=1).astype(np.float32)


def evaluate(env: AttitudeVecEnv, act: Policy) -> dict[str, Any]:
    """Fly vehicle k's first episode from seed ``EVAL_SEED + k`` with ``act``, for every k.

    Returns the per-episode ``return``, ``iae_rad_s``, ``energy_n2m2s``, ``peak_torque_n_m``
    (see the module's description), their means (:data:`MEAN_KEYS`), ``terminated`` (how many
    ended early) and ``eval_wall_s`` (the wall time of the evaluation [s]).
    """
    n = env.num_envs
    period = env.scenario.file.control.period
    t0 = time.perf_counter()
    obs, info = env.reset(seed=[EVAL_SEED + k for k in range(n)])
    ret, iae, energy, peak = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    err = np.asarray(info["attitude_error"], dtype=np.float64)
    live = np.ones(n, dtype=bool)
    ended_early = np.zeros(n, dtype=bool)
    while live.any():
        iae[live] += period * err[live]  # e(t_k), the state this step starts from
        obs, reward, terminated, truncated, info = env.step(act(obs))
        u2 = np.sum(info["action_physical"] ** 2, axis=1)
        ret[live] += reward[live]
        energy[live] += period * u2[live]
        peak[live] = np.maximum(peak[live], np.sqrt(u2[live]))
        ended_early |= live & terminated
        live &= ~(terminated | truncated)
        err = np.asarray(info["attitude_error"], dtype=np.float64)
    per = {"return": ret, "iae_rad_s": iae, "energy_n2m2s": energy, "peak_torque_n_m": peak}
    out: dict[str, Any] = {f"mean_{k}": float(np.mean(v)) for k, v in per.items()}
    out["terminated"] = int(np.sum(ended_early))
    out["eval_wall_s"] = time.perf_counter() - t0
    out.update({k: [float(x) for x in v] for k, v in per.items()})
    return out


def hinf_policy(env: AttitudeVecEnv) -> Policy:
    """The scenario's hinf law as a policy: its torque [N m] / ``vehicle.torque_limit``.

    The torque is saturated at the limit (as the loop saturates it); the law's
    ``torque_applied_body`` is the previous step's saturated torque (zeros at the start).

    Raises:
        ValueError: the scenario's actions are rotor thrusts (the law commands torques).
        UnknownPluginError: the scenario has no ``[controllers.hinf]`` (the message lists its
            labels).
    """
    sc = env.scenario
    if env.rotors:
        raise ValueError(
            f"scenario {sc.source}: vehicle.actuation = 'rotors', but the comparison flies the "
            "hinf torque law: use a scenario with actuation = 'torque' (such as paper)"
        )
    spec = sc.controller("hinf")
    period = sc.file.control.period
    limit = float(sc.file.vehicle.torque_limit)
    law = spec.cls(spec.params, dt=period, batch_size=env.num_envs)
    law.reset()
    identity = np.tile([1.0, 0.0, 0.0, 0.0], (env.num_envs, 1))
    applied = np.zeros((env.num_envs, 3))

    def act(obs: dict[str, np.ndarray]) -> np.ndarray:
        o = Observation(
            gyro_body=obs["gyro"],
            quat_wxyz=obs["quat"],
            accel_body=obs["accel"],
            torque_applied_body=applied,
            quat_ref_wxyz=identity,
            dt=period,
            t=0.0,  # the law is time-invariant
        )
        torque = np.clip(law.compute(o).torque_body, -limit, limit)
        applied[:] = torque
        return (torque / limit).astype(np.float32)

    return act
