"""Hygiene: MuJoCo's log, terminal escapes in messages, reproducible .rrd."""

import json

import pytest
from conftest import PAPER, scenario_text

from quad_ctrl import load_scenario
from quad_ctrl.cli import main
from quad_ctrl.errors import escape_text

WARNS = scenario_text(
    controllers='[controllers.p]\ncontroller = "pid"\nkp = [1.0, 1.0, 1.0]\nkd = [0.1, 0.1, 0.1]',
    disturbances='[[disturbances]]\ntype = "constant"\nframe = "body"\nvalue = [1e15, 0.0, 0.0]',
    duration=0.05,
)


def test_mujoco_warnings_go_to_the_runs_messages_not_the_cwd(tmp_path, monkeypatch, capsys):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    p = tmp_path / "w.toml"
    p.write_text(WARNS)
    assert main(["run", str(p), "--out", str(tmp_path / "o")]) == 1  # the run diverges
    assert list(cwd.iterdir()) == []  # no MUJOCO_LOG.TXT
    err = capsys.readouterr().err
    assert "quad-ctrl: mujoco warning: Nan, Inf or huge value in QACC" in err
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert any("QACC" in w for w in summary["mujoco_warnings"])


def test_messages_escape_control_characters(tmp_path, capsys):
    evil = "\x1b]0;pwned\x07\x1b[2J\x1b[31mred"
    p = tmp_path / "e.toml"
    key = "".join(f"\\u{ord(c):04x}" if ord(c) < 32 else c for c in evil)  # TOML escapes
    p.write_text(PAPER.read_text() + f'\n["{key}"]\nx = 1\n')
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\x07" not in err
    assert "\\x1b[31mred" in err and "\\x07" in err
    d = tmp_path / f"out{evil}"  # a folder name holding escapes, named in a refusal
    d.mkdir()
    (d / "x").write_text("mine")
    assert main(["run", str(PAPER), "--out", str(d)]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\\x1b[2J" in err
    assert escape_text("tab\tand\nnewline kept, \u202e bidi escaped") == (
        "tab\tand\nnewline kept, \\u202e bidi escaped"
    )


@pytest.fixture(scope="module")
def short_results():
    import dataclasses

    from quad_ctrl.sim.runner import run_scenario

    sc = load_scenario(PAPER)
    sc = dataclasses.replace(sc, file=sc.file.model_copy(update={"duration": 0.05}))
    return sc, run_scenario(sc), run_scenario(sc)


def test_same_seed_gives_the_same_recording_contents(tmp_path, short_results):
    """Bytes differ only in rerun's ids (documented); every decoded value is equal."""
    from quad_ctrl.outputs.recording import rrd_contents, write_rrd

    sc, first, second = short_results
    a, b = tmp_path / "a.rrd", tmp_path / "b.rrd"
    write_rrd(a, sc, first)
    write_rrd(b, sc, second)  # a second run of the same scenario and seed
    ca, cb = rrd_contents(a), rrd_contents(b)
    assert ca == cb
    assert ca[("/__properties", True)] == ["[('RecordingInfo:start_time', [0])]"]  # no clock
    assert ("/hinf/attitude", False) in ca and len(ca[("/hinf/attitude", False)]) > 0
    # the recording does hold the run: a different run gives different contents
    import dataclasses

    other = {k: dataclasses.replace(v, t=v.t + 1.0) for k, v in first.items()}
    write_rrd(tmp_path / "c.rrd", sc, other)
    assert rrd_contents(tmp_path / "c.rrd") != ca
