"""The README tells the truth: generated key reference, quick start, CI command, columns."""

import re

from conftest import ROOT

from quad_ctrl.outputs import CSV_COLUMNS, ROTOR_COLUMNS
from quad_ctrl.schema_doc import BEGIN, END, markdown

README = (ROOT / "README.md").read_text()
TEST_CMD = (
    "python3 -m venv .venv && . .venv/bin/activate && "
    'pip install -c requirements.lock -e ".[test]" && python -m pytest'
)


def test_key_reference_is_current():
    block = README.split(BEGIN, 1)[1].split(END, 1)[0]
    assert block.strip() == markdown().strip(), (
        "run: python -m quad_ctrl.schema_doc --write README.md"
    )


def test_quick_start_has_exactly_two_commands_and_ci_runs_the_test_one():
    quick = README.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"```bash\n(.*?)\n```", quick, re.S)
    assert len(commands) == 2
    assert "quad-ctrl run scenarios/paper.toml" in commands[0]
    assert "pip install -c requirements.lock ." in commands[0]  # the tested versions
    assert commands[1] == TEST_CMD
    assert TEST_CMD in (ROOT / ".ci" / "run").read_text()


def test_every_csv_column_is_documented():
    for col in [*CSV_COLUMNS, *ROTOR_COLUMNS]:
        assert f"`{col}`" in README, col
