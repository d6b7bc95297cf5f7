"""Speed measurement: the runner's closed loop against plain ``mj_step`` on the same model.

Both are measured in one process on the paper scenario's model and integrator, interleaved,
best of several repetitions, with the composite controller updating at every physics step and
the health checks and recording on.
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
from pathlib import Path
from typing import Any

import mujoco

from quad_ctrl.runner import Simulation
from quad_ctrl.scenario import Scenario, load_scenario

__all__ = ["bench"]


def _one_step_control(sc: Scenario) -> Scenario:
    ctrl = sc.file.control.model_copy(update={"period": sc.file.physics.timestep})
    return dataclasses.replace(sc, file=sc.file.model_copy(update={"control": ctrl}))


def bench(
    scenario_path: str,
    *,
    repeats: int = 5,
    duration: float = 5.0,
    controller: str = "composite",
    extras: bool = True,
) -> dict[str, Any]:
    """Return ``bare_steps_per_s``, ``closed_loop_steps_per_s`` and ``ratio`` (and context).

    With ``extras``: ``rrd_overhead`` (extra run time with --rrd over the run without it),
    ``render_fps`` / ``bare_render_fps`` / ``render_ratio`` (tiles per second of the video path's
    render stage against a bare mujoco.Renderer loop, same scene and size) and ``encode_fps``.
    """
    sc = load_scenario(scenario_path)
    sc = _one_step_control(sc)
    sc = dataclasses.replace(sc, file=sc.file.model_copy(update={"duration": duration}))
    spec = sc.controller(controller)
    warm = Simulation(sc, spec)
    warm.run()  # compile and warm caches
    n = warm.n_steps
    bare_best, loop_best = 0.0, 0.0
    for _ in range(repeats):
        sim = Simulation(sc, spec)
        m, d = sim.model, sim.data
        t0 = time.perf_counter()
        for _ in range(n):
            mujoco.mj_step(m, d)
        bare_best = max(bare_best, n / (time.perf_counter() - t0))
        sim = Simulation(sc, spec)
        t0 = time.perf_counter()
        status = sim.step_loop()
        loop_best = max(loop_best, n / (time.perf_counter() - t0))
        if status != 1:
            raise RuntimeError(f"benchmark run did not complete (status {status})")
    out: dict[str, Any] = {
        "bare_steps_per_s": round(bare_best, 1),
        "closed_loop_steps_per_s": round(loop_best, 1),
        "ratio": round(loop_best / bare_best, 4),
        "scenario": str(scenario_path),
        "controller": controller,
        "integrator": sc.file.physics.integrator,
        "timestep": sc.file.physics.timestep,
        "steps": n,
        "repeats": repeats,
    }
    if extras:
        out.update(_rrd_overhead(scenario_path, repeats=max(2, repeats // 2)))
        out.update(_render(scenario_path))
        out.update(_batch(scenario_path))
    return out


def _batch(
    scenario_path: str, *, n_runs: int = 256, controller: str = "composite"
) -> dict[str, Any]:
    """Closed-loop vehicle-steps per second of ``n_runs`` full runs stepped together.

    Against the same model stepped the same way (``mujoco.batch``, all threads), no controller.
    """
    import numpy as np
    from mujoco import batch as mjbatch

    from quad_ctrl.batch import _run_group
    from quad_ctrl.model import build_model

    sc = _one_step_control(load_scenario(scenario_path))
    runs = [sc] * n_runs
    _run_group(runs[:2], controller, 0)  # compile
    steps = sc.n_steps * n_runs
    t0 = time.perf_counter()
    res = _run_group(runs, controller, 0)
    closed = steps / (time.perf_counter() - t0)
    if not all(r["termination"] == "completed" for r in res):
        raise RuntimeError("batch benchmark runs did not complete")
    sf = sc.file
    model = build_model(
        sf.vehicle.mount, timestep=sf.physics.timestep, integrator=sf.physics.integrator
    )
    b = mjbatch.Batch(model, nsim=n_runs, nthread=0)
    b.reset(keyframe=0)
    qvel = b.bind("qvel")
    qvel[:] = np.tile([-2.6, 1.0, 10.6], (n_runs, 1))
    b.step()
    n_bare = min(sc.n_steps, 3000)  # a rate: the uncontrolled batch's cost per step is constant
    t0 = time.perf_counter()
    for _ in range(n_bare):
        b.step()
    bare = n_bare * n_runs / (time.perf_counter() - t0)
    return {
        "batch_runs": n_runs,
        "batch_threads": b.nthread,
        "batch_steps_per_s": round(closed, 1),
        "bare_batch_steps_per_s": round(bare, 1),
        "batch_ratio": round(closed / bare, 4),
    }


def _rrd_overhead(scenario_path: str, *, repeats: int) -> dict[str, Any]:
    """Extra time of a run with --rrd as a fraction of the same run without it (imports done)."""
    from quad_ctrl.outputs import OutputDir, write_csvs, write_summary
    from quad_ctrl.recording import write_rrd
    from quad_ctrl.runner import run_scenario

    sc = load_scenario(scenario_path)
    base_best, rrd_best = float("inf"), float("inf")
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            for with_rrd in (False, True):
                out = OutputDir(Path(tmp) / ("b" if not with_rrd else "r"), force=True)
                t0 = time.perf_counter()
                results = run_scenario(sc)
                written = write_csvs(out, results)
                if with_rrd:
                    write_rrd(Path(tmp) / "x.rrd", sc, results)
                write_summary(out, sc, results, written)
                dt = time.perf_counter() - t0
                if with_rrd:
                    rrd_best = min(rrd_best, dt)
                else:
                    base_best = min(base_best, dt)
    return {
        "run_s": round(base_best, 4),
        "run_with_rrd_s": round(rrd_best, 4),
        "rrd_overhead": round((rrd_best - base_best) / base_best, 4),
    }


def _render(
    scenario_path: str, *, frames: int = 40, width: int = 640, height: int = 480
) -> dict[str, Any]:
    """The video path's render stage against a bare mujoco.Renderer loop; encoding on its own."""
    import mediapy
    import numpy as np

    from quad_ctrl.model import build_model
    from quad_ctrl.runner import run_scenario
    from quad_ctrl.video import VideoSpec, configure_scene, render_frames

    sc = load_scenario(scenario_path)
    results = run_scenario(sc)
    n_tiles = len(results)
    duration = sc.file.duration
    spec = VideoSpec(width=width, height=height, fps=frames / duration)
    # bare loop: same scene settings and size, a changing pose each frame
    model = build_model(sc.file.vehicle.mount)
    configure_scene(model)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    best_bare, best_ours = 0.0, 0.0
    for _ in range(2):
        with mujoco.Renderer(model, height=height, width=width) as r:
            r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
            img = np.empty((height, width, 3), dtype=np.uint8)
            quats = next(iter(results.values())).quat_wxyz
            t0 = time.perf_counter()
            for j in range(frames * n_tiles):
                data.qpos[0:4] = quats[(j * 37) % len(quats)]
                mujoco.mj_fwdPosition(model, data)
                r.update_scene(data, camera="track")
                r.render(out=img)
            best_bare = max(best_bare, frames * n_tiles / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        video = [f for f in render_frames(sc, results, spec, progress=False)]
        best_ours = max(best_ours, len(video) * n_tiles / (time.perf_counter() - t0))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        mediapy.write_video(Path(tmp) / "b.mp4", video, fps=30)
        encode = len(video) / (time.perf_counter() - t0)
    return {
        "render_fps": round(best_ours, 2),
        "bare_render_fps": round(best_bare, 2),
        "render_ratio": round(best_ours / best_bare, 4),
        "encode_fps": round(encode, 2),
        "render_size": [width, height],
        "render_tiles_per_frame": n_tiles,
    }
