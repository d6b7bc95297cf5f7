"""The dm_control environment: dm_env conformance, determinism, a random-policy rollout."""

import unittest

import numpy as np
from dm_env import test_utils

from quad_ctrl.env import load


class PaperEnvConformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return load("paper", seed=0, time_limit=0.2)


class RotorEnvConformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return load("rotors_stand", seed=0, time_limit=0.2)


def _rollout(env, policy_seed):
    rng = np.random.default_rng(policy_seed)
    spec = env.action_spec()
    ts = env.reset()
    obs, rew = [ts.observation["quat"].copy()], []
    while not ts.last():
        ts = env.step(rng.uniform(spec.minimum, spec.maximum) * 0.05)
        obs.append(ts.observation["quat"].copy())
        rew.append(ts.reward)
    return np.array(obs), np.array(rew), ts


def test_random_policy_rollout_and_episode_randomisation():
    env = load("paper", seed=3, time_limit=0.5, inertia_scale_range=(0.8, 1.2))
    assert env.action_spec().shape == (3,) and set(env.observation_spec()) == {
        "gyro",
        "quat",
        "accel",
    }
    o1, r1, last = _rollout(env, 0)
    assert len(r1) == 500 and np.all((r1 >= 0) & (r1 <= 1)) and last.discount == 1.0
    np.testing.assert_allclose(np.linalg.norm(o1, axis=1), 1.0, atol=1e-9)
    j1 = env.physics.model.body_inertia[1].copy()
    o2, _, _ = _rollout(env, 0)  # a new episode: another initial attitude and inertia
    assert not np.allclose(o1[0], o2[0]) and not np.allclose(j1, env.physics.model.body_inertia[1])
    # the same task seed and policy give bitwise the same episodes
    e1, e2 = load("paper", seed=7, time_limit=0.3), load("paper", seed=7, time_limit=0.3)
    a, ra, _ = _rollout(e1, 1)
    b, rb, _ = _rollout(e2, 1)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ra, rb)


def test_regulating_policy_earns_more_than_doing_nothing():
    def run(policy):
        env = load("paper", seed=2, time_limit=3.0)
        ts = env.reset()
        total = 0.0
        while not ts.last():
            ts = env.step(policy(ts.observation))
            total += ts.reward
        return total

    def pd(obs):  # the hinf law on the observations: u = b Y - a omega
        w, x, y, z = obs["quat"]
        yv = -4 * w * np.array([x, y, z])
        return np.clip(2.0 * yv - 2.1708 * obs["gyro"], -5, 5)

    assert run(pd) > 1.5 * run(lambda obs: np.zeros(3))
