"""Every JSON output is strict JSON: a non-finite number is null with a ``<key>_reason``."""

import json
import math

import numpy as np
import pytest
from conftest import PAPER, scenario_text

from quad_ctrl.cli import main
from quad_ctrl.outputs import strictjson


def _refuse(name):
    raise AssertionError(f"non-standard JSON constant {name}")


def _strict_load(text):
    return json.loads(text, parse_constant=_refuse)


def _walk_json(folder):
    """Parse every JSON file under ``folder`` strictly; the parsed documents by name."""
    docs = {}
    for p in sorted(folder.rglob("*.json")):
        docs[str(p.relative_to(folder))] = _strict_load(p.read_text())
    assert docs, f"no JSON under {folder}"
    return docs


def test_non_finite_values_become_null_with_a_reason():
    data = {
        "a": float("nan"),
        "b": np.float64(np.inf),
        "c": [1.0, -math.inf, np.nan],
        "d": {"e": np.array([0.5, np.nan])},
        "f": np.nan,
        "f_reason": "the writer's own reason",
        "g": np.int64(3),
        "h": (np.bool_(True), 2.5),
    }
    out = _strict_load(strictjson.dumps(data))
    assert out["a"] is None and out["a_reason"] == "not a finite number (nan)"
    assert out["b"] is None and out["b_reason"] == "not a finite number (+inf)"
    assert out["c"] == [1.0, None, None] and "[1]" in out["c_reason"] and "[2]" in out["c_reason"]
    assert out["d"] == {"e": [0.5, None], "e_reason": out["d"]["e_reason"]}
    assert out["f"] is None and out["f_reason"] == "the writer's own reason"
    assert out["g"] == 3 and out["h"] == [True, 2.5]
    # finite data passes unchanged
    plain = {"x": [1, 2.5, None, "s"], "y": {"z": False}}
    assert _strict_load(strictjson.dumps(plain)) == plain


def test_a_run_whose_controller_returns_nan_writes_strict_json(tmp_path, capsys):
    text = scenario_text(
        controllers=(
            '[controllers.c]\ncontroller = "test_scripted"\nnan_after = 0.02\n'
            '[controllers.big]\ncontroller = "test_scripted"\ntorque = [1e3, 0.0, 0.0]\n'
        ),
        duration=0.2,
    )
    p = tmp_path / "n.toml"
    p.write_text(text)
    out = tmp_path / "o"
    assert main(["run", str(p), "--out", str(out)]) == 1
    capsys.readouterr()
    docs = _walk_json(out)
    s = docs["summary.json"]
    assert s["runs"]["c"]["termination"] == "controller_nonfinite"
    assert s["runs"]["big"]["termination"] != "completed"  # diverged
    assert ".quad_ctrl-outputs.json" in docs


def test_a_tiny_sweep_writes_strict_json(tmp_path, capsys):
    base = tmp_path / "b.toml"
    base.write_text(PAPER.read_text().replace("duration = 10.0", "duration = 0.05"))
    sw = tmp_path / "s.toml"
    sw.write_text(
        'name = "t"\nbase = "b.toml"\nseed = 0\nruns = 2\ncontrollers = ["hinf"]\n'
        '[[parameters]]\nkey = "plant.inertia_scale"\ndist = "uniform"\nlow = 1.0\nhigh = 2.0\n'
    )
    out = tmp_path / "o"
    assert main(["sweep", str(sw), "--out", str(out)]) in (0, 1)
    capsys.readouterr()
    docs = _walk_json(out)
    assert "summary.json" in docs


def test_list_json_is_strict(capsys):
    assert main(["list", "--json"]) == 0
    data = _strict_load(capsys.readouterr().out)
    assert "controllers" in data


def test_bench_json_writer_is_strict(monkeypatch, capsys):
    import quad_ctrl.studies.bench as bench_mod

    def fake_bench(*args, **kwargs):
        return {"steps_per_s": float("nan"), "ratios": [1.0, float("inf")], "n": 3}

    monkeypatch.setattr(bench_mod, "bench", fake_bench)
    assert main(["bench", "--json"]) == 0
    data = _strict_load(capsys.readouterr().out)
    assert data["steps_per_s"] is None and "nan" in data["steps_per_s_reason"]
    assert data["ratios"] == [1.0, None] and "+inf" in data["ratios_reason"]
    assert data["n"] == 3


@pytest.mark.slow
def test_a_tiny_analysis_writes_strict_json(tmp_path, capsys):
    sc = tmp_path / "p.toml"
    sc.write_text(PAPER.read_text().replace("duration = 10.0", "duration = 0.5"))
    out = tmp_path / "a"
    rc = main(
        [
            "analyze", str(sc), "--out", str(out), "--controller", "hinf",
            "--namp", "1", "--nfreq", "2", "--cycles", "1", "--roa-samples", "2",
            "--hji-axes", "1",
        ]
    )  # fmt: skip
    capsys.readouterr()
    assert rc in (0, 1)
    docs = _walk_json(out)
    assert "analysis.json" in docs
