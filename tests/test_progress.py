"""Progress reports: a tqdm bar on a terminal, plain timed lines through a pipe, none with --quiet."""

import fcntl
import io
import os
import re
import select
import struct
import subprocess
import sys
import termios
import time

import pytest
from conftest import finish, run_cli, scenario_text, wait_until

from quad_ctrl import progress as progress_mod
from quad_ctrl.cli import main
from quad_ctrl.progress import format_duration, progress, set_quiet

LINE = re.compile(
    r"^quad-ctrl: (?P<desc>[\w ]+): (?P<done>\d+)/(?P<total>\d+) (?P<unit>\w+) \((?P<pct>\d+)%\), "
    r"(?P<rate>[0-9.e+-]+) (?P=unit)/s, "
    r"(?:elapsed (?P<elapsed>[\d:]+), left (?P<left>[\d:]+|\?)|done in (?P<took>[\d:]+))$"
)

# a child process: 30 items of 20 ms each, plain lines every 50 ms
CHILD = """
import sys, time
from quad_ctrl.progress import progress
with progress(30, "demo", "item", interval={interval}) as bar:
    for _ in range(30):
        time.sleep(0.02)
        bar.update()
print("finished", flush=True)
"""


def seconds(text):
    parts = [int(p) for p in text.split(":")]
    return sum(v * 60**i for i, v in enumerate(reversed(parts)))


@pytest.fixture(autouse=True)
def _loud():
    set_quiet(False)
    yield
    set_quiet(False)


def test_format_duration():
    assert format_duration(0) == "0:00"
    assert format_duration(65.4) == "1:05"
    assert format_duration(3723) == "1:02:03"
    assert format_duration(float("nan")) == "?" and format_duration(float("inf")) == "?"


@pytest.mark.slow
def test_pipe_gets_plain_lines_with_done_total_rate_and_time_left():
    proc = run_cli([sys.executable, "-c", CHILD.format(interval=0.05)])
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "finished\n"
    lines = proc.stderr.splitlines()
    assert len(lines) >= 3, proc.stderr  # ~0.6 s of work at one line per 0.05 s
    parsed = [LINE.match(ln) for ln in lines]
    assert all(parsed), proc.stderr
    assert "\r" not in proc.stderr and "\x1b" not in proc.stderr  # no terminal control codes
    done = [int(m["done"]) for m in parsed]
    assert done == sorted(done) and all(int(m["total"]) == 30 for m in parsed)
    for m in parsed[:-1]:
        assert m["took"] is None and m["left"] is not None
        d, rate = int(m["done"]), float(m["rate"])
        assert rate <= 1 / 0.02 * 1.05  # never faster than the 20 ms sleeps allow
        assert int(m["pct"]) == round(100 * d / 30)
        if d and m["left"] != "?":  # time left = remaining items / rate, to the printed second
            assert abs(seconds(m["left"]) - (30 - d) / rate) <= 1.0
    last = parsed[-1]
    assert last["took"] is not None and last["done"] == "30" and last["pct"] == "100"


def test_a_line_also_while_no_item_finishes():
    out = io.StringIO()
    with progress(4, "slow", "chunk", stream=out, interval=0.02) as bar:
        wait_until(lambda: len(out.getvalue().splitlines()) >= 2, "two lines before any item")
        lines_before = out.getvalue().splitlines()
        bar.update(4)
    assert len(lines_before) >= 2
    assert all(LINE.match(ln)["done"] == "0" for ln in lines_before)
    assert all(LINE.match(ln)["left"] == "?" for ln in lines_before)  # no rate yet
    last = LINE.match(out.getvalue().splitlines()[-1])
    assert last["took"] is not None and last["done"] == "4"


def test_short_work_prints_nothing_and_threads_stop():
    out = io.StringIO()
    with progress(3, "quick", stream=out, interval=60) as bar:
        bar.update(3)
    assert out.getvalue() == ""
    assert bar._ticker is not None
    wait_until(lambda: not bar._ticker.is_alive(), "the ticker thread to end")


def test_a_dropped_unclosed_report_stops_printing():
    import gc

    out = io.StringIO()
    bar = progress(5, "dropped", stream=out, interval=0.01)
    ticker = bar._ticker
    wait_until(lambda: out.getvalue(), "a first line")
    del bar
    gc.collect()
    wait_until(lambda: not ticker.is_alive(), "the dropped report's ticker thread to end")
    n = len(out.getvalue().splitlines())
    time.sleep(0.05)  # 5 intervals: a live ticker would print again (no pass depends on speed)
    assert n >= 1 and len(out.getvalue().splitlines()) == n


def test_exception_stops_lines_without_a_done_line():
    out = io.StringIO()
    bar = progress(5, "boom", stream=out, interval=0.01)

    def work():
        with bar:
            wait_until(lambda: out.getvalue(), "a first line")
            raise RuntimeError

    with pytest.raises(RuntimeError):
        work()
    n = len(out.getvalue().splitlines())
    assert n >= 1 and "done in" not in out.getvalue()
    wait_until(lambda: not bar._ticker.is_alive(), "the ticker thread to end")
    assert len(out.getvalue().splitlines()) == n


def test_quiet_and_disabled_print_nothing():
    out = io.StringIO()
    set_quiet(True)
    with progress(2, "q", stream=out, interval=0.01) as bar:
        time.sleep(0.05)
        bar.update(2)
    assert bar.mode == "quiet" and out.getvalue() == ""
    set_quiet(False)
    with progress(2, "q", stream=out, interval=0.01, enabled=False) as bar:
        time.sleep(0.05)
        bar.update(2)
    assert bar.mode == "quiet" and out.getvalue() == "" and bar.done == 2


def test_interval_from_environment(monkeypatch):
    monkeypatch.setenv("QUAD_CTRL_PROGRESS_INTERVAL", "0.25")
    assert progress_mod._interval() == 0.25
    monkeypatch.setenv("QUAD_CTRL_PROGRESS_INTERVAL", "nope")
    assert progress_mod._interval() == progress_mod.DEFAULT_INTERVAL_S
    progress_mod.set_interval(2.0)
    try:
        assert progress_mod._interval() == 2.0
    finally:
        progress_mod.set_interval(None)
    with pytest.raises(ValueError, match="positive"):
        progress_mod.set_interval(0)


@pytest.mark.slow
@pytest.mark.parametrize("columns", [100, 0], ids=["sized", "unsized"])
def test_terminal_gets_a_tqdm_bar(columns):
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, columns, 0, 0))
    try:
        proc = subprocess.Popen(
            [sys.executable, "-c", CHILD.format(interval=0.05)],
            stdout=subprocess.PIPE,
            stderr=slave,
            text=True,
        )
        os.close(slave)
        chunks = []
        deadline = time.monotonic() + 600  # generous: only ends a read of a child that hangs
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 0.5)
            if ready:
                try:
                    data = os.read(master, 4096)
                except OSError:  # the child closed the terminal
                    break
                if not data:
                    break
                chunks.append(data)
            elif proc.poll() is not None:
                break
        stdout, _ = finish(proc)
        assert proc.returncode == 0
        assert stdout == "finished\n"
    finally:
        os.close(master)
    tty = b"".join(chunks).decode(errors="replace")
    assert "demo:" in tty and "item" in tty and "\r" in tty  # redrawn in place
    assert re.search(r"\d+%\|", tty)  # tqdm's bar: percentage then the bar
    assert "30/30" in tty
    assert "quad-ctrl: demo:" not in tty  # no plain lines on a terminal


def _video_run(tmp_path, before, after):
    sc = tmp_path / "s.toml"
    sc.write_text(
        scenario_text(
            controllers="[controllers.hinf]\na = 2.0\nb = 2.0\ninertia_nominal = [0.004, 0.004, 0.0084]",
            duration=0.2,
        )
    )
    args = [*before, "run", str(sc), "--out", str(tmp_path / "o"), "--video"]
    args += [str(tmp_path / "v.gif"), "--fps", "30", "--size", "32x32", *after]
    return main(args)


@pytest.mark.parametrize(
    ("before", "after", "lines"),
    [([], [], True), (["--quiet"], [], False), ([], ["--quiet"], False), (["-q"], [], False)],
    ids=["loud", "quiet-before", "quiet-after", "q"],
)
def test_cli_video_reports_progress_unless_quiet(
    tmp_path, capsys, monkeypatch, before, after, lines
):
    monkeypatch.setenv("QUAD_CTRL_PROGRESS_INTERVAL", "0.0005")
    assert _video_run(tmp_path, before, after) == 0
    err = capsys.readouterr().err
    render = [ln for ln in err.splitlines() if ln.startswith("quad-ctrl: render:")]
    if lines:
        assert render and all(LINE.match(ln) for ln in render), err
        assert render[-1].startswith("quad-ctrl: render: 6/6 frame (100%)")  # 0.2 s x 30 fps
    else:
        assert render == [], err
    assert not progress_mod.is_quiet()  # main restores the process-wide setting
