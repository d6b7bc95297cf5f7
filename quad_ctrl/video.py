"""Offscreen video of a finished run: MuJoCo's renderer (EGL, no display), tiled per controller.

The run's recorded poses are replayed into an MjData (``mj_fwdPosition``) and rendered from the
``track`` camera. Frames are real time by default (frames = duration x fps, or x slowmo). Scene
settings are chosen for CPU renderers: shadows off and no multisampling (shadows dominate the
cost on llvmpipe). The mp4/gif is written with the ffmpeg binary that imageio-ffmpeg ships, to a
temporary file that keeps the extension, and renamed when complete.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import imageio_ffmpeg
import mediapy
import mujoco
import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont
from tqdm import tqdm

from quad_ctrl.errors import OutputError
from quad_ctrl.model import QuadModel, build_model
from quad_ctrl.runner import RunResult
from quad_ctrl.scenario import Scenario

__all__ = ["VideoSpec", "configure_scene", "frame_rows", "render_frames", "write_video"]

mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())


@dataclass(frozen=True, slots=True)
class VideoSpec:
    """What to render.

    Attributes:
        width, height: size of one tile [px] (even numbers; the model allows up to 1280x720).
        fps: frames per second of the video [1/s].
        slowmo: slow-motion factor (2 = half speed) [-].
    """

    width: int = 640
    height: int = 480
    fps: float = 30.0
    slowmo: float = 1.0

    def n_frames(self, duration: float) -> int:
        """Frames for ``duration`` simulated seconds."""
        return max(1, round(duration * self.fps * self.slowmo))


def configure_scene(model: mujoco.MjModel) -> None:
    """CPU-friendly render settings on ``model``: no multisampling (shadows go off per scene)."""
    model.vis.quality.offsamples = 0


def frame_rows(result: RunResult, spec: VideoSpec, duration: float) -> NDArray[np.int64]:
    """Index of the recorded control step shown in each frame (last step at or before it)."""
    n = spec.n_frames(duration)
    t_frames = np.arange(n) / (spec.fps * spec.slowmo)
    rows = np.searchsorted(result.t, t_frames + 1e-12, side="right") - 1
    return np.clip(rows, 0, max(len(result.t) - 1, 0))


@functools.lru_cache(maxsize=8)
def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


def _label(img: NDArray[np.uint8], text: str) -> None:
    """Draw ``text`` on a black box in the top-left corner of ``img`` (in place)."""
    size = max(12, img.shape[0] // 24)
    font = _font(size)
    strip_h = min(img.shape[0], size + 14)
    strip_w = min(img.shape[1], int(size * 0.62 * len(text)) + 24)
    patch = Image.fromarray(np.ascontiguousarray(img[:strip_h, :strip_w]))
    draw = ImageDraw.Draw(patch)
    box = draw.textbbox((8, 6), text, font=font)
    draw.rectangle((box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(0, 0, 0))
    draw.text((8, 6), text, fill=(255, 255, 255), font=font)
    img[:strip_h, :strip_w] = np.asarray(patch)


def render_frames(
    scenario: Scenario, results: dict[str, RunResult], spec: VideoSpec, *, progress: bool = True
) -> Iterator[NDArray[np.uint8]]:
    """Yield the tiled frames (H, W x n_controllers, 3) uint8, one per video frame."""
    sf = scenario.file
    model = build_model(sf.vehicle.mount)
    configure_scene(model)
    quad = QuadModel.from_model(model)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    labels = list(results)
    rows = {lab: frame_rows(results[lab], spec, sf.duration) for lab in labels}
    n = spec.n_frames(sf.duration)
    qa = quad.qpos_quat_adr
    try:
        renderer = mujoco.Renderer(model, height=spec.height, width=spec.width)
    except Exception as exc:  # no GL context, or a size beyond the framebuffer
        raise OutputError(f"--video: cannot create the offscreen renderer: {exc}") from None
    with renderer:
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        w = spec.width
        frame = np.zeros((spec.height, w * len(labels), 3), dtype=np.uint8)
        tile = np.empty((spec.height, w, 3), dtype=np.uint8)
        for j in tqdm(
            range(n), desc="render", unit="frame", disable=None if progress else True, leave=False
        ):
            for i_lab, lab in enumerate(labels):
                r = results[lab]
                if len(r.t) == 0:
                    continue
                k = rows[lab][j]
                data.qpos[qa : qa + 4] = r.quat_wxyz[k]
                if quad.mount == "free":
                    data.qpos[qa - 3 : qa] = r.pos_world[k]
                mujoco.mj_fwdPosition(model, data)  # poses, CoM (trackcom camera), cameras
                renderer.update_scene(data, camera="track")
                renderer.render(out=tile)
                _label(tile, f"{lab}  t = {r.t[k]:6.2f} s")
                frame[:, i_lab * w : (i_lab + 1) * w] = tile
            yield frame.copy()


def write_video(
    path: str | Path,
    scenario: Scenario,
    results: dict[str, RunResult],
    spec: VideoSpec,
    *,
    atomic: bool = True,
) -> int:
    """Render and encode to ``path`` (.mp4 or .gif); returns the number of frames written.

    With ``atomic`` the video goes to a temporary name that keeps the extension and is renamed
    when complete; without, ``path`` is written directly (the caller stages it).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    target = path.with_name(f".{path.stem}.{os.getpid()}.partial{suffix}") if atomic else path
    n = 0
    try:
        shape = (spec.height, spec.width * len(results))
        codec = "gif" if suffix == ".gif" else "h264"
        with mediapy.VideoWriter(target, shape=shape, fps=spec.fps, codec=codec) as writer:
            for frame in render_frames(scenario, results, spec):
                writer.add_image(frame)
                n += 1
        if atomic:
            os.replace(target, path)
    except BaseException:
        target.unlink(missing_ok=True)
        raise
    return n
