"""The PPO example's stable-baselines3 part: the ``VecEnv`` adapter, training, the policy.

Imported by ``train_ppo.py`` only after its command line is parsed and checked, so that
``--help`` and the flag checks work without stable-baselines3 and torch (install:
examples/rl/README.md).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
import torch
from evaluation import OBS_KEYS, flatten
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

from quad_ctrl.vector_env import AttitudeVecEnv

__all__ = ["SB3AttitudeVecEnv", "one_torch_thread", "ppo_policy", "train"]


def one_torch_thread() -> int:
    """Run torch on one thread (the loop's batch has its own); the thread count torch reports."""
    torch.set_num_threads(1)
    return int(torch.get_num_threads())


class SB3AttitudeVecEnv(VecEnv):
    """stable-baselines3's ``VecEnv`` over an :class:`AttitudeVecEnv` with ``SAME_STEP`` autoreset.

    Observations are flattened (:func:`evaluation.flatten`, float32 (B, 10)); the step that
    ends an episode returns the next episode's first observation, the ended one's last in
    ``infos[k]["terminal_observation"]``, with ``infos[k]["TimeLimit.truncated"]`` True on a
    time-limit end (SB3 then bootstraps the value), as SB3's own vector environments do.
    ``seed(s)`` (``PPO(seed=s)`` calls it) makes the next reset seed vehicle k with ``s + k``.
    """

    def __init__(self, env: AttitudeVecEnv) -> None:
        if env.autoreset_mode.value != "SameStep":
            raise ValueError("SB3AttitudeVecEnv needs autoreset_mode='SameStep' (SB3's autoreset)")
        self.env = env
        sub = env.single_observation_space.spaces
        low = np.concatenate([sub[k].low for k in OBS_KEYS]).astype(np.float32)
        high = np.concatenate([sub[k].high for k in OBS_KEYS]).astype(np.float32)
        super().__init__(env.num_envs, spaces.Box(low, high), env.single_action_space)
        self._actions = np.zeros(self.action_space.shape, np.float32)

    def reset(self) -> np.ndarray:
        seed = None if self._seeds[0] is None else [int(s) for s in self._seeds]  # type: ignore[arg-type]
        obs, _ = self.env.reset(seed=seed)
        self._reset_seeds()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return flatten(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, reward, terminated, truncated, info = self.env.step(self._actions)
        done = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for k in np.flatnonzero(done):
            last = info["final_obs"][k]
            infos[k]["terminal_observation"] = flatten({n: v[None] for n, v in last.items()})[0]
            infos[k]["TimeLimit.truncated"] = bool(truncated[k])  # the time limit wins
        return flatten(obs), reward.astype(np.float32), done, infos

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        # one environment steps every vehicle: its attributes are every vehicle's
        value = None if attr_name == "render_mode" else getattr(self.env, attr_name)
        return [value] * len(list(self._get_indices(indices)))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise AttributeError(f"{type(self).__name__}: attributes are not set per vehicle")

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kw: Any) -> list[Any]:
        raise AttributeError(f"{type(self).__name__}: methods are not called per vehicle")

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(list(self._get_indices(indices)))


def train(
    args: argparse.Namespace, seed: int, env: AttitudeVecEnv
) -> tuple[PPO, VecNormalize, float]:
    """PPO trained from ``seed`` on ``env`` (``args.n_envs`` vehicles): (model, stats, wall [s]).

    PPO trains whole rollouts (``n_envs * n_steps`` env steps each), so ``model.num_timesteps``
    is ``args.timesteps`` rounded up to a whole rollout.
    """
    venv = VecNormalize(
        VecMonitor(SB3AttitudeVecEnv(env)),
        norm_obs=True,
        norm_reward=False,
        gamma=args.gamma,
    )
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=args.n_steps,
        batch_size=args.batch_size,
        n_epochs=args.n_epochs,
        gamma=args.gamma,
        learning_rate=args.learning_rate,
        policy_kwargs={"log_std_init": args.log_std_init},
        seed=seed,
        device="cpu",
        verbose=args.verbose,
    )
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.timesteps, progress_bar=False)
    wall = time.perf_counter() - t0
    model.save(args.out / f"ppo_seed{seed}.zip")
    venv.save(str(args.out / f"vecnormalize_seed{seed}.pkl"))
    venv.training = False
    venv.close()
    return model, venv, wall


def ppo_policy(model: PPO, norm: VecNormalize) -> Any:
    """The learned policy, deterministic, on observations normalised by the training stats."""

    def act(obs: dict[str, np.ndarray]) -> np.ndarray:
        action, _ = model.predict(norm.normalize_obs(flatten(obs)), deterministic=True)
        return np.asarray(action, dtype=np.float32)

    return act
