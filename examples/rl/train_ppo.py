"""Train stable-baselines3 PPO to recover from random tilts; compare it with the paper's hinf law.

The task (:mod:`evaluation` beside this file): quad_ctrl's attitude task on the vector
environment :class:`quad_ctrl.vector_env.AttitudeVecEnv`, by default the ``paper`` scenario
(ideal torque actuation, +-50 N m per axis, the exp(-t) disturbance, +40 % inertia), each episode
``--time-limit`` s from a random tilt (angle uniform in [0, ``--max-angle``] rad about a uniform
axis) and body rate (uniform in +-``--max-rate`` rad/s per axis).

For each training seed, PPO (``MlpPolicy``, observations normalised by ``VecNormalize``) trains
``--timesteps`` env steps on ``--n-envs`` vehicles; then the learned policy (deterministic: the
Gaussian's mean) flies the ``--eval-episodes`` fixed evaluation episodes that the paper's hinf
law flies too, through the same environment (:func:`evaluation.evaluate`). Printed, and written
to ``OUT/results.json``: training wall time [s] and env steps/s, and for PPO and hinf the mean
return, IAE [rad s], control energy [N^2 m^2 s], peak torque [N m] and terminated episodes.
``OUT/ppo_seed{S}.zip`` and ``OUT/vecnormalize_seed{S}.pkl`` hold each trained policy.

Usage (install: examples/rl/README.md)::

    python examples/rl/train_ppo.py --seeds 0 1 2 --timesteps 300000 --out runs/rl/ppo
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from evaluation import EVAL_SEED, evaluate, hinf_policy, make_env

from quad_ctrl.vector_env import AttitudeVecEnv


def task_env(args: argparse.Namespace, num_envs: int) -> AttitudeVecEnv:
    """:func:`evaluation.make_env` with the command line's task."""
    return make_env(
        num_envs,
        args.scenario,
        time_limit=args.time_limit,
        max_angle=args.max_angle,
        max_rate=args.max_rate,
        nthread=args.nthread,
    )


def _number(kind: type, low: float, text: str) -> Any:
    try:
        v = kind(text)
    except ValueError:
        v = None
    if v is None or not math.isfinite(v) or v < low:
        raise argparse.ArgumentTypeError(f"must be {kind.__name__} >= {low:g}, got {text!r}")
    return v


def parse(argv: list[str] | None) -> argparse.Namespace:
    """The command line, checked (exit 2 naming the flag and value)."""
    p = argparse.ArgumentParser(
        prog="train_ppo.py",
        description="Train stable-baselines3 PPO on quad_ctrl's vector environment to recover "
        "from random tilts; compare it with the paper's hinf law on the same evaluation seeds.",
    )
    count = lambda text: _number(int, 1, text)  # noqa: E731
    pos = lambda text: _number(float, 1e-12, text)  # noqa: E731
    add = p.add_argument
    add("--seeds", type=lambda t: _number(int, 0, t), nargs="+", default=[0, 1, 2],
        help="training seeds (default 0 1 2)")  # fmt: skip
    add("--timesteps", type=count, default=300_000, help="env steps per seed (default 300000)")
    add("--out", type=Path, default=Path("runs/rl/ppo"), help="output folder")
    add("--force", action="store_true", help="write into an existing, non-empty --out")
    add("--scenario", default="paper", help="scenario name or file (default paper)")
    add("--time-limit", type=pos, default=1.0, help="episode length [s] (default 1)")
    add("--max-angle", type=pos, default=0.5, help="initial tilt bound [rad] (default 0.5)")
    add("--max-rate", type=pos, default=1.0, help="initial rate bound [rad/s] (default 1)")
    add("--n-envs", type=count, default=32, help="training vehicles B (default 32)")
    add("--eval-episodes", type=count, default=32, help="evaluation episodes (default 32)")
    add("--nthread", type=lambda t: _number(int, 0, t), default=1,
        help="threads of the batch (0: all cores; default 1)")  # fmt: skip
    add("--n-steps", type=count, default=128, help="PPO rollout per vehicle (default 128)")
    add("--batch-size", type=count, default=512, help="PPO minibatch (default 512)")
    add("--n-epochs", type=count, default=10, help="PPO epochs per rollout (default 10)")
    add("--gamma", type=pos, default=0.99, help="discount per control step (default 0.99)")
    add("--learning-rate", type=pos, default=3e-4, help="Adam step size (default 3e-4)")
    add("--log-std-init", type=float, default=-2.0, help="initial log std of the action (-2)")
    add("--verbose", type=int, choices=(0, 1), default=0, help="SB3's training log (1: on)")
    args = p.parse_args(argv)
    if args.max_angle > math.pi:
        p.error(f"argument --max-angle: must be at most pi [rad], got {args.max_angle!r}")
    if args.gamma >= 1:
        p.error(f"argument --gamma: must be < 1, got {args.gamma!r}")
    if not math.isfinite(args.log_std_init):
        p.error(f"argument --log-std-init: must be finite, got {args.log_std_init!r}")
    if len(set(args.seeds)) != len(args.seeds):
        p.error(f"argument --seeds: a seed is repeated in {args.seeds}")
    _check_ppo_sizes(p, args)
    if args.out.exists() and not args.out.is_dir():
        p.error(f"argument --out: {args.out} is a file, not a folder")
    if args.out.exists() and not args.force and any(args.out.iterdir()):
        p.error(f"argument --out: {args.out} exists and is not empty (--force writes into it)")
    return args


def _check_ppo_sizes(p: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse the minibatch and rollout sizes stable-baselines3's PPO asserts on or warns about.

    ``PPO.__init__`` (stable-baselines3 2.x, advantages normalised, the default) asserts
    ``batch_size > 1`` and ``n_steps * n_envs > 1``, and warns when ``n_steps * n_envs`` is not
    a multiple of ``batch_size`` (each epoch then ends with a truncated minibatch).
    """
    rollout = args.n_steps * args.n_envs
    if args.batch_size < 2:
        p.error(
            "argument --batch-size: must be at least 2 (PPO normalises the advantages over "
            f"each minibatch), got {args.batch_size}"
        )
    if rollout < 2:
        p.error(
            "argument --n-steps: --n-steps x --n-envs (the rollout) must be at least 2 (PPO "
            f"normalises the advantages over it), got {args.n_steps} x {args.n_envs}"
        )
    if args.batch_size > rollout:
        p.error(
            f"argument --batch-size: must be at most the rollout --n-steps x --n-envs = "
            f"{args.n_steps} x {args.n_envs} = {rollout} env steps, got {args.batch_size}"
        )
    if rollout % args.batch_size:
        p.error(
            f"argument --batch-size: must divide the rollout --n-steps x --n-envs = "
            f"{args.n_steps} x {args.n_envs} = {rollout} env steps (else every epoch ends with "
            f"a truncated minibatch of {rollout % args.batch_size}), got {args.batch_size}"
        )


#: what to install when stable-baselines3 (or torch) is missing (examples/rl/README.md)
INSTALL = (
    "install torch's CPU build, then the rl-train extra (examples/rl/README.md):\n"
    "  pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu\n"
    '  pip install -c examples/rl/requirements.txt -e ".[rl-train]"\n'
)


def _load_sb3() -> Any:
    """The module :mod:`sb3_ppo` (stable-baselines3, torch); None after saying what is missing."""
    try:
        import sb3_ppo
    except ImportError as exc:  # depends on the installation
        sys.stderr.write(
            f"train_ppo.py: error: {exc.name or 'stable-baselines3'} is not installed: {INSTALL}"
        )
        return None
    return sb3_ppo


def report(name: str, r: dict[str, Any], n: int) -> str:
    """One line of a policy's evaluation means."""
    return (
        f"{name}: mean return {r['mean_return']:.1f}, mean IAE {r['mean_iae_rad_s']:.4f} rad s, "
        f"mean energy {r['mean_energy_n2m2s']:.3g} N^2 m^2 s, mean peak torque "
        f"{r['mean_peak_torque_n_m']:.3g} N m, terminated {r['terminated']}/{n}"
    )


def main(argv: list[str] | None = None) -> int:
    """Train, evaluate, print and write ``results.json``; 0, or 2 on a bad argument or
    without stable-baselines3 (nothing written)."""
    args = parse(argv)
    sb3 = _load_sb3()  # after the flags: --help and a bad flag need no torch
    if sb3 is None:
        return 2
    torch_threads = sb3.one_torch_thread()
    try:  # the scenario, the task's arguments and the law, checked before a folder is made
        eval_env = task_env(args, args.eval_episodes)
        hinf_act = hinf_policy(eval_env)
    except Exception as exc:  # ConfigError, ValueError: the message names the value
        sys.stderr.write(f"train_ppo.py: error: {exc}\n")
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    n = args.eval_episodes
    print(
        f"task: {args.scenario}, episodes of {args.time_limit:g} s from tilts <= "
        f"{args.max_angle:g} rad, rates <= {args.max_rate:g} rad/s; evaluation: {n} episodes, "
        f"vehicle k reset with seed {EVAL_SEED} + k; IAE = period x sum of e(t_k) [rad s]",
        flush=True,
    )
    hinf = evaluate(eval_env, hinf_act)
    print(report("hinf (the scenario's law)", hinf, n), flush=True)
    runs = []
    for seed in args.seeds:
        model, norm, wall = sb3.train(args, seed, task_env(args, args.n_envs))
        ppo = evaluate(eval_env, sb3.ppo_policy(model, norm))
        trained = int(model.num_timesteps)  # whole rollouts: at least args.timesteps
        runs.append(
            {"seed": seed, "timesteps": args.timesteps, "trained_timesteps": trained,
             "train_wall_s": wall, "train_steps_per_s": trained / wall, "ppo": ppo}
        )  # fmt: skip
        print(
            f"seed {seed}: PPO trained {trained} env steps ({args.timesteps} asked, whole "
            f"rollouts) in {wall:.1f} s wall ({trained / wall:.0f} steps/s); "
            + report("PPO", ppo, n),
            flush=True,
        )
    eval_env.close()
    result = {
        "task": {
            "scenario": str(args.scenario),
            "time_limit_s": args.time_limit,
            "max_initial_angle_rad": args.max_angle,
            "max_initial_rate_rad_s": args.max_rate,
            "eval_episodes": n,
            "eval_seeds": f"vehicle k reset with seed {EVAL_SEED} + k, k < {n}",
            "iae": "period x sum of the geodesic attitude error e(t_k), k = 0..N-1 [rad s]",
            "energy": "period x sum of |u_k|^2 of the applied torque [N^2 m^2 s]",
            "return": "sum of the task's reward (in [0, 1] per control step)",
            "ppo_policy": "deterministic (the Gaussian's mean), VecNormalize observation stats",
        },
        "ppo_hyperparameters": {
            "n_envs": args.n_envs,
            "n_steps": args.n_steps,
            "batch_size": args.batch_size,
            "n_epochs": args.n_epochs,
            "gamma": args.gamma,
            "learning_rate": args.learning_rate,
            "log_std_init": args.log_std_init,
            "torch_threads": torch_threads,
        },
        "hinf": hinf,
        "seeds": runs,
    }
    path = args.out / "results.json"
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    os.replace(tmp, path)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
