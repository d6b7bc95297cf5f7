"""CLI manners: --version, help on no arguments, every validation error listed, shipped names."""

import re
import shutil
import sys
from pathlib import Path

import pytest
from conftest import PAPER, run_cli, scenario_text

import quad_ctrl
from quad_ctrl import ConfigError, load_scenario
from quad_ctrl.cli import main
from quad_ctrl.paths import resolve_scenario, shipped_scenarios

COMMANDS = ("run", "sweep", "tune", "analyze", "plot", "list", "validate", "bench")

# one scenario with eight independent errors; (line, key path, value shown), the line being
# where the key (or its table) is in the text
BAD = scenario_text(
    controllers=(
        "[controllers.hinf]\ninertia_nominal = [0.004, 0.004, 0.0084]\ngamma = -3\n"
        '[controllers.other]\ncontroller = "nope"'
    ),
    disturbances='[[disturbances]]\ntype = "step"',
    seed=-1,
    physics="tmestep = 2",
).replace("period = 0.001", 'period = "fast"')


def _line(text: str) -> int:
    """The 1-based number of BAD's only line that reads ``text``."""
    lines = BAD.splitlines()
    assert lines.count(text) == 1, text
    return 1 + lines.index(text)


EXPECTED = [
    (_line("tmestep = 2"), "physics.tmestep", "unknown key (value 2)"),
    (_line('period = "fast"'), "control.period", "(got 'fast')"),
    (_line("seed = -1"), "seed", "(got -1)"),
    (_line("[controllers.hinf]"), "controllers.hinf.a", "required key is missing"),
    (_line("[controllers.hinf]"), "controllers.hinf.b", "required key is missing"),
    (_line("gamma = -3"), "controllers.hinf.gamma", "(got -3)"),
    (_line("[controllers.other]"), "controllers.other", "unknown controller 'nope'"),
    (_line('type = "step"'), "disturbances[0].type", "unknown disturbance 'step'"),
]


def test_version_flag(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out == f"quad-ctrl {quad_ctrl.__version__}\n"


def test_no_arguments_prints_the_help_and_exits_2(capsys):
    assert main([]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    assert cap.err.startswith("usage: quad-ctrl")
    assert all(c in cap.err for c in COMMANDS) and "--version" in cap.err and "--quiet" in cap.err
    assert "required" not in cap.err  # not argparse's "the following arguments are required"


@pytest.mark.skipif(shutil.which("quad-ctrl") is None, reason="console script not on PATH")
@pytest.mark.slow
def test_console_script_without_arguments():
    r = run_cli(["quad-ctrl"])
    assert r.returncode == 2 and r.stderr.startswith("usage: quad-ctrl") and r.stdout == ""
    assert "Traceback" not in r.stderr


def test_validate_lists_every_error_with_line_key_and_value(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text(BAD)
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == len(EXPECTED), err
    for line, key, shown in EXPECTED:
        hits = [e for e in err if e.startswith(f"quad-ctrl: error: {f}:{line}: {key}: ")]
        assert len(hits) == 1 and shown in hits[0], (line, key, err)


def test_the_api_carries_every_message(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(BAD)
    with pytest.raises(ConfigError) as exc:
        load_scenario(f)
    assert len(exc.value.messages) == len(EXPECTED)
    assert str(exc.value) == "\n".join(exc.value.messages)
    assert "more error" not in str(exc.value)


def test_one_error_is_one_message(tmp_path, capsys):
    f = tmp_path / "one.toml"
    f.write_text(PAPER.read_text().replace("seed = 0", "seed = 'zero'", 1))
    assert "seed = 'zero'" in f.read_text()
    with pytest.raises(ConfigError) as exc:
        load_scenario(f)
    assert len(exc.value.messages) == 1
    assert re.fullmatch(rf"{re.escape(str(f))}:\d+: seed: .*\(got 'zero'\)", exc.value.messages[0])
    assert main(["validate", str(f)]) == 2
    assert len(capsys.readouterr().err.splitlines()) == 1


def test_python_api_takes_shipped_names_like_the_cli(capsys):
    by_name = load_scenario("paper")
    by_path = load_scenario(PAPER)
    assert Path(by_name.source).resolve() == PAPER.resolve() == Path(by_path.source).resolve()
    assert by_name.file == by_path.file and by_name.source == str(shipped_scenarios()["paper"])
    for name, path in shipped_scenarios().items():
        assert resolve_scenario(name) == path
    assert main(["validate", "paper"]) == 0
    assert capsys.readouterr().out.startswith(f"ok: {shipped_scenarios()['paper']}: ")


def test_an_existing_file_wins_over_a_shipped_name(tmp_path):
    # the autouse fixture runs each test in tmp_path: a file called "paper" there is a path
    (tmp_path / "paper").write_text(PAPER.read_text().replace("seed = 0", "seed = 7", 1))
    sc = load_scenario("paper")
    assert sc.source == "paper" and sc.file.seed == 7
    assert resolve_scenario("sub/paper") == Path("sub/paper")  # path-like: never a shipped name
    assert resolve_scenario("gust.toml") == Path("gust.toml")


def test_unknown_name_lists_the_shipped_ones(capsys):
    with pytest.raises(ConfigError, match=r"papr: scenario file not found \(nor a shipped"):
        load_scenario("papr")
    assert main(["run", "papr"]) == 2
    err = capsys.readouterr().err
    assert all(n in err for n in shipped_scenarios()) and "Traceback" not in err


@pytest.mark.parametrize("given", ["scenarios/paper.toml", "paper.toml", "elsewhere/paper"])
def test_a_missing_path_to_a_shipped_scenario_says_how_to_run_it_by_name(given, capsys):
    # run outside the checkout (the autouse fixture's tmp_path): the path names no file there
    want = f"{given}: scenario file not found; the shipped scenario `paper` can be run as "
    with pytest.raises(ConfigError) as info:
        load_scenario(given)
    assert str(info.value) == want + "`quad-ctrl run paper`"
    assert main(["run", given]) == 2
    err = capsys.readouterr().err
    assert want in err and "Traceback" not in err
    with pytest.raises(ConfigError) as info:
        load_scenario("scenarios/papr.toml")  # no shipped name: no hint
    assert str(info.value) == "scenarios/papr.toml: scenario file not found"


def test_cli_resolver_is_the_shared_one():
    import quad_ctrl.cli as cli

    assert not hasattr(cli, "_resolve")  # one rule, in quad_ctrl.paths
    assert sys.modules["quad_ctrl.scenario.loading"].resolve_scenario is resolve_scenario


def test_a_folder_named_like_a_shipped_scenario_does_not_hide_it(tmp_path, monkeypatch):
    from quad_ctrl import load_scenario

    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").mkdir()  # e.g. left by `quad-ctrl run paper --out paper`
    assert load_scenario("paper").name == "paper"
