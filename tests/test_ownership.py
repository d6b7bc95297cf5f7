"""Ownership is absolute: recovery, clean-up and --force touch only what quad-ctrl wrote and
still owns (its manifest hash matches); a refusal creates nothing; a resume is exact or refused.

Also the environment edges of the CLI: a full stdout, a deleted working directory, and flags
that accept exactly the range their help states.
"""

import json
import os
import subprocess
import sys

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from conftest import PAPER, run_cli

from quad_ctrl.cli import main
from quad_ctrl.cli.exits import EXIT_IO
from quad_ctrl.cli.parser import _byte_size
from quad_ctrl.locking import LOCK_NAME
from quad_ctrl.outputs import MANIFEST, OutputDir

SHORT = PAPER.read_text().replace("duration = 10.0", "duration = 0.2")
SWEEP = (
    'name = "t"\nbase = "{base}"\nseed = 1\nruns = 4\nchunk = 2\nduration = 0.1\n'
    'controllers = ["hinf"]\n[[parameters]]\nkey = "plant.inertia_scale"\n'
    'dist = "uniform"\nlow = 1.0\nhigh = 1.2\n'
)


@pytest.fixture
def short(tmp_path):
    p = tmp_path / "short.toml"
    p.write_text(SHORT)
    return p


@pytest.fixture
def sweep_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SWEEP.format(base=PAPER))
    return p


def _listing(d):
    return {
        p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()
    }


def test_lock_recovery_never_deletes_outside_the_output_folder(short, tmp_path, capsys):
    """A lock journal naming a folder elsewhere (forged, or a killed run's) deletes nothing there."""
    dead = "00112233aabbccdd"
    mine = tmp_path / "mine"
    mine.mkdir()
    victim = mine / f".thesis.{dead}.partial.txt"  # carries the dead marker, and is the user's
    victim.write_text("chapter 3")
    d = tmp_path / "d"
    d.mkdir()
    (d / LOCK_NAME).write_text(f"quad_ctrl lock\npid 999999\nmarker {dead}\ntmpdir {mine}\n")
    (d / f".hinf.{dead}.partial.csv").write_text("half")  # inside: the killed run's, removed
    assert main(["run", str(short), "--out", str(d), "--force"]) == 0
    assert victim.read_text() == "chapter 3"
    assert "left for you to remove" in capsys.readouterr().err
    assert not (d / f".hinf.{dead}.partial.csv").exists()
    # a listed sub-folder that became a symlink to elsewhere is not searched through either
    (mine / f".fig.{dead}.partial.png").write_text("mine too")
    m = json.loads((d / MANIFEST).read_text())
    m["dirs"] = ["figures"]
    (d / MANIFEST).write_text(json.dumps(m))
    (d / "figures").symlink_to(mine)
    (d / LOCK_NAME).write_text(f"quad_ctrl lock\npid 999999\nmarker {dead}\n")
    main(["run", str(short), "--out", str(d), "--force"])
    assert (mine / f".fig.{dead}.partial.png").read_text() == "mine too"


def test_recording_elsewhere_is_staged_inside_the_output_folder(tmp_path):
    """On one file system the --rrd temporary lives in --out: a kill leaves nothing outside."""
    with OutputDir(tmp_path / "o") as od:
        tmp = od.stage_external(tmp_path / "rec" / "x.rrd", "--rrd")
        assert tmp.parent == od.path and tmp.suffix == ".rrd"
        tmp.write_bytes(b"recording")
        od.commit()
    assert (tmp_path / "rec" / "x.rrd").read_bytes() == b"recording"
    assert sorted(p.name for p in (tmp_path / "rec").iterdir()) == ["x.rrd"]


def test_a_run_never_replaces_a_sweeps_summary_without_force(short, sweep_file, tmp_path, capsys):
    d = tmp_path / "d"
    assert main(["sweep", str(sweep_file), "--out", str(d)]) == 0
    before = _listing(d)
    assert main(["run", str(short), "--out", str(d)]) == 2
    assert "another command's output" in capsys.readouterr().err
    assert _listing(d) == before  # the refusal created nothing
    assert main(["run", str(short), "--out", str(d), "--force"]) == 0  # asked for: replaced
    assert "runs" in json.loads((d / "summary.json").read_text())  # the run's summary now


def test_a_sweep_never_replaces_a_runs_summary_without_force(short, sweep_file, tmp_path, capsys):
    d = tmp_path / "d"
    assert main(["run", str(short), "--out", str(d)]) == 0
    before = _listing(d)
    assert main(["sweep", str(sweep_file), "--out", str(d)]) == 2
    assert "summary.json (written by run)" in capsys.readouterr().err
    assert _listing(d) == before


def test_an_edited_output_is_never_overwritten_or_deleted(short, tmp_path, capsys):
    d = tmp_path / "d"
    assert main(["run", str(short), "--out", str(d)]) == 0
    (d / "hinf.csv").write_text("my own edits\n")
    for extra in ([], ["--force"]):
        assert main(["run", str(short), "--out", str(d), *extra]) == 2
        assert "changed since quad-ctrl wrote it" in capsys.readouterr().err
        assert (d / "hinf.csv").read_text() == "my own edits\n"
    # a stale output of this command (not written again) is removed only if still unedited
    (d / "composite.csv").write_text("edited too\n")
    (d / "hinf.csv").unlink()
    assert main(["run", str(short), "--out", str(d), "--controller", "hinf"]) == 0
    assert (d / "composite.csv").read_text() == "edited too\n"
    assert "composite.csv" not in json.loads((d / MANIFEST).read_text())["files"]


def _edit_values(chunk):
    t = pq.read_table(chunk)
    i = t.schema.get_field_index("iae")
    t = t.set_column(i, "iae", pa.array([123.0] * t.num_rows))
    pq.write_table(t, chunk)


def test_resume_refuses_a_chunk_whose_values_were_edited(sweep_file, tmp_path, capsys):
    d = tmp_path / "d"
    assert main(["sweep", str(sweep_file), "--out", str(d)]) == 0
    chunk = d / ".chunks" / "chunk-hinf-00000002.parquet"
    _edit_values(chunk)  # same schema, same runs and parameters: only the values differ
    edited = chunk.read_bytes()
    table = (d / "runs.parquet").read_bytes()
    for extra in (["--resume"], []):
        assert main(["sweep", str(sweep_file), "--out", str(d), *extra]) == 2
        err = capsys.readouterr().err
        assert "chunk-hinf-00000002.parquet changed since quad-ctrl wrote it" in err
        assert chunk.read_bytes() == edited and (d / "runs.parquet").read_bytes() == table


def test_a_sweep_listing_a_controller_twice_is_refused_before_any_run(tmp_path, capsys):
    s = tmp_path / "s.toml"
    s.write_text(SWEEP.format(base=PAPER).replace('["hinf"]', '["hinf", "hinf"]'))
    d = tmp_path / "d"
    assert main(["sweep", str(s), "--out", str(d)]) == 2
    assert "hinf is listed twice" in capsys.readouterr().err
    assert not d.exists()


@pytest.mark.parametrize(
    ("text", "ok"),
    [("64M", True), ("63M", False), ("1P", True), ("1PiB", True), ("1024T", True),
     ("1.01P", False), ("2P", False), ("4G", True)],
)  # fmt: skip
def test_max_memory_accepts_exactly_its_help_range(text, ok):
    """--help says 64M-1P: both ends accepted, one step past either refused."""
    import argparse

    if ok:
        assert 64 * 2**20 <= _byte_size(text) <= 2**50
    else:
        with pytest.raises(argparse.ArgumentTypeError, match="64M-1P"):
            _byte_size(text)


def test_a_disk_that_fills_while_the_outputs_are_written_is_one_line_exit_74_and_no_folder(
    tmp_path, capsys, monkeypatch
):
    """The free-space check passed, then the disk filled: one line, exit 74, nothing kept
    (it was a traceback and exit 1)."""
    import errno

    from quad_ctrl.outputs import staging

    real = staging._StagingMixin.stage_text

    def full(self, name, text):
        path = real(self, name, text)  # the temporary is made, as a real write would
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    short = tmp_path / "short.toml"
    short.write_text(PAPER.read_text().replace("duration = 10.0", "duration = 0.05"))
    monkeypatch.setattr(staging._StagingMixin, "stage_text", full)
    out = tmp_path / "o"
    assert main(["run", str(short), "--out", str(out)]) == EXIT_IO == 74
    err = capsys.readouterr().err
    assert "no space left on the device" in err and "nothing was kept" in err
    errors = [line for line in err.splitlines() if line.startswith("quad-ctrl: error:")]
    assert "Traceback" not in err and len(errors) == 1
    assert not out.exists()  # rolled back: no folder, no lock, no temporary
    # any other OSError is not the machine's: it stays an exception (a bug shows its traceback)
    monkeypatch.setattr(
        staging._StagingMixin,
        "stage_text",
        lambda self, n, t: (_ for _ in ()).throw(OSError(errno.EBADF, "Bad file descriptor")),
    )
    with pytest.raises(OSError, match="Bad file descriptor"):
        main(["run", str(short), "--out", str(tmp_path / "o2")])


@pytest.mark.slow
def test_a_full_stdout_is_one_line_and_exit_74():
    with open("/dev/full", "w") as full:
        r = run_cli(
            [sys.executable, "-m", "quad_ctrl.cli", "list", "--json"],
            stdout=full,
            stderr=subprocess.PIPE,
            env={**os.environ, "MUJOCO_GL": "egl"},
        )
    assert r.returncode == EXIT_IO == 74
    assert r.stderr.strip().splitlines() == [
        "quad-ctrl: error: cannot write to stdout: no space left on the device"
    ]


@pytest.mark.slow
def test_a_deleted_working_directory_is_one_line_and_exit_74(tmp_path):
    gone = tmp_path / "gone"
    script = f'cd "{gone}" && rmdir "{gone}" && exec "{sys.executable}" -m quad_ctrl.cli '
    for args in ("validate paper", f"run paper --out {tmp_path / 'o'}"):
        gone.mkdir()
        r = run_cli(["sh", "-c", script + args], env={**os.environ, "MUJOCO_GL": "egl"})
        assert r.returncode == 74, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "working directory is gone" in r.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_a_closed_stdout_is_one_line_and_exit_74(tmp_path):
    """``quad-ctrl list >&-``: no traceback, and no file opened later takes descriptor 1."""
    r = run_cli(
        ["sh", "-c", f'exec "{sys.executable}" -m quad_ctrl.cli list >&-'],
        env={**os.environ, "MUJOCO_GL": "egl"},
    )
    assert r.returncode == 74
    assert r.stderr.strip().splitlines() == [
        "quad-ctrl: error: cannot write to stdout: it is closed"
    ]


@pytest.mark.slow
def test_a_lost_stderr_never_changes_the_exit_code_nor_moves_errors_to_stdout(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nseed = -1\n')
    cmd = [sys.executable, "-m", "quad_ctrl.cli", "validate", str(bad)]
    env = {**os.environ, "MUJOCO_GL": "egl"}
    with open("/dev/full", "w") as full:  # stderr full: the bad input is still exit 2
        r = run_cli(cmd, stdout=subprocess.PIPE, stderr=full, env=env)
    assert r.returncode == 2 and r.stdout == ""
    # stderr closed (2>&-): the errors go nowhere, never into stdout
    r = run_cli(
        cmd,
        capture_output=False,
        stdout=subprocess.PIPE,
        stderr=None,
        env=env,
        pass_fds=(),
        close_fds=True,
        preexec_fn=lambda: os.close(2),
    )
    assert r.returncode == 2 and r.stdout == ""
