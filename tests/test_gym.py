"""The Gymnasium environment: Gymnasium's own checker, bounds, episode ends, seeding, same task."""

import importlib
import sys
import warnings

import mujoco
import numpy as np
import pytest
from conftest import PAPER

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

from quad_ctrl.env import load  # noqa: E402
from quad_ctrl.gym_env import ENV_ID, AttitudeEnv  # noqa: E402


def _gl_available():
    try:
        with mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16):
            return True
    except Exception:  # pragma: no cover - depends on the machine
        return False


GL = _gl_available()


@pytest.mark.parametrize("scenario", ["paper", "rotors_stand"])
def test_gymnasium_env_checker_passes_without_warnings(scenario):
    env = gym.make(ENV_ID, scenario=scenario, time_limit=0.05)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=not GL)  # renders rgb_array when it can
    assert [str(w.message) for w in caught] == []
    env.close()


def test_action_bounds_are_the_vehicles_limits():
    env = AttitudeEnv("paper", time_limit=0.01)
    assert env.action_space.shape == (3,)
    np.testing.assert_array_equal(env.action_space.low, -1.0)
    np.testing.assert_array_equal(env.physical_action(np.ones(3)), [50.0, 50.0, 50.0])
    np.testing.assert_array_equal(env.physical_action(-2 * np.ones(3)), [-50.0] * 3)  # clipped
    spec = env.dm_env.action_spec()  # the dm_env one: the same limit, in N m
    np.testing.assert_array_equal(spec.maximum, [50.0] * 3)
    rot = AttitudeEnv("rotors_stand", time_limit=0.01)
    assert rot.action_space.shape == (4,) and np.all(rot.action_space.low == 0.0)
    lo, hi = rot.dm_env.physics.model.actuator_ctrlrange[
        list(rot.dm_env.physics.quad().rotor_ids)
    ].T
    np.testing.assert_array_equal(rot.physical_action(np.ones(4)), hi)  # the MJCF's 4 N
    np.testing.assert_array_equal(rot.physical_action(np.zeros(4)), lo)
    assert hi[0] == 4.0
    rot.reset(seed=0)
    info = rot.step(np.full(4, 0.5, dtype=np.float32))[-1]
    np.testing.assert_array_equal(info["action_physical"], lo + 0.5 * (hi - lo))
    # the loop's rotor command is the physical action (the mixer gives the same thrusts back);
    # the force MuJoCo applies follows it through the scenario's motor lag
    from quad_ctrl.sim import layout as L

    ses = rot.dm_env.physics.session
    np.testing.assert_allclose(ses.g.vs[0, L.VS_F_CMD : L.VS_F_CMD + 4], [2.0] * 4, atol=1e-12)
    f = rot.dm_env.physics.data.ctrl[list(rot.dm_env.physics.quad().rotor_ids)]
    assert np.all(f < 2.0) and np.all(f > 9.81 * 0.74 / 4)


def test_unlimited_ideal_torque_is_refused(tmp_path):
    p = tmp_path / "nolimit.toml"
    p.write_text("\n".join(ln for ln in PAPER.read_text().splitlines() if "torque_limit" not in ln))
    with pytest.raises(ValueError, match=r"vehicle\.torque_limit"):
        AttitudeEnv(str(p))


def test_time_limit_truncates_and_the_envelope_terminates():
    env = AttitudeEnv("paper", time_limit=0.03)
    env.reset(seed=1)
    n, done = 0, False
    while not done:
        _, reward, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
        n += 1
        done = terminated or truncated
        assert 0.0 <= reward <= 1.0
    assert (n, truncated, terminated) == (30, True, False)  # 0.03 s of 1 ms steps
    assert info["time"] == pytest.approx(0.03)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3, dtype=np.float32))
    # full torque on every axis: 50 N m on ~6e-3 kg m^2 leaves the 100 rad/s envelope
    env = AttitudeEnv("paper", time_limit=1.0)
    env.reset(seed=1)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        obs, _, terminated, truncated, _ = env.step(np.ones(3, dtype=np.float32))
        steps += 1
    assert terminated and not truncated and steps < 50
    assert np.linalg.norm(env.dm_env.physics.data.qvel[:3]) > 100.0
    assert obs in env.observation_space  # the last reading too (clipped into the bounds)


def _rollout(env, seed, n=200):
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [np.concatenate([obs["gyro"], obs["quat"], obs["accel"]])]
    rewards = []
    for _ in range(n):
        obs, r, term, trunc, _ = env.step(0.05 * env.action_space.sample())
        out.append(np.concatenate([obs["gyro"], obs["quat"], obs["accel"]]))
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


def test_same_seed_same_rollout():
    kw = {"time_limit": 0.3, "inertia_scale_range": (0.8, 1.2)}
    a, ra = _rollout(AttitudeEnv("paper", **kw), 11)
    b, rb = _rollout(AttitudeEnv("paper", **kw), 11)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ra, rb)
    c, _ = _rollout(AttitudeEnv("paper", **kw), 12)
    assert not np.allclose(a[0], c[0])  # another seed: another initial attitude
    # one env re-seeded: the same episode again
    env = AttitudeEnv("paper", **kw)
    d1, _ = _rollout(env, 5)
    _rollout(env, 6)
    d2, _ = _rollout(env, 5)
    np.testing.assert_array_equal(d1, d2)


def test_same_task_as_the_dm_env():
    """reset(seed=s) and normalised actions give the dm_env episode of load(seed=s) exactly."""
    genv = AttitudeEnv("paper", time_limit=0.1)
    denv = load("paper", seed=4, time_limit=0.1)
    obs, _ = genv.reset(seed=4)
    ts = denv.reset()
    rng = np.random.default_rng(0)
    for key in ("gyro", "quat", "accel"):
        np.testing.assert_array_equal(obs[key], ts.observation[key])
    while not ts.last():
        a = rng.uniform(-0.02, 0.02, 3).astype(np.float32)
        obs, reward, _, truncated, _ = genv.step(a)
        ts = denv.step(a.astype(np.float64) * 50.0)
        for key in ("gyro", "quat", "accel"):
            np.testing.assert_array_equal(obs[key], ts.observation[key])
        assert reward == ts.reward
    assert truncated and ts.discount == 1.0


@pytest.mark.skipif(not GL, reason="no offscreen GL context")
def test_render_shows_the_vehicle_with_overlays():
    env = AttitudeEnv("paper", time_limit=0.05, render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8 and img.std() > 10
    env.close()
    env.close()  # twice is fine
    assert AttitudeEnv("paper", time_limit=0.05).render() is None


def test_missing_gymnasium_gives_a_clear_message(monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium", None)  # "import gymnasium" fails
    monkeypatch.delitem(sys.modules, "quad_ctrl.gym_env")
    with pytest.raises(ImportError, match=r'pip install "quad_ctrl\[rl\]"'):
        importlib.import_module("quad_ctrl.gym_env")
    monkeypatch.undo()
    assert importlib.import_module("quad_ctrl.gym_env").ENV_ID == ENV_ID


@pytest.mark.parametrize(
    ("action", "fragment"),
    [
        (0.1, r"must have shape \(3,\), got shape \(\)"),  # a scalar is not broadcast
        (np.zeros((1, 3), dtype=np.float32), r"must have shape \(3,\), got shape \(1, 3\)"),
        ([np.nan, 0.0, 0.0], r"must be finite"),
        ([0.0, 0.0, -np.inf], r"must be finite"),
    ],
)
def test_an_action_of_another_shape_or_non_finite_is_refused_and_the_env_goes_on(action, fragment):
    env = AttitudeEnv("paper", time_limit=0.005)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"AttitudeEnv: action " + fragment):
        env.step(action)
    assert env.dm_env.physics.data.time == 0.0  # nothing was stepped
    steps, truncated = 0, False
    while not truncated:
        _, _, terminated, truncated, _ = env.step(np.zeros(3, dtype=np.float32))
        steps += 1
        assert not terminated
    assert steps == 5  # the 5 control periods of the time limit, none lost


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"time_limit": float("nan")}, r"time_limit: must be a number >= 0\.001 s"),
        ({"time_limit": 0}, r"time_limit: .* got 0$"),
        ({"time_limit": -1}, r"time_limit: .* got -1$"),
        ({"width": 0}, r"width: must be an int 1-4096 \[px\], got 0"),
        ({"height": 2.5}, r"height: must be an int 1-4096 \[px\], got 2\.5"),
        ({"max_initial_rate": float("inf")}, r"max_initial_rate: must be a number >= 0 rad/s"),
    ],
)
def test_construction_arguments_are_checked_naming_the_argument_and_value(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment):
        AttitudeEnv("paper", **kwargs)


def test_a_closed_environment_refuses_further_use():
    env = AttitudeEnv("paper", time_limit=0.01)
    env.reset(seed=0)
    env.step(np.zeros(3, dtype=np.float32))
    env.close()
    env.close()  # twice is fine
    for call in (env.reset, lambda: env.step(np.zeros(3, dtype=np.float32)), env.render):
        with pytest.raises(RuntimeError, match="the environment is closed"):
            call()
    with pytest.raises(RuntimeError, match="the environment is closed"):
        env.dm_env.reset()  # the dm_env inside is closed too
