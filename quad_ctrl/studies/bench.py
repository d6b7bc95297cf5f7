"""Speed of the one closed loop against bare MuJoCo stepping, measured side by side in one process.

Every ratio is closed-loop steps per second over bare steps per second of the same model, the
median over the repeats, each repeat timing the two interleaved:

* ``ratio``: the built-in law (``composite``), single run, against a Python loop of
  ``mujoco.mj_step`` on a plain MjData of the same model from the run's initial state, holding
  its initial controls (the paper's 1 kHz control);
* ``python_ratio`` / ``kernel_plugin_ratio``: the example plugin's numpy form / its compiled
  form, single run, same stand and rate;
* ``batch_ratio``, ``plugin_batch_ratio``, ``rotor_batch_ratio`` (and ``rotor_batch_ratio_pid``):
  256 runs of the paper set-up (composite), of the example numpy plugin, and of
  ``scenarios/gust.toml``'s set-up (rotors, lag, delay, noise, estimator; composite, then pid)
  against bare stepping (a compiled loop of ``mjb_step``, as the loop's driver calls it) of an
  mjBatch of the same model, size and threads, every simulation from the run's initial state.

Every bare baseline steps without MuJoCo's timer callback, as the loop does
(:mod:`quad_ctrl.sim.untimed`): ``bare_untimed_steps_per_s`` is the single-run baseline of
``ratio``, ``bare_steps_per_s`` the same stepping with the callback as ``import mujoco``
installs it (the ceiling before 0.4.0).

``setup_s_per_run`` (``setup_cpu_s_per_run``: the process's CPU time) is the set-up of the
shipped ``paper_mc`` and ``gust_mc`` sweeps per run at 256 runs (and 4,096 with ``--setup``):
draw, validate, resolve, up to the loop's first step (:mod:`quad_ctrl.studies.setup_speed`).

Beside them, the start-up figures (``startup_s``, ``import_s``, ``startup_ratio``,
``startup_cold_s``, ``startup_cold_ratio``: :mod:`quad_ctrl.studies.startup`).
"""

from __future__ import annotations

import contextlib
import copy
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import mujoco

from quad_ctrl import signals
from quad_ctrl.errors import ConfigError
from quad_ctrl.paths import scenarios_dir
from quad_ctrl.scenario import Scenario, load_scenario, scenario_from_data
from quad_ctrl.sim import loop as L
from quad_ctrl.sim import shards
from quad_ctrl.sim.untimed import untimed
from quad_ctrl.studies.bench_media import _render, _rrd_overhead
from quad_ctrl.studies.startup import startup_figures

__all__ = ["bench"]

EXAMPLE = "example_qpd"
#: runs of a warm-up batch: shards of two or more vehicles, typed as the timed batch's are
_WARM = 2 * shards.usable_cores()
#: the example plugin with gains equivalent to the paper's hinf law near hover (kp = 4 b, kd = a)
EXAMPLE_GAINS = {"kp": 8.0, "kd": 2.1708}


def _with(sc: Scenario, **top: Any) -> Scenario:
    raw = copy.deepcopy(sc.raw)
    for key, value in top.items():
        raw[key] = value
    return scenario_from_data(raw, sc.source)


def _example_plugin() -> str | None:
    """Register the example plugin from the source tree if it is not installed; None if absent."""
    from quad_ctrl.controllers import CONTROLLERS

    if EXAMPLE in CONTROLLERS:
        return None
    src = Path(__file__).resolve().parents[2] / "examples" / "quad_ctrl_example_plugin"
    if not src.is_dir():
        return "the example plugin is not installed (pip install examples/quad_ctrl_example_plugin)"
    sys.path.insert(0, str(src))
    try:
        import quad_ctrl_example_plugin as plug
    finally:
        sys.path.remove(str(src))
    CONTROLLERS.add(EXAMPLE, plug.QuaternionPD, origin=f"bench: {src}")
    return None


def _group(runs: list[tuple[Scenario, str]], force_python: bool = False) -> L._Group:
    members = [L.member(sc, lab, force_python) for sc, lab in runs]
    return L._Group(members, False, 0, None)


def _time_group(runs: list[tuple[Scenario, str]], force_python: bool = False) -> float:
    """Vehicle-steps per second of one group's loop (set-up excluded)."""
    g = _group(runs, force_python)
    t0 = time.perf_counter()
    out = g.run()
    wall = time.perf_counter() - t0
    bad = [o.message for o in out if o.termination != "completed"]
    if bad:
        raise RuntimeError(f"benchmark run did not complete: {bad[0]}")
    return sum(int(s) for s in g.n_steps) / wall


def _bare_single(sc: Scenario, label: str, *, timed: bool = False) -> float:
    """Steps/s of ``mj_step`` on the loop's MjData, from the run's initial state and controls.

    Without MuJoCo's timer callback, as the loop steps (:mod:`quad_ctrl.sim.untimed`), unless
    ``timed`` (the callback as ``import mujoco`` installs it).
    """
    g = _group([(sc, label)])
    m, d = g.model, g.data  # configured: the initial attitude, rates and controls of the run
    n = sc.n_steps
    step = mujoco.mj_step
    with contextlib.nullcontext() if timed else untimed():
        t0 = time.perf_counter()
        for _ in range(n):
            step(m, d)
        return n / (time.perf_counter() - t0)


def _bare_batch(sc: Scenario, label: str, n_runs: int, *, python_law: bool = False) -> float:
    """Steps/s of bare batched stepping in the loop's configuration, from the run's initial state.

    The loop's shards (:mod:`quad_ctrl.sim.shards`: the same mjBatch sizes and threads) and
    the same compiled ``mjb_step`` call per step as its driver, without the per-vehicle work;
    every simulation starts from the run's initial attitude and rates and holds its initial
    controls.
    """
    g = _group([(sc, label)])
    with untimed():  # as the loop steps (quad_ctrl.sim.untimed)
        return shards.bare_rate(g, n_runs, sc.n_steps, python_law=python_law)


def _ratio(closed: Any, bare: Any, repeats: int) -> tuple[float, float, float]:
    """Median closed/bare over interleaved repeats: (ratio, closed steps/s, bare steps/s).

    The median repeat (the lower of the two middle ones for an even count) gives all three, so
    that the printed steps/s divide to the printed ratio.
    """
    rs, cs, bs = [], [], []
    for _ in range(repeats):
        signals.raise_if_requested()  # per repeat
        b = bare()
        c = closed()
        rs.append(c / b)
        cs.append(c)
        bs.append(b)
    k = sorted(range(len(rs)), key=rs.__getitem__)[(len(rs) - 1) // 2]
    return rs[k], cs[k], bs[k]


def bench(
    scenario_path: str,
    *,
    repeats: int = 5,
    duration: float = 5.0,
    controller: str = "composite",
    extras: bool = True,
    batch_runs: int = 256,
    batch_duration: float = 1.0,
    overrides: tuple[str, ...] | list[str] = (),
    setup_large: bool = False,
) -> dict[str, Any]:
    """Return the speed figures (see the module docstring) as a JSON-ready dict.

    Args:
        scenario_path: the single-run scenario (the paper's).
        repeats: interleaved repetitions per ratio (the median is reported).
        duration: simulated time of each single run [s].
        controller: the scenario's label of ``ratio`` and the batch figures (plugins too).
        extras: also the plugin, batch, recording and render figures.
        batch_runs: runs per batch.
        batch_duration: simulated time of each batched run [s].
        overrides: ``--set KEY=VALUE`` texts applied to the scenario before validation.
        setup_large: also ``setup_s_per_run`` at 4,096 runs (``--setup``).
    """
    from quad_ctrl.progress import progress

    sc = _with(load_scenario(scenario_path, overrides=overrides), duration=duration)
    labels = [c.label for c in sc.controllers]
    if controller not in labels:
        raise ConfigError(
            f"bench: --controller {controller!r} is not a controller of {sc.source}; its "
            f"controllers: {', '.join(labels)}"
        )
    with progress(7 if extras else 1, "bench", unit="part") as bar:
        L.run_loop([(sc, controller)])  # compile and warm caches
        ratio, closed, bare = _ratio(
            lambda: _time_group([(sc, controller)]), lambda: _bare_single(sc, controller), repeats
        )
        timed = statistics.median(_bare_single(sc, controller, timed=True) for _ in range(repeats))
        bar.update(1)
        out: dict[str, Any] = {
            "bare_steps_per_s": round(timed, 1),
            "bare_untimed_steps_per_s": round(bare, 1),
            "closed_loop_steps_per_s": round(closed, 1),
            "ratio": round(ratio, 4),
            "scenario": str(scenario_path),
            "controller": controller,
            **({"overrides": list(overrides)} if overrides else {}),
            "integrator": sc.file.physics.integrator,
            "timestep": sc.file.physics.timestep,
            "control_period": sc.file.control.period,
            "steps": sc.n_steps,
            "repeats": repeats,
        }
        if not extras:
            return out
        for part in (
            lambda: _plugin_figures(sc, repeats, batch_runs, batch_duration),
            lambda: _batch_figures(sc, controller, repeats, batch_runs, batch_duration),
            lambda: _rrd_overhead(scenario_path, repeats=max(2, repeats // 2)),
            lambda: _render(scenario_path),
            lambda: startup_figures(max(3, repeats // 2)),
            lambda: _setup_figures(setup_large),
        ):
            out.update(part())
            bar.update(1)
        out.update(_mekf_figures(repeats))
        out.update(_env_figures(scenario_path, repeats))
    return out


def _plugin_scenario(sc: Scenario) -> Scenario:
    return _with(sc, controllers={"qpd": {"controller": EXAMPLE, **EXAMPLE_GAINS}})


def _plugin_figures(sc: Scenario, repeats: int, n_runs: int, dur: float) -> dict[str, Any]:
    reason = _example_plugin()
    keys = ("python_ratio", "kernel_plugin_ratio", "plugin_batch_ratio")
    if reason is not None:
        return {**{k: None for k in keys}, **{f"{k}_reason": reason for k in keys}}
    ps = _plugin_scenario(sc)
    t0 = time.perf_counter()
    L.run_loop([(ps, "qpd")])  # the plugin's kernel compiles here
    compile_s = time.perf_counter() - t0
    py, py_c, _ = _ratio(
        lambda: _time_group([(ps, "qpd")], True), lambda: _bare_single(ps, "qpd"), repeats
    )
    kern, kern_c, _ = _ratio(
        lambda: _time_group([(ps, "qpd")]), lambda: _bare_single(ps, "qpd"), repeats
    )
    pb = _with(ps, duration=dur)
    runs = [(pb, "qpd")] * n_runs
    L.run_loop(runs[:_WARM], force_python=True)  # the batch driver compiles here
    pbr, pb_c, _ = _ratio(
        lambda: _time_group(runs, True),
        lambda: _bare_batch(pb, "qpd", n_runs, python_law=True),
        repeats,
    )
    return {
        "python_ratio": round(py, 4),
        "python_steps_per_s": round(py_c, 1),
        "kernel_plugin_ratio": round(kern, 4),
        "kernel_plugin_steps_per_s": round(kern_c, 1),
        "kernel_plugin_first_run_s": round(compile_s, 2),
        "plugin_batch_ratio": round(pbr, 4),
        "plugin_batch_steps_per_s": round(pb_c, 1),
    }


def _batch_figures(
    sc: Scenario, controller: str, repeats: int, n_runs: int, dur: float
) -> dict[str, Any]:
    pb = _with(sc, duration=dur)
    runs = [(pb, controller)] * n_runs
    L.run_loop(runs[:_WARM])  # the batch driver compiles here
    br, b_c, b_b = _ratio(
        lambda: _time_group(runs), lambda: _bare_batch(pb, controller, n_runs), repeats
    )
    out: dict[str, Any] = {
        "batch_runs": n_runs,
        "batch_shards": shards.shard_count(n_runs, 0),
        "batch_threads": shards.usable_cores(),
        "batch_duration": dur,
        "batch_steps_per_s": round(b_c, 1),
        "bare_batch_steps_per_s": round(b_b, 1),
        "batch_ratio": round(br, 4),
    }
    gust = load_scenario(scenarios_dir() / "gust.toml")
    g = _with(gust, duration=dur, control={"period": gust.file.physics.timestep})
    for lab, key in (("composite", "rotor_batch_ratio"), ("pid", "rotor_batch_ratio_pid")):
        if lab not in [c.label for c in g.controllers]:
            out[key], out[f"{key}_reason"] = None, f"gust.toml has no controller {lab!r}"
            continue
        gr = [(g, lab)] * n_runs
        L.run_loop(gr[:_WARM])
        r, c, b = _ratio(lambda gr=gr: _time_group(gr), lambda lab=lab: _bare_batch(g, lab, n_runs),
                         repeats)  # fmt: skip
        out[key] = round(r, 4)
        out[f"{key.replace('_ratio', '')}_steps_per_s"] = round(c, 1)
        out[f"bare_{key.replace('_ratio', '')}_steps_per_s"] = round(b, 1)
    return out


def _mekf_figures(repeats: int) -> dict[str, Any]:
    """``mekf_ratio``: ``sensor_noise`` (composite, single run), estimator ``mekf`` / ``none``.

    Closed-loop steps/s with the MEKF over steps/s without an estimator, interleaved, median.
    """
    base = load_scenario(scenarios_dir() / "sensor_noise.toml")
    sc = {e: scenario_from_data({**base.raw, "sensors": {**base.raw["sensors"], "estimator": e}},
                                base.source) for e in ("mekf", "none")}  # fmt: skip
    L.run_loop([(sc["mekf"], "composite")])  # compile and warm
    r, c, b = _ratio(lambda: _time_group([(sc["mekf"], "composite")]),
                     lambda: _time_group([(sc["none"], "composite")]), repeats)  # fmt: skip
    return {"mekf_ratio": round(r, 4), "mekf_steps_per_s": round(c, 1),
            "mekf_baseline_steps_per_s": round(b, 1)}  # fmt: skip


def _setup_figures(large: bool) -> dict[str, Any]:
    """``setup_s_per_run`` (:func:`quad_ctrl.studies.setup_speed.setup_figures`)."""
    from quad_ctrl.studies.setup_speed import setup_figures

    return setup_figures(large)


def _env_figures(scenario_path: str, repeats: int) -> dict[str, Any]:
    """``env_steps_per_s`` and ``vector_env_steps_per_s`` (:mod:`quad_ctrl.studies.env_speed`)."""
    from quad_ctrl.studies.env_speed import env_figures

    return env_figures(scenario_path, repeats=max(3, repeats // 2))
