"""The README tells the truth: generated sections, quick start, CI command, commands, links."""

import argparse
import contextlib
import io
import json
import re
import shlex
import shutil
import sys

import pytest
from conftest import ROOT, run_cli

from quad_ctrl.cli import main as cli_main
from quad_ctrl.cli.parser import _parser
from quad_ctrl.outputs.csvfile import CSV_COLUMNS, ROTOR_COLUMNS
from quad_ctrl.readme_lists import BUILTINS, COLUMNS, builtins_markdown, columns_markdown
from quad_ctrl.scenario.keyref import BEGIN, END, markdown

README = (ROOT / "README.md").read_text()
PAPER_DOC = ROOT / "docs" / "paper.md"
TEST_CMD = (
    "python3 -m venv .venv && . .venv/bin/activate && "
    'pip install -c requirements.lock -e ".[test]" && python -m pytest'
)
REGENERATE = "run: python -m quad_ctrl.readme_lists --write README.md"


def _block(markers: tuple[str, str]) -> str:
    begin, end = markers
    assert README.count(begin) == 1 and README.count(end) == 1, markers
    return README.split(begin, 1)[1].split(end, 1)[0]


def test_key_reference_is_current():
    assert _block((BEGIN, END)).strip() == markdown().strip(), (
        "run: python -m quad_ctrl.scenario.keyref --write README.md"
    )


def test_builtin_lists_are_current():
    assert _block(BUILTINS).strip() == builtins_markdown().strip(), REGENERATE


def test_csv_column_table_is_current():
    assert _block(COLUMNS).strip() == columns_markdown().strip(), REGENERATE


def test_builtin_lists_name_everything_quad_ctrl_list_shows():
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli_main(["list", "--json"]) == 0
    listed = json.loads(out.getvalue())
    block = _block(BUILTINS)
    from quad_ctrl.controllers import CONTROLLERS
    from quad_ctrl.disturbances import DISTURBANCES

    builtin = {
        "controllers": {n for n in CONTROLLERS.names() if CONTROLLERS.origin(n) == "quad_ctrl"},
        "disturbances": {n for n in DISTURBANCES.names() if DISTURBANCES.origin(n) == "quad_ctrl"},
    }
    for key in ("controllers", "disturbances", "scenarios", "vehicles"):
        names = [n for n in listed[key] if key not in builtin or n in builtin[key]]
        assert names, key
        for name in names:
            assert f"| `{name}` |" in block or f"[`{name}`]" in block, (key, name, REGENERATE)
    for path in sorted((ROOT / "sweeps").glob("*.toml")):
        assert f"(sweeps/{path.name})" in block, (path.name, REGENERATE)
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        assert f"(scenarios/{path.name})" in block, (path.name, REGENERATE)


def test_quick_start_has_exactly_two_commands_and_ci_runs_the_test_one():
    quick = README.split("## Quick start", 1)[1].split("\n**See it**", 1)[0]
    commands = [body for lang, body in _fenced_blocks(quick) if lang == "bash"]
    assert len(commands) == 2
    assert "quad-ctrl run scenarios/paper.toml" in commands[0]
    assert "pip install -c requirements.lock ." in commands[0]  # the tested versions
    assert commands[1] == TEST_CMD
    assert TEST_CMD in (ROOT / ".ci" / "run").read_text()


def test_first_screen_has_the_gif_the_paper_page_and_the_three_next_commands():
    head = README.split("## Commands", 1)[0]
    assert "(docs/paper.gif)" in README.split("## Quick start", 1)[0]
    assert "(docs/paper.md)" in README.split("## Quick start", 1)[0]
    assert "--rrd" in head and "--video" in head and "--plots" in head
    assert "quad-ctrl sweep sweeps/" in head
    assert "CONTROLLERS.add(" in head
    assert PAPER_DOC.is_file()


def test_every_csv_column_is_documented():
    for col in [*CSV_COLUMNS, *ROTOR_COLUMNS]:
        assert f"`{col}`" in README, col


def _fenced_blocks(text: str) -> list[tuple[str, str]]:
    """(language, body) of every fenced code block."""
    blocks, lang, body = [], None, []
    for line in text.splitlines():
        if line.startswith("```"):
            if lang is None:
                lang, body = line[3:].strip(), []
            else:
                blocks.append((lang, "\n".join(body)))
                lang = None
        elif lang is not None:
            body.append(line)
    return blocks


def _prose(text: str) -> str:
    """``text`` without its fenced code blocks."""
    return re.sub(r"^```.*?^```$", "", text, flags=re.S | re.M)


def _invocations() -> list[str]:
    """Every quad-ctrl command line in the README's shell and output blocks."""
    lines = []
    for lang, body in _fenced_blocks(README):
        if lang not in ("", "bash"):
            continue
        for line in body.splitlines():
            if lang == "" and not line.startswith("$ "):
                continue
            for part in line.removeprefix("$ ").split("&&"):
                part = part.strip()
                if part.startswith("quad-ctrl"):
                    lines.append(part)
    return lines


def test_every_command_in_the_readme_parses():
    found = _invocations()
    assert len(found) >= 8
    for line in found:
        argv = shlex.split(line.split("#", 1)[0])[1:]
        try:
            ns = _parser().parse_args(argv)
        except SystemExit as exc:  # pragma: no cover - the message is the failure
            pytest.fail(f"README command does not parse: {line!r} ({exc})")
        assert isinstance(ns, argparse.Namespace)


def test_every_synopsis_names_real_options():
    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction)).choices
    synopses = re.findall(r"`quad-ctrl ([a-z]+)((?: [^`]*)?)`", README)
    assert {cmd for cmd, _ in synopses} >= set(sub) - {"list"}
    for cmd, rest in synopses:
        assert cmd in sub, cmd
        known = {s for a in sub[cmd]._actions for s in a.option_strings}
        for flag in re.findall(r"(?<![\w-])(--[a-z][a-z-]*)", rest):
            assert flag in known, (cmd, flag)


def test_local_links_exist():
    docs = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    for doc in docs:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", doc.read_text()):
            if "://" not in target:
                assert (doc.parent / target).exists(), (doc.name, target)


def _anchors(text: str) -> set[str]:
    """GitHub's heading anchors: lower case, punctuation but '-' and '_' dropped, ' ' -> '-'."""
    return {
        re.sub(r"[^\w -]", "", h.strip().lower()).replace(" ", "-")
        for h in re.findall(r"^#+ (.+)$", _prose(text), re.M)
    }


def test_anchors_exist():
    docs = {"README.md": README}
    docs |= {f"docs/{p.name}": p.read_text() for p in (ROOT / "docs").glob("*.md")}
    for doc, text in docs.items():
        base = (ROOT / doc).parent
        for target, anchor in re.findall(r"\]\(([^)#\s]*)#([^)\s]+)\)", text):
            where = (base / target).resolve() if target else ROOT / doc
            rel = where.relative_to(ROOT).as_posix()
            assert rel in docs, (doc, target)
            assert anchor in _anchors(docs[rel]), (doc, target, anchor)


@pytest.mark.slow
def test_the_own_controller_example_flies_as_printed(tmp_path):
    head = README.split("## Commands", 1)[0]
    code = next(
        b for lang, b in _fenced_blocks(head) if lang == "python" and "CONTROLLERS.add(" in b
    )
    expected = re.search(r"^# (completed .*)$", code, re.M)
    assert expected
    (tmp_path / "my_pd.py").write_text(code)
    out = run_cli([sys.executable, "-W", "error", "my_pd.py"], cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    status, error = out.stdout.split()[0], float(out.stdout.split()[-2])
    assert status == "completed"
    # from a 0.5 rad tilt the PD law settles; the README prints ~1e-11 rad
    assert error < 1e-6 and float(expected.group(1).split()[-2]) < 1e-6


@pytest.mark.slow
def test_the_compiled_example_flies_the_same_trajectory(tmp_path):
    blocks = [b for lang, b in _fenced_blocks(README) if lang == "python"]
    numpy_form = next(b for b in blocks if "CONTROLLERS.add(" in b)
    compiled_form = next(b for b in blocks if "CompiledLaw(" in b)
    script = "\n".join(
        [
            numpy_form.split("result = run(", 1)[0],
            compiled_form,
            'CONTROLLERS.add("my_compiled_pd", MyCompiledPD, origin="my_script")',
            "a = run(scenario, 'mine')",
            "other = parse_scenario(scenario.text.replace('\"my_pd\"', '\"my_compiled_pd\"'), 'c.toml')",
            "b = run(other, 'mine')",
            "print(a.termination, b.termination, abs(a.quat_wxyz - b.quat_wxyz).max())",
        ]
    )
    (tmp_path / "both.py").write_text(script)
    out = run_cli([sys.executable, "-W", "error", "both.py"], cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    ta, tb, diff = out.stdout.split()
    assert ta == tb == "completed"
    assert float(diff) < 1e-12  # the numba form is the same law, step for step


def test_every_test_the_docs_name_exists():
    defined = {
        m
        for p in (ROOT / "tests").glob("test_*.py")
        for m in re.findall(r"def (test_\w+)", p.read_text())
    }
    by_file = {
        p.stem.removeprefix("test_"): set(re.findall(r"def test_(\w+)", p.read_text()))
        for p in (ROOT / "tests").glob("test_*.py")
    }
    texts = [README, PAPER_DOC.read_text(), (ROOT / "docs" / "reference.md").read_text()]
    named = 0
    for text in texts:
        for name in re.findall(r"(?<![\w/.])(test_\w+)(?![\w.])", text):
            assert name in defined, name
            named += 1
    current = None
    for group, name in re.findall(r"`(\w*)::(\w+)`", README):
        current = group or current
        if name != "*":
            assert name in by_file[current], (current, name)
            named += 1
    assert named >= 5


@pytest.mark.slow
def test_the_gymnasium_example_prints_what_the_readme_says(tmp_path):
    pytest.importorskip("gymnasium")
    code = next(b for lang, b in _fenced_blocks(README) if lang == "python" and "gymnasium" in b)
    said = re.search(r"^# return ([\d.]+) over ([\d.]+) s, final error ([\d.]+) rad$", code, re.M)
    assert said
    (tmp_path / "gym_example.py").write_text(code)
    out = run_cli([sys.executable, "-W", "error", "gym_example.py"], cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    got = re.search(r"return ([\d.]+) over ([\d.]+) s, final error ([\d.]+) rad", out.stdout)
    assert got, out.stdout
    ret, dur, err = (float(v) for v in got.groups())
    assert ret == pytest.approx(float(said.group(1)), rel=5e-3)
    assert dur == pytest.approx(float(said.group(2)))
    assert err == pytest.approx(float(said.group(3)), abs=1e-3)


@pytest.mark.slow
def test_code_in_the_docs_is_formatted_as_ci_wants():
    # CI runs `ruff format --check .`, which formats the Python blocks of Markdown files too
    ruff = shutil.which("ruff")
    assert ruff is not None, "ruff comes with the test extra: pip install -e '.[test]'"
    docs = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    out = run_cli([ruff, "format", "--check", "--diff", *map(str, docs)], cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr


def test_results_tables_are_generated_from_the_baseline_report():
    from quad_ctrl.readme_lists import results_block
    from quad_ctrl.studies.report.readme import RESULTS

    assert _block(RESULTS).strip() == results_block().strip(), REGENERATE
