"""Episode ends and task bounds of the three RL environments (dm_control, Gymnasium, vector).

* the time limit's step on which the envelope is also left is both terminated and truncated
  (Gymnasium's ``TimeLimit`` rule), with dm_env discount 0 (the state is terminal);
* ``max_initial_rate`` above ``limits.omega_max / sqrt(3)`` is refused (a draw could start
  outside the envelope); ``inertia_scale_range`` is held to the plant-inertia caps.
"""

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from quad_ctrl.env import load
from quad_ctrl.gym_env import AttitudeEnv
from quad_ctrl.scenario import load_scenario
from quad_ctrl.vector_env import AttitudeVecEnv

PERIOD = 0.001  # paper's control period [s]
OMEGA_MAX = 100.0  # paper's limits.omega_max [rad/s]


def _full_torque_end(time_limit):
    """(steps, terminated, truncated, true |omega| [rad/s]) of full torque from seed 3."""
    env = AttitudeEnv("paper", time_limit=time_limit)
    env.reset(seed=3)
    for n in range(1, 200):
        _, _, te, tr, _ = env.step(np.ones(3, dtype=np.float32))
        if te or tr:
            ph = env.dm_env.physics
            q = ph.quad()
            w = ph.data.qvel[q.qvel_rot_adr : q.qvel_rot_adr + 3]
            return n, te, tr, float(np.linalg.norm(w))
    raise AssertionError("no end in 200 steps")


def test_the_envelope_left_on_the_time_limits_step_is_terminated_and_truncated():
    k, te, tr, w = _full_torque_end(float("inf"))
    assert (te, tr) == (True, False) and w > OMEGA_MAX  # the envelope ends it at step k
    # the same episode with the time limit on step k: both flags, each on its own
    assert _full_torque_end(k * PERIOD)[:3] == (k, True, True)
    # one step shorter: truncated in the envelope
    n, te, tr, w = _full_torque_end((k - 1) * PERIOD)
    assert (n, te, tr) == (k - 1, False, True) and w <= OMEGA_MAX
    # dm_env: discount 0 on that step (dm_control alone would give 1)
    env = load("paper", seed=3, time_limit=k * PERIOD)
    env.reset()
    for _ in range(k):
        ts = env.step(np.full(3, 50.0))
    assert ts.last() and ts.discount == 0.0
    env = load("paper", seed=3, time_limit=(k - 1) * PERIOD)
    env.reset()
    for _ in range(k - 1):
        ts = env.step(np.full(3, 50.0))
    assert ts.last() and ts.discount == 1.0
    # the vector environment (vehicle k seeded 3 + k: vehicle 0 is the episode above)
    venv = AttitudeVecEnv(2, "paper", time_limit=k * PERIOD)
    venv.reset(seed=[3, 3])
    for _ in range(k - 1):
        _, _, te_v, tr_v, _ = venv.step(np.ones((2, 3), dtype=np.float32))
        assert not te_v.any() and not tr_v.any()
    _, _, te_v, tr_v, _ = venv.step(np.ones((2, 3), dtype=np.float32))
    venv.close()
    assert te_v.tolist() == [True, True] and tr_v.tolist() == [True, True]


def test_an_initial_rate_that_could_leave_the_envelope_is_refused():
    bound = OMEGA_MAX / np.sqrt(3.0)  # |omega0| <= sqrt(3) x rate <= omega_max
    assert load_scenario("paper").file.limits.omega_max == OMEGA_MAX
    for make in (
        lambda r: load("paper", max_initial_rate=r),
        lambda r: AttitudeEnv("paper", max_initial_rate=r),
        lambda r: AttitudeVecEnv(2, "paper", max_initial_rate=r),
    ):
        env = make(bound)  # the bound itself: every draw inside the envelope
        env.close()
        with pytest.raises(ValueError, match=r"max_initial_rate: 57\.8 rad/s is over .*57\.735"):
            make(57.8)
    # at the bound, a draw's rate never leaves the envelope: the reset reading is real
    env = AttitudeEnv("paper", max_initial_rate=bound)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        ph = env.dm_env.physics
        q = ph.quad()
        w = ph.data.qvel[q.qvel_rot_adr : q.qvel_rot_adr + 3]
        assert np.linalg.norm(w) <= OMEGA_MAX and ph.session.running
        assert np.linalg.norm(obs["gyro"]) > 0.0  # a reading, not the unfilled buffer
    env.close()


@pytest.mark.parametrize(
    ("rng", "fragment"),
    [((1e-14, 1e-14), r"from 5\.88\d*e-17 "), ((1.0, 1e13), r"to 1\.176\d*e\+11 kg m\^2")],
)
def test_an_inertia_range_outside_the_plant_caps_is_refused(rng, fragment):
    # paper's plant: 0.00588, 0.00588, 0.01176 kg m^2; caps [1e-15, 1e10] kg m^2
    for make in (
        lambda: load("paper", inertia_scale_range=rng),
        lambda: AttitudeEnv("paper", inertia_scale_range=rng),
        lambda: AttitudeVecEnv(2, "paper", inertia_scale_range=rng),
    ):
        with pytest.raises(ValueError, match=r"inertia_scale_range: .*" + fragment) as err:
            make()
        assert r"caps [1e-15, 1e+10] kg m^2" in str(err.value)
    # the end of the range at the cap is accepted (1.8e-13 x 0.00588 = 1.06e-15)
    env = AttitudeEnv("paper", inertia_scale_range=(1.8e-13, 1.0))
    env.close()
