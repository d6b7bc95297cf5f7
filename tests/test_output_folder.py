"""The output folder under attack: foreign files, temporaries, atomicity, the lock, signals.

Each test is an attack that broke the code before issue 14 (ownership, atomicity, concurrent
writers, signals); they hold the promises of the README's reliability section.
"""

import json
import os
import signal
import subprocess
import sys
import time
import weakref

import pytest
from conftest import PAPER, finish, run_cli, wait_until

from quad_ctrl import signals
from quad_ctrl.cli import main
from quad_ctrl.cli.exits import EXIT_LOCKED
from quad_ctrl.locking import LOCK_NAME, FolderLock
from quad_ctrl.outputs import MANIFEST, OutputDir

SHORT = PAPER.read_text().replace("duration = 10.0", "duration = 0.2")


@pytest.fixture
def short(tmp_path):
    p = tmp_path / "short.toml"
    p.write_text(SHORT)
    return p


def _listing(d):
    return {
        p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()
    }


def test_foreign_rrd_and_video_names_are_never_overwritten(short, tmp_path, capsys):
    d = tmp_path / "d"
    d.mkdir()
    (d / "notes.rrd").write_text("mine")
    (d / "clip.mp4").write_text("mine too")
    for opt, name in (("--rrd", "notes.rrd"), ("--video", "clip.mp4")):
        argv = ["run", str(short), "--out", str(d), "--force", opt, str(d / name)]
        assert main(argv) == 2
        assert "did not write" in capsys.readouterr().err
    assert (d / "notes.rrd").read_text() == "mine" and (d / "clip.mp4").read_text() == "mine too"
    assert sorted(p.name for p in d.iterdir()) == ["clip.mp4", "notes.rrd"]  # nothing else made
    # outside --out: a foreign file is refused; our own recording is replaced on a rerun
    ext = tmp_path / "rec" / "x.rrd"
    out = tmp_path / "o"
    assert main(["run", str(short), "--out", str(out), "--rrd", str(ext)]) == 0
    manifest = json.loads((out / MANIFEST).read_text())
    assert str(ext.resolve()) in manifest["external"]
    assert main(["run", str(short), "--out", str(out), "--rrd", str(ext)]) == 0
    ext.write_text("edited by the user")  # no longer what quad-ctrl wrote
    assert main(["run", str(short), "--out", str(out), "--rrd", str(ext)]) == 2
    assert ext.read_text() == "edited by the user"
    other = tmp_path / "o2"  # another folder's manifest does not own it either
    assert main(["run", str(short), "--out", str(other), "--rrd", str(ext)]) == 2
    assert not other.exists()  # and the refused command left no folder behind


def test_plots_and_plot_out_check_foreign_names(short, tmp_path, capsys):
    figs = tmp_path / "figs"
    figs.mkdir()
    (figs / "attitude.png").write_text("my figure")
    out = tmp_path / "o"
    assert main(["run", str(short), "--out", str(out), "--plots", str(figs), "--force"]) == 2
    assert "attitude.png" in capsys.readouterr().err
    assert (figs / "attitude.png").read_text() == "my figure"
    assert not out.exists()
    assert main(["run", str(short), "--out", str(out)]) == 0
    assert main(["plot", str(out), "--out", str(figs), "--force"]) == 2
    assert (figs / "attitude.png").read_text() == "my figure"
    assert sorted(p.name for p in figs.iterdir()) == ["attitude.png"]
    # the default plot folder (RUN_DIR/figures) with a foreign figure in it
    (out / "figures").mkdir()
    (out / "figures" / "rates.png").write_text("mine")
    assert main(["plot", str(out)]) == 2
    assert main(["plot", str(out), "--force"]) == 2  # the name itself is never overwritten
    assert (out / "figures" / "rates.png").read_text() == "mine"


@pytest.mark.slow
def test_a_new_run_removes_the_figures_plot_drew_from_the_run_it_replaces(short, tmp_path):
    """plot's figures describe the run's data; a new run into the folder replaces that data,
    so it removes them (they were kept, stale, beside the new CSVs), never a foreign file."""
    out = tmp_path / "o"
    assert main(["run", str(short), "--out", str(out)]) == 0
    assert main(["plot", str(out)]) == 0
    figures = sorted(p.name for p in (out / "figures").iterdir())
    assert "attitude.png" in figures
    manifest = json.loads((out / MANIFEST).read_text())["files"]
    assert manifest["figures/attitude.png"]["command"] == "plot"
    assert main(["run", str(short), "--out", str(out)]) == 0  # no --force needed
    assert not (out / "figures").exists()  # every figure was plot's: the folder goes too
    manifest = json.loads((out / MANIFEST).read_text())["files"]
    assert not [k for k in manifest if k.startswith("figures/")]
    assert (out / "summary.json").is_file()
    # a file of the user's among the figures stays, and so does its folder
    assert main(["plot", str(out)]) == 0
    (out / "figures" / "notes.txt").write_text("mine")
    assert main(["run", str(short), "--out", str(out), "--force"]) == 0
    assert sorted(p.name for p in (out / "figures").iterdir()) == ["notes.txt"]


def test_lookalike_temporaries_are_never_deleted(short, tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    looks = {
        ".thesis.2024.partial.txt": "chapter 3",
        ".hinf.12345.partial.csv": "my data",
        ".summary.abcdefgh.partial": "x",
        ".attitude.0123456789abcdef.partial.png": "not ours: no journal names this marker",
    }
    for name, text in looks.items():
        (d / name).write_text(text)
    assert main(["run", str(short), "--out", str(d)]) == 2  # refused: foreign files
    assert main(["run", str(short), "--out", str(d), "--force"]) == 0
    for name, text in looks.items():
        assert (d / name).read_text() == text


def test_temporaries_of_a_killed_run_are_removed_by_marker_only(short, tmp_path):
    d = tmp_path / "d"
    assert main(["run", str(short), "--out", str(d)]) == 0
    # what a SIGKILLed writer leaves: its lock file naming its marker, and its temporaries
    dead = "00112233aabbccdd"
    (d / LOCK_NAME).write_text(f"quad_ctrl lock\npid 999999\nmarker {dead}\n")
    (d / f".hinf.{dead}.partial.csv").write_text("half")
    (d / f".stage0.{dead}.partial.d").mkdir()
    (d / ".hinf.ffeeddccbbaa9988.partial.csv").write_text("someone else's")
    before = (d / "hinf.csv").read_bytes()
    assert main(["run", str(short), "--out", str(d), "--force"]) == 0
    names = {p.name for p in d.iterdir()}
    assert f".hinf.{dead}.partial.csv" not in names and f".stage0.{dead}.partial.d" not in names
    assert (d / ".hinf.ffeeddccbbaa9988.partial.csv").read_text() == "someone else's"
    assert LOCK_NAME not in names  # released at the end
    assert (d / "hinf.csv").read_bytes() == before  # same seed, same bytes


@pytest.mark.slow
def test_a_hostile_manifest_names_nothing_outside_the_folder(short, tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    d = tmp_path / "d"
    assert main(["run", str(short), "--out", str(d)]) == 0
    m = json.loads((d / MANIFEST).read_text())
    m["files"]["../victim.txt"] = {"command": "run"}
    (d / MANIFEST).write_text(json.dumps(m))
    assert main(["run", str(short), "--out", str(d)]) == 2
    assert "unreadable" in capsys.readouterr().err
    assert victim.read_text() == "precious"
    # a sub-folder of ours replaced by a symlink: its listed files are not removed through it
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "attitude.png").write_text("not quad-ctrl's")
    e = tmp_path / "e"
    assert main(["run", str(short), "--out", str(e)]) == 0
    assert main(["plot", str(e)]) == 0
    for f in (e / "figures").iterdir():
        f.unlink()
    (e / "figures").rmdir()
    (e / "figures").symlink_to(elsewhere)
    assert main(["plot", str(e), "--force"]) == 2
    assert (elsewhere / "attitude.png").read_text() == "not quad-ctrl's"


def test_second_writer_exits_75_naming_the_holder(short, tmp_path, capsys):
    d = tmp_path / "d"
    assert main(["run", str(short), "--out", str(d)]) == 0
    before = _listing(d)
    holder = OutputDir(d, command="run")  # another writer's life: lock held, a temporary staged
    tmp = holder.stage_text("hinf.csv", "the first writer's half-written file")
    try:
        assert main(["run", str(short), "--out", str(d)]) == EXIT_LOCKED
        err = capsys.readouterr().err
        assert f"pid {os.getpid()}" in err and "in use" in err
        assert tmp.read_text() == "the first writer's half-written file"  # never touched
        lock = FolderLock(d)
        with pytest.raises(Exception, match=f"pid {os.getpid()}"):
            lock.acquire()
    finally:
        holder.rollback()
    assert _listing(d) == before
    assert main(["run", str(short), "--out", str(d)]) == 0  # free again


def test_resume_does_not_imply_force(tmp_path, capsys):
    sweep = tmp_path / "s.toml"
    sweep.write_text(
        f'name = "t"\nbase = "{PAPER}"\nseed = 1\nruns = 2\nchunk = 1\nduration = 0.1\n'
        'controllers = ["hinf"]\n[[parameters]]\nkey = "plant.inertia_scale"\n'
        'dist = "uniform"\nlow = 1.0\nhigh = 1.2\n'
    )
    d = tmp_path / "d"
    d.mkdir()
    (d / "mine.txt").write_text("mine")
    assert main(["sweep", str(sweep), "--out", str(d), "--resume"]) == 2
    assert "did not write" in capsys.readouterr().err
    assert sorted(p.name for p in d.iterdir()) == ["mine.txt"]


@pytest.mark.slow
def test_interrupt_while_figures_are_written_keeps_the_good_ones(tmp_path, monkeypatch):
    """A signal while sweep or analyze figures are drawn: the old figures stay byte-identical."""
    import quad_ctrl.studies.sweep.plotting as plotting

    sweep = tmp_path / "s.toml"
    sweep.write_text(
        f'name = "t"\nbase = "{PAPER}"\nseed = 1\nruns = 2\nchunk = 2\nduration = 0.1\n'
        'controllers = ["hinf"]\n[[parameters]]\nkey = "plant.inertia_scale"\n'
        'dist = "uniform"\nlow = 1.0\nhigh = 1.2\n'
    )
    d = tmp_path / "d"
    assert main(["sweep", str(sweep), "--out", str(d)]) == 0
    good = (d / "figures" / "metrics.png").read_bytes()
    assert len(good) > 1000
    before = _listing(d)
    real = plotting.figures

    def interrupted(out_dir, sw):
        real(out_dir, sw)
        (out_dir / "figures" / "metrics.png").write_bytes(b"")  # half written
        os.kill(os.getpid(), signal.SIGTERM)  # lands here; seen at the next safe point
        return ["figures/metrics.png"]

    monkeypatch.setattr(plotting, "figures", interrupted)
    assert main(["sweep", str(sweep), "--out", str(d)]) == 143
    after = _listing(d)
    after.pop(MANIFEST), before.pop(MANIFEST)  # the chunks were redone: listed, not yet hashed
    assert after == before  # every figure, the table and the summary as they were
    assert not [p for p in d.rglob("*") if ".partial" in p.name]


def test_analyze_figures_are_staged(tmp_path, monkeypatch):
    from quad_ctrl.studies import analysis

    d = tmp_path / "a"
    d.mkdir()
    canned = {"controllers": {}, "wall_time_s": 0.0}
    monkeypatch.setattr(analysis, "analyze", lambda *a, **k: dict(canned))

    def figures(out_dir, res):
        (out_dir / "l2_gain.png").write_bytes(b"PNG complete")
        return ["l2_gain.png"]

    monkeypatch.setattr(analysis, "figures", figures)
    assert main(["analyze", str(PAPER), "--out", str(d), "--controller", "hinf"]) == 0
    assert (d / "l2_gain.png").read_bytes() == b"PNG complete"

    def broken(out_dir, res):
        (out_dir / "l2_gain.png").write_bytes(b"")
        raise KeyboardInterrupt

    monkeypatch.setattr(analysis, "figures", broken)
    assert main(["analyze", str(PAPER), "--out", str(d), "--controller", "hinf"]) == 130
    assert (d / "l2_gain.png").read_bytes() == b"PNG complete"
    assert sorted(p.name for p in d.iterdir()) == [MANIFEST, "analysis.json", "l2_gain.png"]


def test_sigterm_inside_a_weakref_callback_is_not_swallowed(short, tmp_path, monkeypatch):
    """The SIGTERM lands while a weakref callback runs: the command still ends with 143."""
    from quad_ctrl.sim import runner

    real = runner.Simulation.run

    class Obj:
        pass

    def run_then_signal(self):
        result = real(self)
        o = Obj()
        fired = []

        def callback(_ref):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):  # the handler runs here, inside the callback
                fired.append(1)

        ref = weakref.ref(o, callback)
        del o
        assert ref() is None and fired
        return result

    monkeypatch.setattr(runner.Simulation, "run", run_then_signal)
    out = tmp_path / "o"
    assert main(["run", str(short), "--out", str(out)]) == 143
    assert not out.exists()  # rolled back: the folder was new, nothing is left
    assert signals.requested() is None  # main() restored the handlers and the flag


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
@pytest.mark.slow
def test_signal_mid_run_rolls_back_and_a_concurrent_writer_gets_75(tmp_path, sig, code, capsys):
    sc = tmp_path / "long.toml"
    sc.write_text(PAPER.read_text().replace("duration = 10.0", "duration = 60.0"))
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    proc = subprocess.Popen(
        [sys.executable, "-m", "quad_ctrl.cli", "run", str(sc), "--out", str(out), "--force"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "MUJOCO_GL": "egl"},
    )
    try:
        wait_until(
            lambda: (out / LOCK_NAME).exists() or proc.poll() is not None, "the run's folder lock"
        )
        assert (out / LOCK_NAME).exists(), f"the run never locked its folder: {finish(proc)[1]}"
        assert main(["run", str(sc), "--out", str(out), "--force"]) == EXIT_LOCKED
        assert f"pid {proc.pid}" in capsys.readouterr().err
        time.sleep(0.5)
        proc.send_signal(sig)
        _, err = finish(proc)
    finally:
        proc.kill()
    assert proc.returncode == code, err
    assert "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def _init_is_light() -> bool:
    r = run_cli(
        [sys.executable, "-c", "import sys, quad_ctrl.cli; print('mujoco' in sys.modules)"],
        env={**os.environ, "MUJOCO_GL": "egl"},
    )
    return r.stdout.strip() == "False"


@pytest.mark.slow
def test_sigint_during_start_up_gives_130_without_traceback(tmp_path):
    # the package imports nothing heavy before main() installs its handlers
    assert _init_is_light()
    # from 0.5 s on: before that the interpreter itself is still starting (its own imports,
    # before the first line of quad_ctrl runs), a window no Python code can cover
    for delay in (0.5, 0.9, 1.5, 2.5):
        proc = subprocess.Popen(
            [sys.executable, "-m", "quad_ctrl.cli", "validate", str(PAPER)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "MUJOCO_GL": "egl"},
        )
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        out, err = finish(proc)
        assert "Traceback" not in err, (delay, err)
        # -2: the operating system's default action, before quad-ctrl's handlers exist (or
        # after the command finished, while the interpreter shut down): ended, nothing made
        assert proc.returncode in (0, 130, -signal.SIGINT), (delay, proc.returncode, out, err)


@pytest.mark.slow
def test_a_folder_of_the_previous_manifest_format_is_still_ours(short, tmp_path):
    d = tmp_path / "d"
    (d / "figures").mkdir(parents=True)
    (d / "hinf.csv").write_text("old")
    (d / "figures" / "attitude.png").write_text("old figure")
    (d / MANIFEST).write_text(json.dumps({"files": ["hinf.csv", "figures", "summary.json"]}))
    assert main(["run", str(short), "--out", str(d)]) == 0  # no --force needed
    assert main(["plot", str(d)]) == 0  # replaces the old figure it owns
    assert (d / "figures" / "attitude.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_a_runs_plots_inside_its_out_folder_are_its_own(short, tmp_path, monkeypatch):
    """--plots OUT/figures: listed in OUT's manifest as the run's (they were a foreign folder
    to the next run), replaced by the next run, removed by one without --plots; a run that
    fails after drawing them leaves no folder behind."""
    out = tmp_path / "o"
    argv = ["run", str(short), "--controller", "hinf", "--out", str(out)]
    assert main([*argv, "--plots", str(out / "figures")]) == 0
    files = json.loads((out / MANIFEST).read_text())["files"]
    assert files["figures/attitude.png"]["command"] == "run"
    assert not (out / "figures" / MANIFEST).exists()  # one manifest: the run folder's
    summary = json.loads((out / "summary.json").read_text())
    assert "figures/attitude.png" in summary["files"]
    assert main([*argv, "--plots", str(out / "figures")]) == 0  # no --force: all ours
    assert main(argv) == 0  # no --force; the figures of the data it replaces go
    assert not (out / "figures").exists()
    assert "figures/attitude.png" not in json.loads((out / MANIFEST).read_text())["files"]

    import quad_ctrl.outputs.video as video
    from quad_ctrl.errors import OutputError

    def fail(*args, **kwargs):
        raise OutputError("--video: the encoder failed")

    monkeypatch.setattr(video, "write_video", fail)
    new = tmp_path / "n"
    bad = ["run", str(short), "--controller", "hinf", "--out", str(new)]
    assert main([*bad, "--plots", str(new / "figs"), "--video", str(new / "v.mp4")]) == 2
    assert not new.exists()  # nothing half-written: no figures folder, no manifest


@pytest.mark.slow
def test_figures_an_earlier_release_wrote_as_a_folder_of_their_own_are_adopted(short, tmp_path):
    """0.8.0's run --plots OUT/figures gave the figures a manifest of their own; the next run
    took the folder for a foreign one. Exactly such a folder (its manifest and the unchanged
    PNGs it lists as run's) is adopted; anything else in it keeps it foreign."""
    out = tmp_path / "o"
    argv = ["run", str(short), "--controller", "hinf", "--out", str(out)]
    assert main(argv) == 0

    def legacy_figures():
        with OutputDir(out / "figures", command="run", option="--plots") as od:
            od.stage_text("attitude.png", "a figure")
            od.commit()

    legacy_figures()
    (out / "figures" / "notes.txt").write_text("mine")  # not a run's figure: stays foreign
    assert main(argv) == 2
    (out / "figures" / "notes.txt").unlink()
    (out / "figures" / "attitude.png").write_text("edited")  # no longer what quad-ctrl wrote
    assert main(argv) == 2
    (out / "figures" / "attitude.png").unlink()
    legacy_figures()
    assert main(argv) == 0  # adopted as the run's outputs: removed as stale, folder and all
    assert not (out / "figures").exists()
    legacy_figures()
    assert main([*argv, "--plots", str(out / "figures")]) == 0  # replaced, its manifest gone
    assert not (out / "figures" / MANIFEST).exists()
    files = json.loads((out / MANIFEST).read_text())["files"]
    assert files["figures/attitude.png"]["command"] == "run"
