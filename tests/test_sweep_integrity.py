"""Sweep integrity: changed sweeps, damaged chunks, kills at random points."""

import os
import random
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq
import pytest
from conftest import PAPER, finish, run_cli, wait_until

from quad_ctrl import ConfigError
from quad_ctrl.cli import main
from quad_ctrl.studies.sweep.schema import load_sweep

TINY = """
name = "tiny"
base = "{base}"
seed = 3
runs = 6
chunk = 2
duration = 0.2
controllers = ["hinf"]
[[parameters]]
key = "plant.inertia_scale"
dist = "uniform"
low = 1.0
high = 1.5
[[parameters]]
key = "initial.attitude"
dist = "so3_uniform"
"""


def _write(path, **edits):
    text = TINY.format(base=PAPER)
    for old, new in edits.items():
        assert old in text
        text = text.replace(old, new)
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted table of the tiny sweep."""
    d = tmp_path_factory.mktemp("ref")
    sweep = _write(d / "s.toml")
    assert main(["sweep", str(sweep), "--out", str(d / "o")]) == 0
    return pq.read_table(d / "o" / "runs.parquet")


@pytest.mark.parametrize(
    ("old", "new", "named"),
    [
        ("seed = 3", "seed = 4", "seed 3 -> 4"),
        ("chunk = 2", "chunk = 3", "chunk 2 -> 3"),
        ("runs = 6", "runs = 8", "runs 6 -> 8"),
        ('controllers = ["hinf"]', 'controllers = ["composite"]', "controllers"),
        ("high = 1.5", "high = 1.6", "sweep_file"),
    ],
)
@pytest.mark.slow
def test_resume_of_a_changed_sweep_is_refused_naming_what_changed(
    tmp_path, capsys, reference, old, new, named
):
    out = tmp_path / "o"
    s = _write(tmp_path / "s.toml")
    assert main(["sweep", str(s), "--out", str(out)]) == 0
    capsys.readouterr()
    _write(s, **{old: new})
    before = pq.read_table(out / "runs.parquet")
    assert main(["sweep", str(s), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert named in err and "different sweep" in err and "Traceback" not in err
    assert pq.read_table(out / "runs.parquet").equals(before)  # nothing was mixed in
    # without --resume it starts over: exactly the new sweep's rows, none of the old
    assert main(["sweep", str(s), "--out", str(out)]) == 0
    t = pq.read_table(out / "runs.parquet").to_pydict()
    sweep = load_sweep(s)
    n = sweep.file.runs
    labels = list(sweep.file.controllers)
    assert len(t["run"]) == n * len(labels)
    assert len(set(zip(t["run"], t["controller"], strict=True))) == n * len(labels)
    assert sorted((out / ".chunks").iterdir()) == sorted(
        out / ".chunks" / f"chunk-{lab}-{c0:08d}.parquet"
        for lab in labels
        for c0 in range(0, n, sweep.file.chunk)
    )


@pytest.mark.parametrize("damage", ["truncated", "garbage", "empty", "wrong_rows", "missing"])
@pytest.mark.slow
def test_damaged_chunks_are_redone_on_resume(tmp_path, capsys, reference, damage):
    out = tmp_path / "o"
    s = _write(tmp_path / "s.toml")
    assert main(["sweep", str(s), "--out", str(out)]) == 0
    chunk = out / ".chunks" / "chunk-hinf-00000002.parquet"
    other = out / ".chunks" / "chunk-hinf-00000004.parquet"
    blob = chunk.read_bytes()
    if damage == "truncated":
        chunk.write_bytes(blob[: len(blob) // 2])
    elif damage == "garbage":
        chunk.write_bytes(os.urandom(len(blob)))
    elif damage == "empty":
        chunk.write_bytes(b"")
    elif damage == "wrong_rows":
        chunk.write_bytes(other.read_bytes())  # readable, right schema, the wrong runs
    else:
        chunk.unlink()
    (out / "runs.parquet").unlink()
    assert main(["sweep", str(s), "--out", str(out), "--resume"]) == 0
    assert "Traceback" not in capsys.readouterr().err
    assert pq.read_table(out / "runs.parquet").equals(reference)


@pytest.mark.slow
def test_sweep_killed_at_random_points_resumes_to_the_exact_table(tmp_path):
    """kill -9 at seeded random moments, resume each time: the table is the uninterrupted one."""
    rng = random.Random(14)
    out = tmp_path / "o"
    s = _write(tmp_path / "s.toml", **{"chunk = 2": "chunk = 1"})
    cmd = [sys.executable, "-m", "quad_ctrl.cli", "sweep", str(s), "--out", str(out)]
    chunks = out / ".chunks"
    kills = 0
    for attempt in range(4):
        argv = cmd + (["--resume"] if attempt else [])
        proc = subprocess.Popen(
            argv,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            env={**os.environ, "MUJOCO_GL": "egl"},
        )
        have = len(list(chunks.glob("chunk-*.parquet"))) if chunks.exists() else 0
        target = have + rng.randint(0, 2)  # kill after 0-2 more chunks, then a random delay
        wait_until(
            lambda proc=proc, target=target: (
                proc.poll() is not None
                or (chunks.exists() and len(list(chunks.glob("chunk-*.parquet"))) >= target)
            ),
            f"{target} chunk(s) or the sweep's end",
        )
        time.sleep(rng.uniform(0.0, 0.4))  # a seeded moment: any moment must resume exactly
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            kills += 1
        finish(proc)
        if proc.returncode == 0:
            break
    assert kills >= 1
    r = run_cli([*cmd, "--resume"], env={**os.environ, "MUJOCO_GL": "egl"})
    assert r.returncode == 0, r.stderr
    t = pq.read_table(out / "runs.parquet")
    assert t.num_rows == 6 and len(set(t.column("run").to_pylist())) == 6
    assert main(["sweep", str(s), "--out", str(tmp_path / "clean")]) == 0
    assert t.equals(pq.read_table(tmp_path / "clean" / "runs.parquet"))  # row by row
    assert not [p for p in out.rglob("*") if ".partial" in p.name]


def test_grid_products_are_counted_before_materialising(tmp_path, monkeypatch):
    import quad_ctrl.studies.sweep.schema as schema

    grid = "\n".join(
        f'[[parameters]]\nkey = "{k}"\ndist = "grid"\nvalues = [{", ".join(["1.0"] * 1000)}]'
        for k in ("plant.inertia_scale[0]", "plant.inertia_scale[1]", "plant.inertia_scale[2]")
    )
    p = tmp_path / "g.toml"
    p.write_text(f'name = "g"\nbase = "{PAPER}"\nseed = 1\nruns = 1\n{grid}\n')
    assert p.stat().st_size < 30_000
    drawn = []
    monkeypatch.setattr(schema, "draw", lambda *a, **k: drawn.append(a) or [])
    with pytest.raises(ConfigError, match=r"1000 x 1000 x 1000 = 1e\+09 runs"):
        load_sweep(p)
    assert drawn == []  # refused from the sizes, nothing drawn


def test_a_sweep_with_every_run_invalid_exits_2(tmp_path, capsys):
    p = _write(tmp_path / "d.toml", **{"duration = 0.2": "duration = 1e9"})
    assert main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 2
    assert "duration" in capsys.readouterr().err
    p = _write(tmp_path / "i.toml", **{"low = 1.0\nhigh = 1.5": "low = -2.0\nhigh = -1.0"})
    assert main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 2
    assert "invalid parameters" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_sweep_memory_estimate_is_capped(tmp_path, capsys):
    p = _write(tmp_path / "m.toml", **{"runs = 6": "runs = 1000000"})
    assert main(["sweep", str(p), "--out", str(tmp_path / "o"), "--max-memory", "64M"]) == 2
    err = capsys.readouterr().err
    assert "needs about" in err and "64 MiB" in err and "--max-memory" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_force_on_a_sweep_never_touches_foreign_chunks_or_figures(tmp_path, capsys, monkeypatch):
    import quad_ctrl.studies.sweep.run as sweep_run

    s = _write(tmp_path / "s.toml")
    d = tmp_path / "d"
    (d / ".chunks").mkdir(parents=True)
    (d / ".chunks" / "mine.parquet").write_bytes(b"my own parquet")
    (d / ".chunks" / "chunk-hinf-00000000.parquet").write_bytes(b"looks like a chunk")
    assert main(["sweep", str(s), "--out", str(d)]) == 2  # foreign files: --force needed
    assert main(["sweep", str(s), "--out", str(d), "--force"]) == 2  # a chunk name is taken
    assert "chunk-hinf-00000000.parquet" in capsys.readouterr().err
    (d / ".chunks" / "chunk-hinf-00000000.parquet").unlink()
    (d / "figures").mkdir()
    (d / "figures" / "metrics.png").write_bytes(b"my figure")
    chunks_run = []
    with monkeypatch.context() as m:
        m.setattr(sweep_run, "_run_chunk", lambda *a, **k: chunks_run.append(a))
        assert main(["sweep", str(s), "--out", str(d), "--force"]) == 2
    assert chunks_run == []  # refused before any run
    assert (d / "figures" / "metrics.png").read_bytes() == b"my figure"
    (d / "figures" / "metrics.png").unlink()
    assert main(["sweep", str(s), "--out", str(d), "--force"]) == 0
    assert main(["sweep", str(s), "--out", str(d), "--force"]) == 0  # starts over: ours only
    assert (d / ".chunks" / "mine.parquet").read_bytes() == b"my own parquet"
    assert pq.read_table(d / "runs.parquet").num_rows == 6
