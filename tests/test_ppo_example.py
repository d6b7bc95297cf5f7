"""The PPO example (examples/rl): its install recipe, its evaluation, its SB3 adapter, a smoke run.

The evaluation and the install checks need no torch; the adapter and the run need
stable-baselines3 (the ``rl-train`` extra over torch's CPU build, examples/rl/README.md) and
skip without it, saying how to install it.
"""

import importlib.util
import json
import math
import sys
import tomllib

import numpy as np
import pytest
from conftest import ROOT, run_cli
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

EXAMPLE = ROOT / "examples" / "rl"
INSTALL = (
    "needs stable-baselines3: pip install torch==2.13.0 --index-url "
    "https://download.pytorch.org/whl/cpu && pip install -c examples/rl/requirements.txt -e "
    '".[rl-train]" (examples/rl/README.md)'
)
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def load_module(name: str):
    """examples/rl/<name>.py as a module (the example folder is no package)."""
    spec = importlib.util.spec_from_file_location(f"rl_example_{name}", EXAMPLE / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(EXAMPLE))
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(EXAMPLE))
    return module


def pins(path) -> dict[str, Version]:
    out = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, version = line.partition("==")
            assert version, f"{path.name}: {line!r} is not an exact pin"
            out[canonicalize_name(name)] = Version(version)
    return out


# -- the install recipe ----------------------------------------------------------------------------
def test_rl_train_extra_holds_sb3_not_torch_and_stays_out_of_the_test_install():
    extras = PYPROJECT["project"]["optional-dependencies"]
    reqs = [Requirement(r) for r in extras["rl-train"]]
    names = {canonicalize_name(r.name) for r in reqs}
    assert names == {"quad-ctrl", "stable-baselines3"}
    assert next(r for r in reqs if r.name == "quad_ctrl").extras == {"rl"}
    # torch comes from its CPU index, installed first (PyPI's Linux torch pulls CUDA and triton)
    every = {canonicalize_name(Requirement(r).name) for v in extras.values() for r in v}
    assert "torch" not in every
    test_self = next(Requirement(r) for r in extras["test"] if r.startswith("quad_ctrl"))
    assert "rl-train" not in test_self.extras
    lock = pins(ROOT / "requirements.lock")
    assert {"torch", "stable-baselines3"}.isdisjoint(lock)


def test_example_constraints_pin_the_sb3_floor_and_agree_with_the_lock():
    rl = pins(EXAMPLE / "requirements.txt")
    lock = pins(ROOT / "requirements.lock")
    extras = PYPROJECT["project"]["optional-dependencies"]
    sb3 = next(Requirement(r) for r in extras["rl-train"] if "baselines" in r)
    specs = {s.operator: Version(s.version) for s in sb3.specifier}
    assert specs == {">=": rl["stable-baselines3"], "<": Version(f"{specs['>='].major + 1}")}
    assert rl["torch"] == Version("2.13.0")  # met by the CPU build 2.13.0+cpu
    # the same versions as CI's lock, except setuptools: torch needs >= 77, the lock has 65.5
    differ = {n for n in set(rl) & set(lock) if rl[n] != lock[n]}
    assert differ == {"setuptools"} and rl["setuptools"] >= Version("77.0.3")
    # everything the base install and the rl extra need is pinned there too
    needed = [Requirement(r) for r in PYPROJECT["project"]["dependencies"] + extras["rl"]]
    for req in needed:
        assert rl[canonicalize_name(req.name)] in req.specifier, req


# -- the evaluation ---------------------------------------------------------------------------------
@pytest.mark.slow
def test_evaluation_equals_an_independent_loop_over_the_single_environment():
    """evaluate(hinf) on 2 vehicles equals the hand-written law through Attitude-v0, step by step."""
    gym_env = pytest.importorskip("quad_ctrl.gym_env")
    ev = load_module("evaluation")
    limit_s, n = 0.05, 2
    env = ev.make_env(n, "paper", time_limit=limit_s, max_angle=0.5, max_rate=1.0)
    got = ev.evaluate(env, ev.hinf_policy(env))
    env.close()
    a, b, tau_max, period = 2.1708, 2.0, 50.0, 0.001  # paper.toml's hinf gains, torque limit
    for k in range(n):
        single = gym_env.AttitudeEnv("paper", time_limit=limit_s, max_initial_angle=0.5,
                                     max_initial_rate=1.0)  # fmt: skip
        obs, info = single.reset(seed=ev.EVAL_SEED + k)
        ret = iae = energy = peak = 0.0
        done = False
        while not done:
            iae += period * info["attitude_error"]
            w, v = obs["quat"][0], obs["quat"][1:]
            torque = b * (-4.0 * w * v) - a * obs["gyro"]  # u = b vee(Re^T - Re) - a omega
            action = np.clip(torque / tau_max, -1, 1).astype(np.float32)
            obs, reward, terminated, truncated, info = single.step(action)
            u = info["action_physical"]
            ret, energy, peak = ret + reward, energy + period * u @ u, max(peak, math.sqrt(u @ u))
            done = terminated or truncated
        single.close()
        assert not terminated and info["time"] == pytest.approx(limit_s, abs=1e-12)
        assert got["return"][k] == pytest.approx(ret, rel=1e-9)
        assert got["iae_rad_s"][k] == pytest.approx(iae, rel=1e-6)
        assert got["energy_n2m2s"][k] == pytest.approx(energy, rel=1e-6)
        assert got["peak_torque_n_m"][k] == pytest.approx(peak, rel=1e-6)
    assert got["mean_return"] == pytest.approx(np.mean(got["return"]), rel=1e-12)
    assert got["terminated"] == 0
    # the initial error is at most the tilt bound, so IAE over 50 ms is at most about 0.5 * 0.05
    assert all(0 < v < 0.5 * limit_s + 0.01 for v in got["iae_rad_s"])


# -- the SB3 adapter and the script --------------------------------------------------------------
def test_sb3_adapter_autoresets_as_sb3_expects_and_replays_the_single_environment():
    pytest.importorskip("stable_baselines3", reason=INSTALL)
    gym_env = pytest.importorskip("quad_ctrl.gym_env")
    sb3 = load_module("sb3_ppo")
    ev = load_module("evaluation")
    n, steps = 2, 3
    venv = sb3.SB3AttitudeVecEnv(ev.make_env(n, "paper", time_limit=steps * 0.001))
    assert venv.observation_space.shape == (10,) and venv.action_space.shape == (3,)
    assert venv.seed(7) == [7, 8]
    obs0 = venv.reset()
    action = np.full((n, 3), 0.01, dtype=np.float32)
    for i in range(steps):
        obs, reward, done, infos = venv.step(action)
        assert done.tolist() == [i == steps - 1] * n
    venv.close()
    for k in range(n):  # vehicle k is Attitude-v0 reset with 7 + k, then its next episode
        single = gym_env.AttitudeEnv("paper", time_limit=steps * 0.001)
        first, _ = single.reset(seed=7 + k)
        assert np.array_equal(obs0[k], ev.flatten({n_: v[None] for n_, v in first.items()})[0])
        for _ in range(steps):
            last, r, terminated, truncated, _ = single.step(action[k])
        assert truncated and not terminated and reward[k] == pytest.approx(r, abs=1e-15)
        flat_last = ev.flatten({n_: v[None] for n_, v in last.items()})[0]
        assert np.array_equal(infos[k]["terminal_observation"], flat_last)
        assert infos[k]["TimeLimit.truncated"] is True  # SB3 bootstraps the value
        nxt, _ = single.reset()
        assert np.array_equal(obs[k], ev.flatten({n_: v[None] for n_, v in nxt.items()})[0])
        single.close()


@pytest.fixture
def no_sb3(monkeypatch):
    """stable-baselines3 and torch absent for one test (an import of either fails), installed
    or not; train_ppo.py loaded under that absence."""
    for name in ("torch", "stable_baselines3"):
        monkeypatch.setitem(sys.modules, name, None)  # None: "import NAME" raises ImportError
    monkeypatch.delitem(sys.modules, "sb3_ppo", raising=False)  # imported afresh, failing
    return load_module("train_ppo")


# the sizes stable-baselines3's PPO.__init__ asserts on (batch_size > 1, n_steps * n_envs > 1)
# or warns about (n_steps * n_envs not a multiple of batch_size); the defaults: 128 x 32 / 512
@pytest.mark.parametrize(
    ("flags", "fragment"),
    [
        (["--batch-size", "1"], "argument --batch-size: must be at least 2"),
        (["--n-envs", "1", "--n-steps", "1"], "--n-steps x --n-envs (the rollout) must be at least 2"),
        (["--n-envs", "1", "--n-steps", "1", "--batch-size", "2"], "got 1 x 1"),
        (["--n-envs", "4", "--n-steps", "8"], "must be at most the rollout --n-steps x --n-envs = 8 x 4 = 32"),
        (["--batch-size", "500"], "must divide the rollout --n-steps x --n-envs = 128 x 32 = 4096"),
        (["--batch-size", "500"], "a truncated minibatch of 96), got 500"),
    ],
)  # fmt: skip
def test_ppo_sizes_sb3_refuses_exit_2_before_any_folder_without_sb3(no_sb3, flags, fragment,
                                                                     tmp_path, capsys):  # fmt: skip
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as info:
        no_sb3.main([*flags, "--out", str(out)])
    err = capsys.readouterr().err
    assert info.value.code == 2 and fragment in err and "Traceback" not in err
    assert not out.exists()


def test_ppo_sizes_sb3_accepts_pass_the_flag_checks(no_sb3, tmp_path):
    ok = no_sb3.parse(["--n-envs", "1", "--n-steps", "2", "--batch-size", "2", "--out",
                       str(tmp_path / "o")])  # fmt: skip
    assert (ok.n_envs * ok.n_steps, ok.batch_size) == (2, 2)  # the smallest PPO takes
    default = no_sb3.parse(["--out", str(tmp_path / "o")])
    assert (default.n_steps * default.n_envs) % default.batch_size == 0


def test_help_needs_no_sb3_and_a_run_without_it_exits_2_saying_what_to_install(
    no_sb3, tmp_path, capsys
):
    with pytest.raises(SystemExit) as info:
        no_sb3.parse(["--help"])
    assert info.value.code == 0 and "--batch-size" in capsys.readouterr().out
    out = tmp_path / "out"
    assert no_sb3.main(["--timesteps", "10", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("train_ppo.py: error: torch is not installed: install torch's CPU")
    assert 'pip install -c examples/rl/requirements.txt -e ".[rl-train]"' in err
    assert not out.exists()  # nothing made


@pytest.mark.parametrize("force", [False, True])
def test_an_out_that_is_a_file_is_refused_as_a_file(no_sb3, tmp_path, capsys, force):
    path = tmp_path / "results.txt"
    path.write_text("x")
    with pytest.raises(SystemExit) as info:
        no_sb3.parse(["--out", str(path)] + ["--force"] * force)
    err = capsys.readouterr().err
    assert info.value.code == 2 and f"argument --out: {path} is a file, not a folder" in err
    assert path.read_text() == "x"


def run_script(*args, cwd):
    return run_cli([sys.executable, str(EXAMPLE / "train_ppo.py"), *map(str, args)], cwd=cwd)


@pytest.mark.slow
def test_a_bad_flag_exits_2_naming_it_and_writes_nothing(tmp_path):
    pytest.importorskip("stable_baselines3", reason=INSTALL)
    out = tmp_path / "out"
    r = run_script("--timesteps", "0", "--out", out, cwd=tmp_path)
    assert r.returncode == 2 and "--timesteps" in r.stderr and "'0'" in r.stderr
    assert "Traceback" not in r.stderr and not out.exists()
    r = run_script("--scenario", "nope", "--timesteps", "10", "--out", out, cwd=tmp_path)
    assert r.returncode == 2 and "nope" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()
    r = run_script("--scenario", "rotors_stand", "--timesteps", "10", "--out", out, cwd=tmp_path)
    assert r.returncode == 2 and "actuation = 'rotors'" in r.stderr and "hinf" in r.stderr
    assert "Traceback" not in r.stderr and not out.exists()


@pytest.mark.slow
def test_train_ppo_smoke_1000_steps_writes_finite_results_for_each_seed(tmp_path):
    pytest.importorskip("stable_baselines3", reason=INSTALL)
    out, limit_s, n_eval = tmp_path / "ppo", 0.2, 4
    r = run_script("--seeds", 0, 1, "--timesteps", 1000, "--n-envs", 8, "--n-steps", 64,
                   "--batch-size", 64, "--eval-episodes", n_eval, "--time-limit", limit_s,
                   "--out", out, cwd=tmp_path)  # fmt: skip
    assert r.returncode == 0, r.stderr
    res = json.loads((out / "results.json").read_text())
    assert [s["seed"] for s in res["seeds"]] == [0, 1]
    steps = round(limit_s / 0.001)
    for name, ev in [("hinf", res["hinf"])] + [(f"ppo{s['seed']}", s["ppo"]) for s in res["seeds"]]:
        for key in ("mean_return", "mean_iae_rad_s", "mean_energy_n2m2s", "mean_peak_torque_n_m",
                    "eval_wall_s"):  # fmt: skip
            assert math.isfinite(ev[key]) and ev[key] >= 0, (name, key, ev[key])
        for key in ("return", "iae_rad_s", "energy_n2m2s", "peak_torque_n_m"):
            assert len(ev[key]) == n_eval and all(math.isfinite(v) for v in ev[key]), (name, key)
        assert 0 <= ev["terminated"] <= n_eval
        assert 0 <= ev["mean_return"] <= steps  # a reward in [0, 1] per control step
        assert ev["mean_iae_rad_s"] <= math.pi * limit_s  # e <= pi
        assert ev["mean_peak_torque_n_m"] <= 50.0 * math.sqrt(3) + 1e-9  # +-50 N m per axis
    for s in res["seeds"]:
        assert s["timesteps"] == 1000 and math.isfinite(s["train_wall_s"]) and s["train_wall_s"] > 0
        assert s["trained_timesteps"] == 1024  # whole rollouts of 8 x 64 env steps
        assert (out / f"ppo_seed{s['seed']}.zip").is_file()
    assert res["hinf"]["terminated"] == 0 and "hinf" in r.stdout and "seed 1: PPO" in r.stdout
