"""What ``report --resume`` and ``compare`` read back: checked against the manifest and the types.

* ``report --resume`` reuses a group only if every file of it is as the folder's manifest
  records it (size and sha256): a changed file is refused (exit 2, naming it), a missing one
  reruns the group;
* a metric that is not a number (or null) in a summary.json is refused (exit 2, one line
  naming the file, key and value); a NaN prints ``nan``, not ``-``; an unknown schema_version
  is refused by ``compare``;
* settling times carry their band and event (the scenario's settle definition), and runs of
  different bands get the different-tasks note.
"""

import json
import re
from pathlib import Path

import pytest
from conftest import PAPER

from quad_ctrl import ConfigError
from quad_ctrl.cli import main
from quad_ctrl.studies.report import report
from quad_ctrl.studies.report.tables import run_row

SUITE = """
name = "integrity"
description = "one short group"
[studies]
margins = false
plots = false
[[groups]]
scenarios = ["{scenario}"]
controllers = ["hinf"]
"""


def _scenario(tmp: Path, name: str, band: float = 0.02) -> Path:
    text = PAPER.read_text()
    text = re.sub(r"(?m)^duration = .*$", "duration = 0.3", text)
    text = re.sub(r"(?m)^settling_band = .*$", f"settling_band = {band}", text)
    assert f"settling_band = {band}" in text
    p = tmp / f"{name}.toml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("integrity")
    suite = tmp / "suite.toml"
    suite.write_text(SUITE.format(scenario=_scenario(tmp, "short").as_posix()))
    res = report(suite, tmp / "out", progress=False, command="test")
    group = res.out / res.doc["groups"][0]["run_dir"]
    return tmp, suite, res.out, group


def _edit_summary(folder: Path, fn) -> None:
    p = folder / "summary.json"
    doc = json.loads(p.read_text())
    fn(doc)
    p.write_text(json.dumps(doc, indent=2))


def _copy(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    (dst / ".quad_ctrl.lock").unlink(missing_ok=True)
    return dst


def test_resume_refuses_a_cell_whose_summary_changed(built, tmp_path, capsys):
    _, suite, out, group = built
    copy = _copy(out, tmp_path / "edited")
    cell = copy / group.relative_to(out)

    def neg(doc):
        doc["runs"]["hinf"]["metrics"]["iae"] = -5.0  # an IAE cannot be negative

    _edit_summary(cell, neg)
    before = (copy / "report.md").read_bytes()
    assert main(["report", str(suite), "--out", str(copy), "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "summary.json changed since quad-ctrl wrote it" in err[0]
    assert "sha256 differs from the manifest" in err[0] and "Traceback" not in err[0]
    assert (copy / "report.md").read_bytes() == before  # nothing half-written
    # a string metric (F7) is refused the same way: exit 2, not a pyarrow traceback
    copy2 = _copy(out, tmp_path / "str")
    _edit_summary(copy2 / group.relative_to(out), lambda d: d["runs"]["hinf"]["metrics"].update(
        iae="big"))  # fmt: skip
    assert main(["report", str(suite), "--out", str(copy2), "--resume"]) == 2
    assert "summary.json changed" in capsys.readouterr().err


def test_resume_reruns_a_cell_whose_csv_is_gone_and_refuses_a_truncated_one(built, tmp_path):
    _, suite, out, group = built
    copy = _copy(out, tmp_path / "gone")
    cell = copy / group.relative_to(out)
    original = (group / "hinf.csv").read_bytes()
    (cell / "hinf.csv").unlink()
    res = report(suite, copy, resume=True, progress=False)
    assert (res.groups_run, res.groups_reused) == (1, 0)
    assert (cell / "hinf.csv").read_bytes() == original  # the same run again, deterministic
    again = report(suite, copy, resume=True, progress=False)
    assert (again.groups_run, again.groups_reused) == (0, 1)  # intact: reused
    with open(cell / "hinf.csv", "r+b") as fh:
        fh.truncate(1000)
    with pytest.raises(Exception, match=r"hinf\.csv changed since quad-ctrl wrote it"):
        report(suite, copy, resume=True, progress=False)


def test_a_metric_that_is_not_a_number_is_refused_naming_file_key_and_value():
    summary = {"runs": {"hinf": {"termination": "completed", "termination_time": None,
                                 "controller": "hinf", "metrics": {"iae": "big"}}}}  # fmt: skip
    with pytest.raises(ConfigError, match=r"x/summary\.json: runs\.hinf\.metrics\.iae = 'big' is"):
        run_row(summary, "hinf", None, None, source="x/summary.json")
    summary["runs"]["hinf"]["metrics"]["iae"] = 1.0
    summary["runs"]["hinf"]["termination"] = "exploded"
    with pytest.raises(ConfigError, match=r"runs\.hinf\.termination = 'exploded' is not a"):
        run_row(summary, "hinf", None, None, source="x/summary.json")


@pytest.mark.slow
def test_compare_checks_what_it_reads_and_prints_nan_and_bands(built, tmp_path, capsys):
    _, _, _, group = built
    other = tmp_path / "wide"
    assert main(["run", str(_scenario(tmp_path, "wide", band=0.3)), "--controller", "hinf",
                 "--out", str(other)]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["compare", str(group), str(other), "--out", str(tmp_path / "c")]) == 0
    printed = capsys.readouterr().out
    doc = json.loads((tmp_path / "c" / "compare.json").read_text())
    defs = [r["settling_definition"] for r in doc["runs"]]
    assert defs[0].endswith("within 0.02 rad (absolute band)")
    assert defs[1].endswith("within 0.3 rad (absolute band)")
    assert f"settling time (1): {defs[0]}" in printed
    assert f"settling time (2): {defs[1]}" in printed
    assert any("different bands or events" in n for n in doc["notes"])
    md = (tmp_path / "c" / "compare.md").read_text()
    assert f"settling time (2): {defs[1]}" in md and "nan: the summary.json" in md
    # a NaN (not strict JSON, an edit) prints as nan, distinct from "-" (never settled)
    nan_dir = _copy(other, tmp_path / "nan")
    p = nan_dir / "summary.json"
    p.write_text(p.read_text().replace('"iae": ', '"iae": NaN, "x_iae": ', 1))
    assert main(["compare", str(nan_dir), "--out", str(tmp_path / "c2")]) == 0
    row = capsys.readouterr().out.splitlines()[1].split()
    assert row[4] == "nan"
    # a string metric and an unknown schema version: exit 2, one line naming file and key
    str_dir = _copy(other, tmp_path / "str")
    _edit_summary(str_dir, lambda d: d["runs"]["hinf"]["metrics"].update(iae="big"))
    assert main(["compare", str(str_dir), "--out", str(tmp_path / "c3")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith(f"{str_dir}/summary.json: runs.hinf.metrics.iae = 'big' is not a number "
                        "or null (the file was edited?); not read")  # fmt: skip
    v_dir = _copy(other, tmp_path / "v99")
    _edit_summary(v_dir, lambda d: d.update(schema_version=99))
    assert main(["compare", str(v_dir), "--out", str(tmp_path / "c4")]) == 2
    assert "schema_version = 99 is not one this quad-ctrl reads" in capsys.readouterr().err
    assert not (tmp_path / "c3").exists() and not (tmp_path / "c4").exists()


def test_report_tables_state_the_settling_definition(built):
    _, _, out, _ = built
    md = (out / "report.md").read_text()
    doc = json.loads((out / "report.json").read_text())
    cell = doc["groups"][0]["cells"]["hinf"]
    assert cell["settling_definition"].endswith("within 0.02 rad (absolute band)")
    assert f"- settling time (1): {cell['settling_definition']}" in md
    assert "-: no value (settling time: not settled within the run" in md
