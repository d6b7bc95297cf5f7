"""The recording and rendering figures of ``quad-ctrl bench`` (``rrd_*``, ``render_*``).

Split from :mod:`quad_ctrl.studies.bench` (one module per job): the cost of writing the
``.rrd`` recording beside a run, and of the video path's render stage against a bare
``mujoco.Renderer`` loop, with encoding on its own.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from quad_ctrl import signals
from quad_ctrl.headless_gl import use_headless_gl
from quad_ctrl.scenario import load_scenario

__all__ = ["_render", "_rrd_overhead"]


@contextlib.contextmanager
def _scratch() -> Iterator[str]:
    """A temporary directory, removed on leaving and also when a signal ends the process."""
    with tempfile.TemporaryDirectory(prefix="quad_ctrl-bench-") as tmp:
        with signals.cleanup(lambda: shutil.rmtree(tmp, ignore_errors=True)):
            yield tmp


def _rrd_overhead(scenario_path: str, *, repeats: int) -> dict[str, Any]:
    """Extra time of a run with --rrd as a fraction of the same run without it (imports done)."""
    from quad_ctrl.outputs import OutputDir
    from quad_ctrl.outputs.csvfile import write_csvs
    from quad_ctrl.outputs.recording import write_rrd
    from quad_ctrl.outputs.summary import write_summary
    from quad_ctrl.sim.runner import run_scenario

    sc = load_scenario(scenario_path)
    base_best, rrd_best = float("inf"), float("inf")
    with _scratch() as tmp:
        for _ in range(repeats):
            for with_rrd in (False, True):
                signals.raise_if_requested()  # per repeat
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
    """The video path's render stage against a bare mujoco.Renderer loop; encoding on its own.

    The bare loop draws the same overlays (:func:`quad_ctrl.outputs.video.draw_overlays`), so
    the ratio measures the video path's own overhead.
    """
    import mediapy

    from quad_ctrl.outputs.video import VideoSpec, configure_scene, draw_overlays, render_frames
    from quad_ctrl.sim.runner import run_scenario
    from quad_ctrl.vehicle.build import build_model
    from quad_ctrl.vehicle.quadmodel import QuadModel

    sc = load_scenario(scenario_path)
    results = run_scenario(sc)
    n_tiles = len(results)
    spec = VideoSpec(width=width, height=height, fps=frames / sc.file.duration)
    model = build_model(sc.file.vehicle.mount, vehicle=getattr(sc, "vehicle_info", None))
    configure_scene(model)
    quad = QuadModel.from_model(model)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    best_bare, best_ours = 0.0, 0.0
    first = next(iter(results.values()))
    use_headless_gl()  # EGL unless the user chose MUJOCO_GL (quad_ctrl.headless_gl)
    for _ in range(2):
        with mujoco.Renderer(model, height=height, width=width) as r:
            r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
            img = np.empty((height, width, 3), dtype=np.uint8)
            t0 = time.perf_counter()
            for j in range(frames * n_tiles):
                signals.raise_if_requested()  # per frame
                k = (j * 37) % len(first.t)
                data.qpos[quad.qpos_quat_adr : quad.qpos_quat_adr + 4] = first.quat_wxyz[k]
                mujoco.mj_fwdPosition(model, data)
                r.update_scene(data, camera="track")
                draw_overlays(r.scene, quad, data, torque_world=first.dist_body[k],
                              quat_ref_wxyz=first.quat_ref_wxyz[k])  # fmt: skip
                r.render(out=img)
            best_bare = max(best_bare, frames * n_tiles / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        video = list(render_frames(sc, results, spec, progress=False))
        best_ours = max(best_ours, len(video) * n_tiles / (time.perf_counter() - t0))
    with _scratch() as tmp:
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
