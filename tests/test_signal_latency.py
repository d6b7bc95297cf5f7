"""Signals act within a bound on every command and phase of ``quad-ctrl`` (a real process).

Parametrised over the CLI's subcommands as the argument parser lists them, so a command added
later fails here until it has its cases. Each case starts ``python -m quad_ctrl.cli``, waits
for a file that marks the phase (the folder lock for stepping, a staged ``.partial.mp4`` for
rendering, ...), sends the signal, and measures the time to exit. The process must end with
130 (SIGINT) or 143 (SIGTERM), print no traceback, release its lock and leave no temporary.

The promise is < 1 s (README "Reliability"; measured figures in the issue notes); the bound
asserted here is 5 s so that a loaded machine does not make the suite flaky. Each measured
latency is recorded as a test property (``latency_s``) and printed.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import PAPER, finish, scenario_text

from quad_ctrl.cli.parser import _parser

BOUND_S = 5.0  # generous: the promise is 1 s, the machine may be loaded
SCENARIO = PAPER.read_text().replace("duration = 10.0", "duration = 3.0")
SWEEP = (
    'name = "t"\nbase = "{base}"\nseed = 1\nruns = 64\nchunk = 8\nduration = 2.0\n'
    'controllers = ["hinf"]\n[[parameters]]\nkey = "plant.inertia_scale"\n'
    'dist = "uniform"\nlow = 1.0\nhigh = 1.2\n'
)
TUNE = (
    'name = "t"\nbase = "{base}"\ncontroller = "hinf"\nseed = 1\n'
    "[parameters.a]\nlow = 1.0\nhigh = 4.0\n[draws]\nn_train = 16\nn_test = 4\n"
    '[[draws.parameters]]\nkey = "plant.inertia_scale"\ndist = "uniform"\nlow = 1.0\n'
    'high = 1.2\n[objective]\nmetric = "iae"\n[search]\npopulation = 4\ngenerations = 50\n'
)
PLUGIN = """
import os, time
from quad_ctrl import Controller, ControllerParams

class P(ControllerParams):
    pass

class Sleeper(Controller):
    Params = P
    def reset(self):
        pass
    def compute(self, obs):
        open(os.environ["QC_TEST_FLAG"], "w").close()
        time.sleep(1000)

class OtherThread(Controller):
    # sleeps in compute while a thread of its own receives the SIGTERM (thread-directed)
    Params = P
    def reset(self):
        pass
    def compute(self, obs):
        import signal, threading
        def hit():
            open(os.environ["QC_TEST_FLAG"], "w").close()
            signal.pthread_kill(threading.get_ident(), signal.SIGTERM)
        threading.Timer(0.2, hit).start()
        time.sleep(1000)

class Spinner(Controller):
    Params = P
    def reset(self):
        pass
    def compute(self, obs):
        open(os.environ["QC_TEST_FLAG"], "w").close()
        while True:
            pass
"""
HANGING_IMPORT = (
    'import os, time\nopen(os.environ["QC_TEST_FLAG"], "w").close()\ntime.sleep(1000)\n'
)
PLUGIN_SCENARIO = scenario_text(
    controllers='[controllers.s]\ncontroller = "{name}"',
    duration=2.0, seed=0, name="stuck", period=0.002,
)  # fmt: skip


def _subcommands() -> list[str]:
    import argparse

    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sorted(sub.choices)


def _dist(site: Path, name: str, entry_points: str) -> None:
    d = site / f"{name}-0.1.dist-info"
    d.mkdir(parents=True)
    (d / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (d / "entry_points.txt").write_text(entry_points)


class _SilentServer:
    """A loopback TCP port that accepts and never answers (a scheduler probe waits on it)."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.port = self.sock.getsockname()[1]
        self.accepted = threading.Event()
        self.conns: list[socket.socket] = []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            self.accepted.set()

    def close(self) -> None:
        self.sock.close()
        for c in self.conns:
            c.close()


def _case(cmd: str, phase: str, tmp: Path) -> tuple[list[str], object, dict[str, str]]:
    """(arguments, trigger, extra environment) of one case; trigger: a glob, a delay or Event."""
    sc = tmp / "sc.toml"
    sc.write_text(SCENARIO)
    out = tmp / "o"
    env: dict[str, str] = {}
    if phase == "start-up":
        args = {
            "run": ["run", str(sc), "--out", str(out)],
            "sweep": ["sweep", str(tmp / "s.toml"), "--out", str(out)],
            "tune": ["tune", str(tmp / "t.toml"), "--out", str(out)],
            "analyze": ["analyze", str(sc), "--out", str(out)],
            "plot": ["plot", str(tmp / "r")],
            "list": ["list", "--json"],
            "validate": ["validate", str(sc)],
            "bench": ["bench", "--repeats", "1", "--duration", "1"],
            "report": ["report", str(tmp / "rep.toml"), "--out", str(out)],
            "compare": ["compare", str(tmp / "r"), "--out", str(out)],
        }[cmd]
        (tmp / "rep.toml").write_text(REPORT.format(sc=sc))
        (tmp / "s.toml").write_text(SWEEP.format(base=PAPER))
        (tmp / "t.toml").write_text(TUNE.format(base=sc))
        return args, 0.25, env
    if cmd == "run":
        if phase.startswith("plugin"):
            site = tmp / "site"
            site.mkdir()
            (site / "stuck_qc.py").write_text(PLUGIN)
            _dist(site, "stuck_qc", "[quad_ctrl.controllers]\nsleeper = stuck_qc:Sleeper\n"
                  "spinner = stuck_qc:Spinner\nother = stuck_qc:OtherThread\n")  # fmt: skip
            name = {"plugin compute sleeping": "sleeper", "plugin compute spinning": "spinner"}
            (tmp / "p.toml").write_text(PLUGIN_SCENARIO.format(name=name.get(phase, "other")))
            env = {"PYTHONPATH": f"{site}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
            trigger = "self" if phase.endswith("another thread") else "flag"
            return ["run", str(tmp / "p.toml"), "--out", str(out)], trigger, env
        extra, trigger = {
            "stepping": ([], "o/.quad_ctrl.lock"),
            "figures": (["--plots", str(out / "figs")], "o/figs/**/.*partial*"),
            "rrd writing": (["--rrd", str(tmp / "rec" / "x.rrd")], "o/.*.partial.rrd"),
            "rendering": (["--video", str(out / "v.mp4"), "--fps", "10"], "o/.*.partial.mp4"),
        }[phase]
        return ["run", str(sc), "--out", str(out), *extra], trigger, env
    if cmd == "list":  # a plugin whose import hangs
        site = tmp / "site"
        site.mkdir()
        (site / "hang_qc.py").write_text(HANGING_IMPORT)
        _dist(site, "hang_qc", "[quad_ctrl.controllers]\nhang = hang_qc:X\n")
        env = {"PYTHONPATH": f"{site}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
        return ["list", "--json"], "flag", env
    if cmd == "sweep":
        (tmp / "s.toml").write_text(SWEEP.format(base=PAPER))
        if phase == "scheduler probe":
            server = _SilentServer()
            args = ["sweep", str(tmp / "s.toml"), "--out", str(out)]
            return [*args, "--scheduler", f"tcp://127.0.0.1:{server.port}"], server, env
        return ["sweep", str(tmp / "s.toml"), "--out", str(out)], "o/.quad_ctrl.lock", env
    if cmd == "analyze":
        return ["analyze", str(sc), "--out", str(out)], "o/.quad_ctrl.lock", env
    if cmd == "tune":  # the signal once the first generation's chunk is committed
        (tmp / "t.toml").write_text(TUNE.format(base=sc))
        return ["tune", str(tmp / "t.toml"), "--out", str(out)], "o/.chunks/gen-00000.parquet", env
    if cmd == "plot":
        return ["plot", str(tmp / "r"), "--out", str(out)], "o/.*partial*", env
    if cmd == "bench":
        return ["bench", "--repeats", "3", "--duration", "2"], 4.0, env
    if cmd == "report":  # inside the first group's run folder (its lock is held)
        (tmp / "rep.toml").write_text(REPORT.format(sc=sc))
        return ["report", str(tmp / "rep.toml"), "--out", str(out)], "o/runs/*/.quad_ctrl.lock", env
    if cmd == "compare":
        return ["compare", str(tmp / "r"), "--out", str(out)], "o/.*partial*", env
    raise AssertionError(f"no case for {cmd} {phase}")


PHASES = {
    "run": ["stepping", "figures", "rrd writing", "rendering", "plugin compute sleeping",
            "plugin compute spinning", "plugin compute sleeping, signal to another thread"],
    "sweep": ["sweep", "scheduler probe"],
    "analyze": ["analyze"],
    "tune": ["generations"],
    "plot": ["figures"],
    "list": ["plugin import hanging"],
    "validate": [],
    "bench": ["bench"],
    "report": ["groups"],
    "compare": ["figures"],
}  # fmt: skip
#: the suite of the report cases: one group (the test scenario), its margins and figures
REPORT = 'name = "r"\n[[groups]]\nscenarios = ["{sc}"]\n'

CASES = [
    (cmd, phase, sig)
    for cmd in _subcommands()
    for phase in ["start-up", *PHASES.get(cmd, ["(no case)"])]
    for sig in ((signal.SIGINT, signal.SIGTERM) if phase == "start-up" else (signal.SIGTERM,))
]
# the other signal for every phase too (alternated, to keep the suite's time reasonable)
CASES += [
    (cmd, phase, signal.SIGINT) for cmd in _subcommands() for phase in PHASES.get(cmd, [])[1::2]
]


def test_every_subcommand_has_signal_cases():
    """A new command needs its phases here (an empty list means: start-up only)."""
    assert set(_subcommands()) <= set(PHASES), set(_subcommands()) - set(PHASES)


def _wait(trigger: object, tmp: Path, proc: subprocess.Popen, flag: Path) -> None:
    deadline = time.monotonic() + 600
    while proc.poll() is None and time.monotonic() < deadline:
        if isinstance(trigger, float):
            time.sleep(trigger)
            return
        if isinstance(trigger, _SilentServer):
            if trigger.accepted.wait(0.01):
                time.sleep(0.3)  # inside the probe's wait
                return
            continue
        if trigger in ("flag", "self") and flag.exists():
            return
        if isinstance(trigger, str) and trigger not in ("flag", "self") and list(tmp.glob(trigger)):
            return
        time.sleep(0.01)


def _leftovers(tmp: Path) -> list[str]:
    return [
        str(p)
        for p in tmp.rglob("*")
        if ".partial" in p.name
        or p.name == ".quad_ctrl.lock"
        or p.name.startswith("quad_ctrl-bench-")
    ]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    """A finished run folder for ``plot``."""
    d = tmp_path_factory.mktemp("finished")
    sc = d / "sc.toml"
    sc.write_text(SCENARIO)
    from quad_ctrl.cli import main

    assert main(["run", str(sc), "--out", str(d / "r")]) == 0
    return d / "r"


@pytest.mark.slow
@pytest.mark.parametrize(
    ("cmd", "phase", "sig"), CASES, ids=[f"{c}-{p}-{s.name}".replace(" ", "_") for c, p, s in CASES]
)
def test_a_signal_ends_the_command_promptly_and_cleanly(
    cmd, phase, sig, tmp_path, finished_run, record_property
):
    import shutil

    assert cmd in PHASES, f"add the phases of the new command {cmd!r} to PHASES"
    shutil.copytree(finished_run, tmp_path / "r")
    args, trigger, extra_env = _case(cmd, phase, tmp_path)
    flag = tmp_path / "flag"
    scratch = tmp_path / "tmpdir"
    scratch.mkdir()
    env = {**os.environ, "MUJOCO_GL": "egl", "QC_TEST_FLAG": str(flag), "TMPDIR": str(scratch)}
    env.update(extra_env)
    proc = subprocess.Popen(
        [sys.executable, "-m", "quad_ctrl.cli", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=tmp_path,
    )
    try:
        _wait(trigger, tmp_path, proc, flag)
        t0 = time.monotonic()
        if trigger != "self":  # "self": the plugin's own thread receives it (thread-directed)
            assert proc.poll() is None, (
                f"ended before the signal ({proc.returncode}): {finish(proc)[1]}"
            )
            proc.send_signal(sig)
        _, err = finish(proc)
        latency = time.monotonic() - t0
    finally:
        proc.kill()
        proc.wait()
        if isinstance(trigger, _SilentServer):
            trigger.close()
    record_property("latency_s", round(latency, 3))
    print(f"{cmd} {phase} {sig.name}: {latency:.2f} s, exit {proc.returncode}")
    assert "Traceback" not in err and "Exception ignored" not in err, err
    if phase == "start-up":  # before the handlers exist, the default action: killed by it
        assert proc.returncode in (128 + sig, -sig), (proc.returncode, err)
    else:
        assert proc.returncode == 128 + sig, (proc.returncode, err)
    assert latency < BOUND_S
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize(("n_runs", "nthread"), [(1, 1), (64, 1), (64, 2)])
def test_the_compiled_loop_returns_to_python_every_bounded_window(n_runs, nthread):
    """The loop polls for signals once per window, and a window of one shard is bounded.

    In C (the compiled window) no Python signal handler runs: the bound on a shard's
    vehicles x steps per window (``WINDOW_VEHICLE_STEPS``, ~0.65 s at 40 us per vehicle-step
    on a loaded machine) is what keeps a signal's latency under a second in a large batch.
    """
    from quad_ctrl import load_scenario
    from quad_ctrl.sim import layout as LY
    from quad_ctrl.sim import loop as L
    from quad_ctrl.studies.bench import _with

    sc = _with(load_scenario("paper"), duration=0.5)
    polls = []
    g = L._Group([L.member(sc, "hinf", False)] * n_runs, False, nthread, lambda: polls.append(1))
    per_shard = max((sh.k1 - sh.k0 for sh in g.shards or ()), default=1)
    if n_runs == 1:
        assert g.window <= LY.WINDOW_STEPS_SINGLE
    else:
        assert g.window * per_shard <= LY.WINDOW_VEHICLE_STEPS
        assert g.window >= g.nsub  # at least one control period
    out = g.run()
    assert all(o.termination == "completed" for o in out)
    steps = int(g.n_steps.max()) + 1
    assert len(polls) == -(-steps // g.window)  # one poll after every window
