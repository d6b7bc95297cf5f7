"""Sweeps on a Dask scheduler refuse what they cannot mean: no address, no workers, dead workers.

Every scheduler here is started by the test on the loopback interface (127.0.0.1).
"""

import os
import subprocess
import sys
import threading
import time

import pytest
from conftest import PAPER, ROOT, finish

from quad_ctrl.cli import main

distributed = pytest.importorskip("distributed")


def _sweep_file(tmp_path, *, runs: int, chunk: int, duration: float):
    p = tmp_path / "s.toml"
    p.write_text(
        f'name = "t"\nbase = "{PAPER}"\nseed = 1\nruns = {runs}\nchunk = {chunk}\n'
        f'duration = {duration}\ncontrollers = ["hinf"]\n[[parameters]]\n'
        'key = "plant.inertia_scale"\ndist = "uniform"\nlow = 1.0\nhigh = 1.2\n'
    )
    return p


@pytest.fixture
def empty_scheduler():
    """A Dask scheduler on 127.0.0.1 with no workers (its dashboard on a free loopback port)."""
    with distributed.LocalCluster(
        n_workers=0, host="127.0.0.1", dashboard_address="127.0.0.1:0", processes=True
    ) as cluster:
        yield cluster.scheduler_address


def test_an_empty_scheduler_address_is_refused_before_anything_is_made(tmp_path, capsys):
    out = tmp_path / "o"
    p = _sweep_file(tmp_path, runs=2, chunk=2, duration=0.05)
    assert main(["sweep", str(p), "--out", str(out), "--scheduler", ""]) == 2
    err = capsys.readouterr().err
    assert "--scheduler '': empty address" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("value", ["0", "-1", "nan", "3601", "x"])
def test_the_worker_wait_is_a_number_of_seconds_in_its_stated_range(tmp_path, capsys, value):
    p = _sweep_file(tmp_path, runs=2, chunk=2, duration=0.05)
    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(p), "--scheduler", "local", "--worker-wait", value])
    assert exc.value.code == 2
    assert "--worker-wait must be" in capsys.readouterr().err


@pytest.mark.slow
def test_a_scheduler_without_workers_is_reported_at_once_and_given_up_after_the_wait(
    tmp_path, capsys, empty_scheduler
):
    p = _sweep_file(tmp_path, runs=2, chunk=2, duration=0.05)
    out = tmp_path / "o"
    t0 = time.monotonic()
    code = main(["sweep", str(p), "--out", str(out), "--scheduler", empty_scheduler,
                 "--worker-wait", "2"])  # fmt: skip
    elapsed = time.monotonic() - t0
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    note = err.index(f"the Dask scheduler {empty_scheduler} has no workers (1 chunk(s) waiting)")
    refusal = err.index(f"--scheduler {empty_scheduler}: no Dask worker for 2 s (--worker-wait)")
    assert note < refusal
    # waited the stated time, then gave up (the upper bound only tells "gave up" from "waited
    # for ever": generous, the machine may be loaded)
    assert 2.0 <= elapsed < 600.0
    assert not list(out.glob(".chunks/*.parquet"))


WORKER = """
import asyncio
import sys

from distributed import Worker


async def main():
    async with Worker(sys.argv[1], nthreads=1) as worker:
        await worker.finished()


asyncio.run(main())
"""


@pytest.mark.slow
def test_when_the_only_worker_dies_the_sweep_says_so_and_can_be_resumed(
    tmp_path, capsys, empty_scheduler
):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
    proc = subprocess.Popen([sys.executable, "-c", WORKER, empty_scheduler], env=env)
    try:
        with distributed.Client(empty_scheduler, set_as_default=False) as c:
            c.wait_for_workers(1, timeout=600)  # generous: a fresh worker under load
        p = _sweep_file(tmp_path, runs=6, chunk=1, duration=2.0)
        out = tmp_path / "o"

        def kill_after_the_first_chunk():
            while not list(out.glob(".chunks/*.parquet")) and proc.poll() is None:
                time.sleep(0.01)
            proc.kill()

        killer = threading.Thread(target=kill_after_the_first_chunk, daemon=True)
        killer.start()
        code = main(["sweep", str(p), "--out", str(out), "--scheduler", empty_scheduler,
                     "--worker-wait", "2"])  # fmt: skip
        killer.join(timeout=60)
    finally:
        proc.kill()
        finish(proc)
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert f"the Dask scheduler {empty_scheduler} has no workers" in err
    assert "no Dask worker for 2 s (--worker-wait)" in err
    finished = list(out.glob(".chunks/*.parquet"))
    assert 1 <= len(finished) < 6
    # the advice holds: --resume finishes the sweep here, keeping the chunks done on Dask
    assert main(["sweep", str(p), "--out", str(out), "--resume"]) == 0
    assert (out / "runs.parquet").is_file()
