"""Recordings, videos and figures: read back and checked against the run's own numbers."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import mediapy
import mujoco
import numpy as np
import pyarrow as pa
import pytest
from conftest import PAPER, SCENARIOS, finish, run_cli, wait_until

from quad_ctrl import load_scenario, run_scenario
from quad_ctrl.cli import main
from quad_ctrl.outputs.plots import FIGURES, _figure, series_from_result, write_figures
from quad_ctrl.outputs.recording import write_rrd
from quad_ctrl.outputs.video import VideoSpec, write_video


def _gl_available():
    try:
        with mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16):
            return True, ""
    except Exception as exc:  # pragma: no cover - depends on the machine
        return False, f"no offscreen GL context: {exc}"


GL, GL_REASON = _gl_available()
needs_gl = pytest.mark.skipif(not GL, reason=GL_REASON)


def _short(path, duration):
    sc = load_scenario(path)
    import dataclasses

    return dataclasses.replace(sc, file=sc.file.model_copy(update={"duration": duration}))


@pytest.fixture(scope="module")
def rotor_run():
    sc = _short(SCENARIOS / "rotors_stand.toml", 1.0)
    return sc, run_scenario(sc)


def _read(path, entity):
    from rerun.chunk import RrdReader

    batches = []
    for c in RrdReader(str(path)).stream().to_chunks():
        if c.entity_path == entity and not c.is_static:
            batches.append(c.to_record_batch())
    table = pa.Table.from_batches(batches)
    t = table.column("sim_time").cast(pa.int64()).to_numpy()
    order = np.argsort(t, kind="stable")
    return t[order], table, order


@pytest.mark.slow  # starts the rerun CLI
def test_rrd_values_equal_the_run(tmp_path, rotor_run):
    sc, res = rotor_run
    p = tmp_path / "r.rrd"
    write_rrd(p, sc, res)
    for lab, r in res.items():
        t_ns, table, order = _read(p, f"/{lab}/rates")
        np.testing.assert_array_equal(t_ns, np.round(r.t * 1e9).astype(np.int64))
        vals = np.array(table.column("Scalars:scalars").to_pylist())[order]
        np.testing.assert_array_equal(vals, r.omega_body)
        _, table, order = _read(p, f"/{lab}/rotors")
        vals = np.array(table.column("Scalars:scalars").to_pylist())[order]
        np.testing.assert_array_equal(vals[:, :4], r.rotor_thrust)
        np.testing.assert_array_equal(vals[:, 4:], np.tile([0.0, 4.0], (len(r.t), 1)))
        _, table, order = _read(p, f"/{lab}/world/quad")
        col = next(c for c in table.column_names if "quaternion" in c.lower())
        q = np.array([x[0] for x in table.column(col).to_pylist()])[order]
        np.testing.assert_allclose(q, np.roll(r.quat_wxyz, -1, axis=1), atol=1e-6)  # float32
    _, table, order = _read(p, "/composite/dhat")
    vals = np.array(table.column("Scalars:scalars").to_pylist())[order]
    np.testing.assert_array_equal(vals, res["composite"].dhat_body)
    _, table, order = _read(p, "/hinf/lyapunov")
    v = np.array(table.column("Scalars:scalars").to_pylist())[order][:, 0]
    assert v[0] > 0 and v[-1] < v[0]  # V(x) >= 0 decays along the run
    from rerun.chunk import RrdReader

    reader = RrdReader(str(p))
    assert len(reader.blueprints()) == 1
    reader.store()  # raises for a recording without footer
    rerun_cli = Path(sys.executable).parent / "rerun"
    if rerun_cli.exists():
        v = run_cli([str(rerun_cli), "rrd", "verify", str(p)])
        assert v.returncode == 0, v.stderr


@pytest.mark.slow
def test_figures_hold_the_expected_series(tmp_path, rotor_run):
    _, res = rotor_run
    series = {k: series_from_result(v) for k, v in res.items()}
    names = write_figures(tmp_path, series)
    # rotors included; on the stand no position.png or path.png
    assert names == [n for n in FIGURES if n not in ("position.png", "path.png")]
    for n in names:
        assert (tmp_path / n).stat().st_size > 10_000
    fig = _figure("rates.png", series, None)
    lines = fig.axes[1].get_lines()
    assert [ln.get_label() for ln in lines] == ["hinf", "composite"]
    np.testing.assert_array_equal(lines[1].get_ydata(), res["composite"].omega_body[:, 1])
    assert fig.axes[-1].get_xlabel() == "time t [s]" and "[rad/s]" in fig.axes[0].get_ylabel()
    fig = _figure("disturbance.png", series, None)
    labels = [ln.get_label() for ln in fig.axes[2].get_lines()]
    assert labels == ["true d", "composite $\\hat d$"]
    np.testing.assert_array_equal(
        fig.axes[2].get_lines()[1].get_ydata(), res["composite"].dhat_body[:, 2]
    )


@pytest.mark.slow
def test_plot_command_from_a_run_folder(tmp_path, capsys):
    short = tmp_path / "s.toml"
    short.write_text(PAPER.read_text().replace("duration = 10.0", "duration = 0.5"))
    assert main(["run", str(short), "--out", str(tmp_path / "run")]) == 0
    assert main(["plot", str(tmp_path / "run")]) == 0
    figs = sorted(p.name for p in (tmp_path / "run" / "figures").glob("*.png"))
    assert figs == sorted(["attitude.png", "control.png", "rates.png", "disturbance.png"])
    assert main(["plot", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert "nothing" in err and "quad-ctrl run" in err  # names the folder and what it is not


@needs_gl
@pytest.mark.slow
def test_video_frame_count_size_and_motion(tmp_path):
    sc = _short(PAPER, 1.0)
    res = run_scenario(sc)
    spec = VideoSpec(width=160, height=120, fps=20)
    p = tmp_path / "v.mp4"
    assert write_video(p, sc, res, spec) == 20
    v = mediapy.read_video(p)
    assert v.shape == (20, 120, 320, 3)
    assert all(f.std() > 10 for f in v)  # not blank
    tile = v[:, 30:, :160].astype(float)  # below the label strip
    assert np.abs(tile[10] - tile[0]).mean() > 2.0  # the vehicle moves (it rotates ~0.5 rad)
    g = tmp_path / "v.gif"
    assert write_video(g, sc, res, VideoSpec(width=80, height=60, fps=10, slowmo=2.0)) == 20
    assert mediapy.read_video(g).shape[:3] == (20, 60, 160)
    assert not list(tmp_path.glob(".*partial*"))


def _overlay_frames(mount, **overlay):
    """A frame without and with draw_overlays(**overlay), and a world-to-pixel projection."""
    from quad_ctrl.outputs.video import configure_scene, draw_overlays
    from quad_ctrl.vehicle.build import build_model
    from quad_ctrl.vehicle.quadmodel import QuadModel

    m = build_model(mount)
    configure_scene(m)
    quad = QuadModel.from_model(m)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
    mujoco.mj_fwdPosition(m, d)
    w, h = 160, 120
    cam = m.camera("track").id

    def px(p):  # pinhole projection of the track camera (looks along its -z, y up)
        c = d.cam_xmat[cam].reshape(3, 3).T @ (np.asarray(p) - d.cam_xpos[cam])
        f = 0.5 * h / np.tan(np.radians(m.cam_fovy[cam]) / 2)
        return round(float(h / 2 - f * c[1] / -c[2])), round(float(w / 2 + f * c[0] / -c[2]))

    with mujoco.Renderer(m, h, w) as r:
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        r.update_scene(d, camera="track")
        bare = r.render().astype(int)
        r.update_scene(d, camera="track")
        n = draw_overlays(r.scene, quad, d, **overlay)
        drawn = r.render().astype(int)
    return bare, drawn, n, px, d.xpos[quad.body_id].copy()


@needs_gl
def test_overlays_change_pixels_where_expected():
    ident = np.array([1.0, 0.0, 0.0, 0.0])
    bare, drawn, n, px, com = _overlay_frames(
        "stand", torque_world=np.array([-5.0, 0.0, 0.0]), quat_ref_wxyz=ident, torque_scale=0.1
    )
    assert n == 3 + 1 + 3  # stand (base, post, cup), arrow, three reference axes
    diff = np.abs(drawn - bare).sum(axis=2)
    post = px(com + np.array([0.0, 0.0, -0.3]))  # the post, 0.3 m below the pivot
    arrow = px(com + np.array([-0.42, 0.0, 0.0]))  # along the torque: -x, 0.5 m long
    ref_z = px(com + np.array([0.0, 0.0, 0.2]))  # the reference's z axis (blue)
    for at in (post, arrow, ref_z):
        assert diff[at] > 60, at
    r, g, b = drawn[arrow]
    assert r > 150 and r > g > b  # orange
    r, g, b = drawn[ref_z]
    assert b > 100 and b > 2 * max(r, g)  # blue, blended over the background
    assert np.abs(drawn[ref_z] - bare[ref_z]).max() < 200  # translucent: a faint ghost
    beyond = px(com + np.array([-0.58, 0.0, 0.0]))  # past the arrow's tip: background
    assert diff[beyond] == 0
    # far from every overlay the image is unchanged
    assert diff[5:25, 5:25].max() == 0
    # a tilted reference moves its z axis: the pixel above the pivot is background again
    tilted = np.array([np.cos(0.6), 0.0, np.sin(0.6), 0.0])  # 1.2 rad about y
    bare2, drawn2, _, _, _ = _overlay_frames("stand", quat_ref_wxyz=tilted)
    diff2 = np.abs(drawn2 - bare2).sum(axis=2)
    assert diff2[ref_z] == 0
    assert diff2[px(com + 0.2 * np.array([np.sin(1.2), 0.0, np.cos(1.2)]))] > 60  # moved there


@needs_gl
@pytest.mark.slow
def test_stand_is_drawn_only_on_the_stand():
    _, _, n_free, _, _ = _overlay_frames("free")
    assert n_free == 0  # nothing to draw: no stand, no arrow, no reference given
    bare, drawn, n_stand, px, com = _overlay_frames("stand")
    assert n_stand == 3
    diff = np.abs(drawn - bare).sum(axis=2)
    assert diff[px(com + np.array([0.0, 0.0, -0.3]))] > 60
    assert diff[px(com + np.array([0.0, 0.0, 0.2]))] == 0  # only the stand: nothing above the pivot
    # no arrow for a zero torque
    _, _, n_zero, _, _ = _overlay_frames("free", torque_world=np.zeros(3))
    assert n_zero == 0


@needs_gl
def test_video_frames_carry_the_overlays(monkeypatch):
    import quad_ctrl.outputs.video as video

    sc = _short(PAPER, 0.2)
    res = run_scenario(sc)
    spec = VideoSpec(width=160, height=120, fps=10)
    with_overlays = next(iter(video.render_frames(sc, res, spec, progress=False)))
    calls = []
    monkeypatch.setattr(video, "draw_overlays", lambda *a, **kw: calls.append(kw) or 0)
    without = next(iter(video.render_frames(sc, res, spec, progress=False)))
    assert len(calls) == 2  # one per tile
    kw = calls[0]
    np.testing.assert_array_equal(kw["quat_ref_wxyz"], [1.0, 0.0, 0.0, 0.0])
    r0 = res["hinf"]
    from quad_ctrl.rotations import quat_to_matrix

    np.testing.assert_allclose(
        kw["torque_world"], quat_to_matrix(r0.quat_wxyz[0]) @ r0.dist_body[0], atol=1e-12
    )
    peak = max(np.linalg.norm(r.dist_body, axis=1).max() for r in res.values())
    assert kw["torque_scale"] * peak == pytest.approx(video.ARROW_MAX_LENGTH)
    diff = np.abs(with_overlays.astype(int) - without.astype(int)).sum(axis=2)
    assert (diff[30:, :160] > 60).sum() > 50  # the stand and arrow are in the first tile


def test_tile_label_names_the_controller_and_time(rotor_run):
    import dataclasses as dc

    from quad_ctrl.outputs.video import tile_label

    _, res = rotor_run
    r = res["hinf"]
    assert tile_label(r, 10) == f"hinf  t = {r.t[10]:6.2f} s"
    renamed = dc.replace(r, label="mine")
    assert tile_label(renamed, 0) == f"mine ({r.controller})  t =   0.00 s"


def test_bad_media_arguments_refused_before_simulation(tmp_path, capsys):
    for argv in (
        ["run", str(PAPER), "--video", str(tmp_path / "v.avi")],
        ["run", str(PAPER), "--rrd", str(tmp_path / "x.txt")],
        ["run", str(PAPER), "--rrd", str(tmp_path)],
        ["run", str(PAPER), "--video", "/proc/nope/v.mp4"],
    ):
        assert main([*argv, "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o" / "summary.json").exists()
    with pytest.raises(SystemExit) as exc:
        main(["run", str(PAPER), "--size", "641x480"])
    assert exc.value.code == 2


@needs_gl
@pytest.mark.slow
@pytest.mark.parametrize(
    ("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130), (signal.SIGKILL, -9)]
)
def test_killed_run_leaves_no_final_named_partial_files(tmp_path, sig, code):
    out, media = tmp_path / "out", tmp_path / "media"
    media.mkdir()
    old = media / "run.rrd"
    short = tmp_path / "s.toml"
    short.write_text(PAPER.read_text().replace("duration = 10.0", "duration = 0.2"))
    # an earlier good recording, quad-ctrl's own (a foreign file at --rrd is refused)
    first = run_cli(
        [sys.executable, "-m", "quad_ctrl.cli", "run", str(short), "--out", str(out), "--rrd",
         str(old)],
    )  # fmt: skip
    assert first.returncode == 0, first.stderr
    earlier = old.read_bytes()
    cmd = [
        sys.executable,
        "-m",
        "quad_ctrl.cli",
        "run",
        str(PAPER),
        "--out",
        str(out),
        "--rrd",
        str(old),
        "--video",
        str(media / "run.mp4"),
        "--fps",
        "60",
        "--size",
        "320x240",
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    # on one file system the video is staged inside --out (renamed into media/ when complete)
    wait_until(
        lambda: list(out.glob(".*run.*partial.mp4")) or proc.poll() is not None,
        "the staged video .*run*partial.mp4 or the run's end",
    )
    assert list(out.glob(".*run.*partial.mp4")), f"the video never started: {finish(proc)[1]}"
    time.sleep(0.3)  # a few frames into the video (when the signal comes is no part of the pass)
    if sig == signal.SIGKILL:
        os.killpg(proc.pid, signal.SIGKILL)  # the whole group: python and ffmpeg
    else:
        proc.send_signal(sig)
    _, err = finish(proc)
    assert proc.returncode == code, err
    assert "Traceback" not in err
    assert not (media / "run.mp4").exists()
    assert old.read_bytes() == earlier
    assert (out / "summary.json").exists()  # the earlier run's, untouched
    assert not list(media.glob(".*partial*"))  # nothing outside --out, even after kill -9
    if sig != signal.SIGKILL:
        assert not list(out.glob(".*partial*"))
    # a re-run into the same folder cleans stale temporaries and succeeds
    assert main(["run", str(short), "--out", str(out)]) == 0
    assert not list(out.glob(".*partial*"))


def test_recording_inside_out_is_ours_on_a_rerun(tmp_path):
    short = tmp_path / "s.toml"
    short.write_text(PAPER.read_text().replace("duration = 10.0", "duration = 0.2"))
    out = tmp_path / "o"
    argv = ["run", str(short), "--out", str(out), "--rrd", str(out / "r.rrd")]
    assert main(argv) == 0
    assert main(argv) == 0  # not refused: quad-ctrl wrote r.rrd there
    assert (out / "r.rrd").stat().st_size > 1000
