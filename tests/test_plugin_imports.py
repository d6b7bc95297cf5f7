"""Installed plugins whose import raises, and scheduler addresses (loopback only)."""

import http.server
import json
import os
import socket
import sys
import threading
import time

import pytest
from conftest import PAPER, ROOT, run_cli

from quad_ctrl.cli import main

BROKEN = "raise ZeroDivisionError('plugin import bug')\n"
EXITING = "import sys\nsys.exit(0)\n"
ENTRY_POINTS = """[quad_ctrl.controllers]
broken = broken_qc_plugin:Ctrl
exiting = exit_qc_plugin:Ctrl

[quad_ctrl.disturbances]
brokend = broken_qc_plugin:Dist
"""


@pytest.mark.slow
def test_a_plugin_whose_import_raises_is_reported_and_skipped(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    (site / "broken_qc_plugin.py").write_text(BROKEN)
    (site / "exit_qc_plugin.py").write_text(EXITING)
    dist = site / "broken_qc_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-qc-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(ENTRY_POINTS)
    short = tmp_path / "short.toml"
    short.write_text(PAPER.read_text().replace("duration = 10.0", "duration = 0.1"))
    script = (
        "import sys\n"
        "from quad_ctrl.cli import main\n"
        f"codes = [main(['list', '--json']), main(['validate', {str(PAPER)!r}]),\n"
        f"         main(['run', {str(short)!r}, '--out', {str(tmp_path / 'o')!r}])]\n"
        "print('CODES', codes)\n"
    )
    r = run_cli(
        [sys.executable, "-c", script],
        env={**os.environ, "PYTHONPATH": f"{site}{os.pathsep}{ROOT}", "MUJOCO_GL": "egl"},
    )
    assert r.returncode == 0, r.stderr
    assert "CODES [0, 0, 0]" in r.stdout
    listed = json.loads(r.stdout.splitlines()[0])
    errors = {e["name"]: e for e in listed["plugin_errors"]}
    assert set(errors) == {"broken", "exiting", "brokend"}
    assert errors["broken"]["entry_point"] == "broken_qc_plugin:Ctrl"
    assert errors["broken"]["distribution"] == "broken-qc-plugin"
    assert "ZeroDivisionError: plugin import bug" in errors["broken"]["error"]
    assert "SystemExit" in errors["exiting"]["error"]
    assert "hinf" in listed["controllers"] and "broken" not in listed["controllers"]
    # reported once each on stderr, although three commands ran
    assert r.stderr.count("failed to load") == 3, r.stderr
    assert "Traceback" not in r.stderr
    assert (tmp_path / "o" / "summary.json").is_file()


def _dist(site, name, entry_points):
    dist = site / f"{name.replace('-', '_')}-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(entry_points)


def test_a_plugin_named_like_a_builtin_or_another_plugin_is_reported_not_dropped(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    cls = "quad_ctrl_example_plugin:QuaternionPD"
    _dist(site, "qc-clash-a", f"[quad_ctrl.controllers]\nhinf = {cls}\nclash_dup = {cls}\n")
    _dist(site, "qc-clash-b", f"[quad_ctrl.controllers]\nclash_dup = {cls}\n")
    example = ROOT / "examples" / "quad_ctrl_example_plugin"
    path = os.pathsep.join([str(site), str(example), str(ROOT)])
    env = {**os.environ, "PYTHONPATH": path, "MUJOCO_GL": "egl"}
    script = "from quad_ctrl.cli import main\nmain(['list', '--json'])\nmain(['list'])\n"
    r = run_cli([sys.executable, "-c", script], env=env)
    assert r.returncode == 0, r.stderr
    listed = json.loads(r.stdout.splitlines()[0])
    errors = [e for e in listed["plugin_errors"] if e["name"] in ("hinf", "clash_dup")]
    assert len(errors) == 2, listed["plugin_errors"]
    hinf, dup = sorted(errors, key=lambda e: e["name"] != "hinf")
    assert hinf["distribution"] == "qc-clash-a" and hinf["entry_point"] == cls
    assert hinf["error"] == "name 'hinf' is a built-in controller (built-ins win)"
    # the second distribution found is refused, naming the first (which one is found first
    # is importlib.metadata's order)
    other = {"qc-clash-a": "qc-clash-b", "qc-clash-b": "qc-clash-a"}[dup["distribution"]]
    assert dup["error"] == (
        f"name 'clash_dup' is already provided by entry point {cls} ({other}) (the first found "
        "wins)"
    )
    assert "clash_dup" in listed["controllers"]
    # a warning each on stderr (once: two commands ran), and the plain list shows them
    assert r.stderr.count("is not registered: name 'hinf' is a built-in controller") == 1
    assert r.stderr.count("is not registered: name 'clash_dup' is already provided") == 1
    assert "plugin_errors (skipped):" in r.stdout
    assert f"  hinf  (entry point {cls}, qc-clash-a): name 'hinf' is a built-in" in r.stdout


TINY = f"""
name = "t"
base = "{PAPER}"
seed = 1
runs = 2
chunk = 2
duration = 0.1
controllers = ["hinf"]
[[parameters]]
key = "plant.inertia_scale"
dist = "uniform"
low = 1.0
high = 1.2
"""


@pytest.fixture
def servers():
    """A closed port, an HTTP server and a silent TCP server, all on 127.0.0.1."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    closed = s.getsockname()[1]
    s.close()

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    httpd = http.server.HTTPServer(("127.0.0.1", 0), Quiet)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(8)
    yield {"closed": closed, "http": httpd.server_port, "silent": silent.getsockname()[1]}
    httpd.shutdown()
    httpd.server_close()
    silent.close()


@pytest.mark.parametrize(
    ("address", "fragment"),
    [
        ("tcp://127.0.0.1:{closed}", "cannot connect"),
        ("tcp://127.0.0.1:{http}", "cannot connect"),
        ("tcp://127.0.0.1:{silent}", "cannot connect"),
        ("tls://127.0.0.1:1", "tls://"),
        ("http://127.0.0.1:{http}", "expected 'local'"),
        ("127.0.0.1:{closed}", "expected 'local'"),
        ("tcp://127.0.0.1", "expected 'local'"),
        ("tcp://127.0.0.1:70000", "expected 'local'"),
        ("tcp://127.0.0.1:1\x1b[2J", "\\x1b"),
    ],
)
@pytest.mark.slow
def test_scheduler_addresses_are_checked_with_a_hard_timeout(
    tmp_path, capsys, monkeypatch, servers, address, fragment
):
    import quad_ctrl.studies.sweep.scheduler as scheduler

    monkeypatch.setattr(scheduler, "SCHEDULER_TIMEOUT_S", 3.0)
    p = tmp_path / "s.toml"
    p.write_text(TINY)
    addr = address.format(**servers)
    out = tmp_path / "o"
    t0 = time.perf_counter()
    assert main(["sweep", str(p), "--out", str(out), "--scheduler", addr]) == 2
    # bounded: without its hard timeout the probe would wait on the silent server for ever (the
    # bound is generous, the machine may be loaded; the message names the timeout it applied)
    assert time.perf_counter() - t0 < 3.0 + 600
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err and "\x1b" not in err
    if address.endswith("{silent}"):
        assert "3 s" in err, err  # the patched timeout, not the default
    assert not out.exists()
