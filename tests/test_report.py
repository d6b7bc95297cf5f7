"""``quad-ctrl report``: a suite into report.md/.html/.json and results.parquet.

Every number of the report must equal the file it came from (the runs' summary.json, the
margins computed again independently, the sweep's table), the HTML must be self-contained
(every figure embedded as a PNG, every table rectangular), the success intervals must be the
exact Clopper-Pearson ones (computed here from scipy's beta quantiles), and ``--resume`` must
reuse a finished group only when it is the same group.
"""

from __future__ import annotations

import base64
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import ROOT
from scipy.stats import beta

from quad_ctrl.cli import main
from quad_ctrl.scenario import load_scenario
from quad_ctrl.studies.margins import engine_margins
from quad_ctrl.studies.report import load_suite, report
from quad_ctrl.studies.report.tables import gain_margin_sides

SUITE = """
name = "small"
description = "one scenario on one vehicle, one sweep"
[[groups]]
scenarios = ["step_reference"]
controllers = ["hinf", "pid"]
[[sweeps]]
sweep = "mini_sweep.toml"
[headline]
step_reference = "max_overshoot"
"""
SWEEP = """
name = "mini"
base = "step_reference"
seed = 3
runs = 6
duration = 0.3
controllers = ["hinf"]
[success]
rule = "completed"
[[parameters]]
key = "plant.inertia_scale"
dist = "uniform"
low = 0.9
high = 1.1
"""


def _suite(tmp_path: Path, text: str = SUITE) -> Path:
    (tmp_path / "mini_sweep.toml").write_text(SWEEP)
    p = tmp_path / "suite.toml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    res = report(_suite(tmp), tmp / "out", progress=False, command="test")
    return tmp, res


class _Html(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.imgs: list[str] = []
        self.tables: list[list[list[str]]] = []
        self._row: list[str] | None = None
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.imgs.append(a.get("src", ""))
        elif tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self._row = []
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._row is not None and self._cell is not None:
            self._row.append("".join(self._cell))
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self.tables[-1].append(self._row)
            self._row = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


@pytest.mark.slow
def test_report_numbers_equal_the_runs_summaries(built):
    _tmp, res = built
    out = res.out
    doc = json.loads((out / "report.json").read_text())
    assert doc == json.loads(json.dumps(res.doc))  # the file is what the API returned
    (g,) = doc["groups"]
    assert g["key"] == "step_reference@quadrotor"
    summary = json.loads((out / g["run_dir"] / "summary.json").read_text())
    for lab in ("hinf", "pid"):
        c, run = g["cells"][lab], summary["runs"][lab]
        for k, v in run["metrics"].items():
            if isinstance(v, float):
                assert c[k] == v, (lab, k)
        assert c["acceptance"] == summary["acceptance"][lab]
        assert c["headline_value"] == summary["acceptance"][lab]["max_overshoot"]["value"]
        assert (out / c["csv"]).is_file()
    # the known physics (tests/test_vehicles_matrix.py): pid overshoots the step, hinf does not
    assert g["cells"]["hinf"]["acceptance_pass"] is True
    assert g["cells"]["pid"]["failed_criteria"] == "max_overshoot"
    # results.parquet: one row per cell, the same numbers
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert [(r["group"], r["controller"]) for r in rows] == [(g["key"], "hinf"), (g["key"], "pid")]
    for r in rows:
        cell = g["cells"][r["controller"]]
        for k, v in r.items():
            assert cell[k] == v, k


@pytest.mark.slow
def test_report_margins_equal_an_independent_linearisation(built):
    _, res = built
    sc = load_scenario("step_reference")
    c = res.doc["groups"][0]["cells"]["hinf"]
    m = engine_margins(sc, "hinf", response=False)
    for ax in "xyz":
        assert c[f"phase_margin_deg_{ax}"] == pytest.approx(
            m["axes"][ax]["phase_margin_deg"], rel=1e-9
        )
        assert c[f"crossover_hz_{ax}"] == pytest.approx(m["axes"][ax]["crossover_hz"], rel=1e-9)
    assert c["engine_hinf_norm"] == pytest.approx(m["engine_hinf_norm"], rel=1e-9)


def test_gain_margin_sides_pick_the_nearest_crossover_on_each_side():
    assert gain_margin_sides([-17.9, 23.2, 67.1]) == (-17.9, 23.2)
    assert gain_margin_sides([20.6, 64.2]) == (None, 20.6)
    assert gain_margin_sides([-30.0, -5.0, None]) == (-5.0, None)
    assert gain_margin_sides([]) == (None, None)


@pytest.mark.slow
def test_sweep_intervals_are_exact_clopper_pearson(built):
    _, res = built
    (s,) = res.doc["sweeps"]
    t = pq.read_table(res.out / s["runs_parquet"]).to_pydict()
    k, n = int(np.sum(t["success"])), len(t["success"])
    c = s["controllers"]["hinf"]
    assert (c["runs"], c["successes"]) == (n, k) == (6, k)
    lo = 0.0 if k == 0 else beta.ppf(0.025, k, n - k + 1)
    hi = 1.0 if k == n else beta.ppf(0.975, k + 1, n - k)
    assert c["success_ci95"] == pytest.approx([lo, hi], abs=1e-12)


def test_html_is_self_contained_and_markdown_links_exist(built):
    _, res = built
    text = (res.out / "report.html").read_text()
    assert "http://" not in text and "https://" not in text
    p = _Html()
    p.feed(text)
    assert len(p.imgs) >= 4
    for src in p.imgs:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(p.tables) >= 4
    for table in p.tables:
        widths = {len(r) for r in table}
        assert len(widths) == 1, widths  # every table rectangular
    md = (res.out / "report.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert len(links) == len(p.imgs)
    for link in links:
        assert (res.out / link).is_file(), link
    # the matrix cell of the report.md is the report.json's verdict and headline
    assert "| `step_reference` | quadrotor | pass <1e-4 | FAIL (overshoot) 0.2" in md


@pytest.mark.slow
def test_resume_reuses_only_the_same_group(tmp_path):
    suite = _suite(
        tmp_path, SUITE.replace('controllers = ["hinf", "pid"]', 'controllers = ["hinf"]')
    )
    text = (
        suite.read_text().split("[[sweeps]]")[0] + '[headline]\nstep_reference = "max_overshoot"\n'
    )
    suite.write_text(text)
    first = report(suite, tmp_path / "o", progress=False)
    again = report(suite, tmp_path / "o", resume=True, progress=False)
    assert (first.groups_run, again.groups_run, again.groups_reused) == (1, 0, 1)
    assert again.doc["groups"] == first.doc["groups"]
    suite.write_text(text.replace('["hinf"]', '["hinf", "geometric"]'))
    changed = report(suite, tmp_path / "o", resume=True, progress=False)
    assert (changed.groups_run, changed.groups_reused) == (1, 0)
    assert set(changed.doc["groups"][0]["cells"]) == {"hinf", "geometric"}


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda s: s.replace('"step_reference"]', '"no_such"]'), "no_such"),
        (lambda s: s.replace('["hinf", "pid"]', '["hinf", "nope"]'), "nope"),
        (
            lambda s: s.replace('step_reference = "max_overshoot"', 'paper = "iae"'),
            "headline.paper",
        ),
        (lambda s: s.replace('sweep = "mini_sweep.toml"', 'sweep = "absent"'), "sweeps[0].sweep"),
        (lambda s: s + "\nbogus = 1\n", "bogus"),
        (
            lambda s: s.replace('controllers = ["hinf", "pid"]', 'vehicles = ["nope"]'),
            "groups[0].vehicles",
        ),
        (lambda s: s + '\n[studies]\nfigures = ["x.png"]\n', "studies.figures"),
        (lambda s: s.replace('name = "small"', 'name = "a/b"'), "name"),
    ],
)
def test_bad_suites_are_refused_naming_file_and_key(tmp_path, capsys, edit, needle):
    p = _suite(tmp_path, edit(SUITE))
    assert main(["report", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "suite.toml" in err and needle in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()  # nothing made


def test_group_listed_twice_is_refused(tmp_path):
    p = _suite(tmp_path, SUITE + '\n[[groups]]\nscenarios = ["step_reference"]\n')
    with pytest.raises(Exception, match=r"groups\[1\].*already in groups\[0\]"):
        load_suite(p)


def test_shipped_baseline_suite_loads():
    suite = load_suite(ROOT / "reports" / "baseline.toml")
    cells = sum(len(g.labels) for g in suite.groups)
    assert cells == 5 * 3 * 5 + 2 * 5 + 2


#: keys that depend on the machine, the clock or the checkout's path, not on the physics
_VOLATILE = {"header", "wall_time_s", "source", "scenario_source", "run_dir", "summary_json",
             "csv", "margins_json", "figures"}  # fmt: skip


def _numbers(x, path=""):
    """Every leaf of a report.json with its path, the volatile keys left out."""
    if isinstance(x, dict):
        for k, v in x.items():
            if k not in _VOLATILE:
                yield from _numbers(v, f"{path}.{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _numbers(v, f"{path}[{i}]")
    else:
        yield path, x


@pytest.mark.slow
def test_baseline_report_reproduces_the_committed_one(tmp_path):
    """``quad-ctrl report baseline`` gives the numbers of reports/baseline/report.json.

    Verdicts, terminations and counts exactly; numbers to 1e-6 relative (the committed file may
    come from another CPU, whose libm and BLAS can differ in the last bits; a change of physics,
    law or margin moves them far more).
    """
    committed = json.loads((ROOT / "reports" / "baseline" / "report.json").read_text())
    suite = ROOT / "reports" / "baseline.toml"
    res = report(suite, tmp_path / "b", progress=False, command="test")
    new = dict(_numbers(json.loads(json.dumps(res.doc))))
    old = dict(_numbers(committed))
    assert new.keys() == old.keys()
    for k, v in old.items():
        if isinstance(v, float) and not isinstance(v, bool):
            assert new[k] == pytest.approx(v, rel=1e-6, abs=1e-12), k
        else:
            assert new[k] == v, k


@pytest.mark.slow
def test_compare_tabulates_each_run_folder_as_its_summary_says(built, tmp_path, capsys):
    _, res = built
    group_dir = res.out / res.doc["groups"][0]["run_dir"]
    other = tmp_path / "paper_short"
    assert main(["run", "paper", "--set", "duration=0.2", "--out", str(other)]) == 0
    capsys.readouterr()
    assert main(["compare", str(group_dir), str(other), "--out", str(tmp_path / "cmp")]) == 0
    printed = capsys.readouterr().out
    doc = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert [r["run"] for r in doc["runs"]] == [
        "step_reference@quadrotor/hinf", "step_reference@quadrotor/pid",
        "paper_short/hinf", "paper_short/composite",
    ]  # fmt: skip
    for r in doc["runs"]:
        summary = json.loads((Path(r["folder"]) / "summary.json").read_text())
        run = summary["runs"][r["controller"]]
        assert r["iae"] == run["metrics"]["iae"] and r["termination"] == run["termination"]
    # the group folder's margins come along; the plain run has none
    assert doc["runs"][0]["linearised"] and not doc["runs"][2]["linearised"]
    assert "different scenarios" in doc["notes"][0] and "note: the folders" in printed
    for f in doc["figures"]:
        assert (tmp_path / "cmp" / f).is_file()
    assert main(["compare", str(other), str(other), "--out", str(tmp_path / "c2")]) == 2


@pytest.mark.slow
def test_compare_tells_runs_of_one_scenario_with_other_overrides_apart(tmp_path, capsys):
    """Two runs of `paper`, one with --set: a different plant and gain, a different task."""
    plain, changed = tmp_path / "plain", tmp_path / "changed"
    sets = ["--set", "plant.inertia_scale=1.2", "--set", "controllers.hinf.a=3.0"]
    assert main(["run", "paper", "--set", "duration=0.1", "--out", str(plain)]) == 0
    assert main(["run", "paper", "--set", "duration=0.1", *sets, "--out", str(changed)]) == 0
    capsys.readouterr()
    assert main(["compare", str(plain), str(changed), "--out", str(tmp_path / "cmp")]) == 0
    doc = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    by_run = {r["run"]: r for r in doc["runs"]}
    assert by_run["plain/hinf"]["overrides"] == ["duration=0.1"]
    assert by_run["changed/hinf"]["overrides"] == [
        "duration=0.1", "plant.inertia_scale=1.2", "controllers.hinf.a=3.0"
    ]  # fmt: skip
    assert "different scenarios" in doc["notes"][0]
    md = (tmp_path / "cmp" / "compare.md").read_text()
    assert "paper (--set duration=0.1 --set plant.inertia_scale=1.2" in md
    # the same overrides: one task, no note
    assert main(["compare", str(plain), "--out", str(tmp_path / "c1")]) == 0
    assert json.loads((tmp_path / "c1" / "compare.json").read_text())["notes"] == []


def test_report_has_the_mimo_disk_margin_beside_the_axes(built):
    _, res = built
    c = res.doc["groups"][0]["cells"]["hinf"]
    summary_dir = res.out / res.doc["groups"][0]["run_dir"]
    m = json.loads((summary_dir / "margins.json").read_text())["controllers"]["hinf"]
    assert c["disk_margin_alpha"] == m["disk_margin"]["alpha"] > 0
    assert c["disk_gain_margin_db"] <= c["gain_margin_up_db_x"]
    assert "all (MIMO disk)" in (res.out / "report.md").read_text()
