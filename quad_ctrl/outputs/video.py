"""Offscreen video of a finished run: MuJoCo's renderer (EGL, no display), tiled per controller.

The run's recorded poses are replayed into an MjData (``mj_fwdPosition``) and rendered from the
``track`` camera, with overlays (:func:`draw_overlays`): the test stand under the vehicle when it
is on one, the disturbance torque as an arrow, and the reference attitude as faint axes. Frames
are real time by default (frames = duration x fps, or x slowmo). Scene settings are chosen for
CPU renderers: shadows off and no multisampling (shadows dominate the cost on llvmpipe). The
mp4/gif is written with the ffmpeg binary that imageio-ffmpeg ships, to a temporary file that
keeps the extension, and renamed when complete.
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

from quad_ctrl import signals
from quad_ctrl.errors import OutputError
from quad_ctrl.headless_gl import use_headless_gl
from quad_ctrl.progress import progress as _progress
from quad_ctrl.rotations import quat_to_matrix
from quad_ctrl.scenario import Scenario
from quad_ctrl.sim.runner import RunResult
from quad_ctrl.vehicle.build import build_model
from quad_ctrl.vehicle.quadmodel import QuadModel

__all__ = [
    "VideoSpec",
    "configure_scene",
    "draw_overlays",
    "frame_rows",
    "render_frames",
    "torque_scale",
    "write_video",
]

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


#: the stand: post radius [m], pivot-cup radius [m], gap below the CoM [m], base disc [m]
STAND_POST_RADIUS, STAND_CUP_RADIUS, STAND_GAP, STAND_BASE = 0.012, 0.018, 0.055, (0.16, 0.008)
#: the reference attitude's axes: length [m], width [m], opacity [-]
REF_AXIS_LENGTH, REF_AXIS_WIDTH, REF_ALPHA = 0.26, 0.007, 0.35
#: the disturbance arrow: length of the largest disturbance of a video [m], shaft width [m]
ARROW_MAX_LENGTH, ARROW_WIDTH = 0.35, 0.012
_STAND_RGBA = np.array([0.55, 0.55, 0.58, 1.0], dtype=np.float32)
_ARROW_RGBA = np.array([1.0, 0.35, 0.05, 1.0], dtype=np.float32)
_EYE = np.eye(3).ravel()
_ARROW_DRAWN_FRACTION = 0.5
_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def torque_scale(results: dict[str, RunResult]) -> float:
    """Arrow length per torque [m/(N m)]: the largest disturbance of the runs is drawn 0.35 m."""
    peak = max(
        (float(np.max(np.linalg.norm(r.dist_body, axis=1))) for r in results.values() if len(r.t)),
        default=0.0,
    )
    return ARROW_MAX_LENGTH / peak if peak > 0 else 0.0


def _add_geom(scene: mujoco.MjvScene) -> mujoco.MjvGeom | None:
    if scene.ngeom >= scene.maxgeom:
        return None
    g = scene.geoms[scene.ngeom]
    scene.ngeom += 1
    return g


def _connector(
    scene: mujoco.MjvScene,
    kind: int,
    width: float,
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    rgba: NDArray[np.float32],
) -> int:
    g = _add_geom(scene)
    if g is None:
        return 0
    mujoco.mjv_initGeom(g, kind, np.zeros(3), np.zeros(3), _EYE, rgba)
    mujoco.mjv_connector(g, kind, width, a, b)
    g.category = mujoco.mjtCatBit.mjCAT_DECOR
    return 1


def draw_overlays(
    scene: mujoco.MjvScene,
    quad: QuadModel,
    data: mujoco.MjData,
    *,
    torque_world: NDArray[np.float64] | None = None,
    quat_ref_wxyz: NDArray[np.float64] | None = None,
    torque_scale: float = 0.1,
) -> int:
    """Add the video's overlay geoms to ``scene`` (call after ``update_scene``, before render).

    * the test stand when ``quad.mount == "stand"``: a base disc on the floor, a post and a
      pivot cup just below the centre of mass (the ball joint);
    * the disturbance torque as an arrow from the centre of mass along ``torque_world``
      (right-hand rule axis), ``torque_scale`` metres per N m (nothing below 1 mm);
    * the reference attitude as faint x/y/z axes (red, green, blue) at the centre of mass.

    Args:
        scene: the renderer's scene (``renderer.scene``), already updated for ``data``.
        quad: the model's named addresses (mount, body id).
        data: the MjData the scene was updated from (``xpos`` of the body is read).
        torque_world: disturbance torque (3,) in the world frame [N m] (None: no arrow).
        quat_ref_wxyz: reference attitude (4,) [w x y z] (None: no reference axes).
        torque_scale: arrow length per torque [m/(N m)] (see :func:`torque_scale`).

    Returns:
        The number of geoms added (fewer if the scene is full).
    """
    com = np.array(data.xpos[quad.body_id], dtype=float)
    added = 0
    if quad.mount == "stand":
        top = com - np.array([0.0, 0.0, STAND_GAP])
        base_r, base_h = STAND_BASE
        g = _add_geom(scene)
        if g is not None:
            size = np.array([base_r, base_h, 0.0])
            pos = np.array([com[0], com[1], base_h])
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CYLINDER, size, pos, _EYE, _STAND_RGBA)
            g.category = mujoco.mjtCatBit.mjCAT_DECOR
            added += 1
        foot = np.array([com[0], com[1], 2 * base_h])
        added += _connector(scene, mujoco.mjtGeom.mjGEOM_CYLINDER, STAND_POST_RADIUS, foot, top,
                            _STAND_RGBA)  # fmt: skip
        g = _add_geom(scene)
        if g is not None:
            size = np.array([STAND_CUP_RADIUS, 0.0, 0.0])
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_SPHERE, size, top, _EYE, _STAND_RGBA)
            g.category = mujoco.mjtCatBit.mjCAT_DECOR
            added += 1
    if torque_world is not None:
        vec = np.asarray(torque_world, dtype=float) * torque_scale
        if np.all(np.isfinite(vec)) and np.linalg.norm(vec) > 1e-3:
            # MuJoCo 4.0.1's classic renderer draws an arrow geom of size[2] = L at length L / 2
            # (measured; capsules and cylinders are drawn true): give it twice the length
            tip = com + vec / _ARROW_DRAWN_FRACTION
            added += _connector(scene, mujoco.mjtGeom.mjGEOM_ARROW, ARROW_WIDTH, com, tip,
                                _ARROW_RGBA)  # fmt: skip
    if quat_ref_wxyz is not None:
        r_ref = quat_to_matrix(np.asarray(quat_ref_wxyz, dtype=float))
        for i in range(3):
            rgba = np.array([0.0, 0.0, 0.0, REF_ALPHA], dtype=np.float32)
            rgba[i] = 1.0
            tip = com + REF_AXIS_LENGTH * r_ref[:, i]
            added += _connector(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, REF_AXIS_WIDTH, com, tip,
                                rgba)  # fmt: skip
    return added


@functools.lru_cache(maxsize=8)
def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


def _label(img: NDArray[np.uint8], text: str, *, bottom: bool = False, scale: float = 1.0) -> None:
    """Draw ``text`` on a black box in the top-left (or bottom-left) corner of ``img``."""
    size = max(10, int(img.shape[0] // 24 * scale))
    font = _font(size)
    strip_h = min(img.shape[0], size + 14)
    strip_w = min(img.shape[1], int(size * 0.62 * len(text)) + 24)
    rows = slice(img.shape[0] - strip_h, img.shape[0]) if bottom else slice(0, strip_h)
    patch = Image.fromarray(np.ascontiguousarray(img[rows, :strip_w]))
    draw = ImageDraw.Draw(patch)
    box = draw.textbbox((8, 6), text, font=font)
    draw.rectangle((box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(0, 0, 0))
    draw.text((8, 6), text, fill=(255, 255, 255), font=font)
    img[rows, :strip_w] = np.asarray(patch)


def tile_label(result: RunResult, k: int) -> str:
    """The tile's label: the scenario label, the registered controller if it differs, the time."""
    who = (
        result.label
        if result.controller == result.label
        else (f"{result.label} ({result.controller})")
    )
    return f"{who}  t = {result.t[k]:6.2f} s"


LEGEND = "arrow: disturbance torque   faint axes: reference attitude"


def render_frames(
    scenario: Scenario, results: dict[str, RunResult], spec: VideoSpec, *, progress: bool = True
) -> Iterator[NDArray[np.uint8]]:
    """Yield the tiled frames (H, W x n_controllers, 3) uint8, one per video frame."""
    sf = scenario.file
    model = build_model(sf.vehicle.mount, vehicle=getattr(scenario, "vehicle_info", None))
    configure_scene(model)
    quad = QuadModel.from_model(model)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    labels = list(results)
    rows = {lab: frame_rows(results[lab], spec, sf.duration) for lab in labels}
    n = spec.n_frames(sf.duration)
    qa = quad.qpos_quat_adr
    scale = torque_scale(results)
    use_headless_gl()  # EGL unless the user chose MUJOCO_GL (quad_ctrl.headless_gl)
    try:
        renderer = mujoco.Renderer(model, height=spec.height, width=spec.width)
    except Exception as exc:  # no GL context, or a size beyond the framebuffer
        raise OutputError(f"--video: cannot create the offscreen renderer: {exc}") from None
    with renderer, _progress(n, "render", "frame", enabled=progress) as bar:
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        w = spec.width
        frame = np.zeros((spec.height, w * len(labels), 3), dtype=np.uint8)
        tile = np.empty((spec.height, w, 3), dtype=np.uint8)
        for j in range(n):
            signals.raise_if_requested()  # per frame: a signal ends the render within a frame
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
                q_ref = r.quat_ref_wxyz[k] if r.quat_ref_wxyz is not None else _IDENTITY
                draw_overlays(
                    renderer.scene,
                    quad,
                    data,
                    torque_world=quat_to_matrix(r.quat_wxyz[k]) @ r.dist_body[k],
                    quat_ref_wxyz=q_ref,
                    torque_scale=scale,
                )
                renderer.render(out=tile)
                _label(tile, tile_label(r, k))
                if spec.height >= 200:
                    _label(tile, LEGEND, bottom=True, scale=0.7)
                frame[:, i_lab * w : (i_lab + 1) * w] = tile
            bar.update()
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
