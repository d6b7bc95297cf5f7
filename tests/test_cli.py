"""The command line: outputs, columns, exit codes and output-folder safety."""

import csv
import json
import sys

import numpy as np
import pytest
from conftest import PAPER, run_cli, scenario_text

from quad_ctrl.cli import main
from quad_ctrl.outputs.csvfile import CSV_COLUMNS

SHORT = PAPER.read_text().replace("duration = 10.0", "duration = 0.5")


@pytest.fixture
def short(tmp_path):
    p = tmp_path / "short.toml"
    p.write_text(SHORT)
    return p


def test_run_writes_summary_and_csvs(short, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(short), "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    assert "hinf" in stdout and "composite" in stdout and "IAE" in stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["schema_version"] == 1 and s["seed"] == 0
    assert set(s["versions"]) >= {"quad_ctrl", "mujoco", "numpy", "python"}
    assert s["scenario"]["source"] == str(short)
    assert s["scenario"]["parsed"]["controllers"]["composite"]["lambda"] == 1.0
    for lab in ("hinf", "composite"):
        run = s["runs"][lab]
        assert run["termination"] == "completed" and run["termination_time"] is None
        assert set(run["metrics"]) >= {
            "iae",
            "ise",
            "itae",
            "peak_error",
            "settling_time",
            "settling_band",
            "peak_torque",
            "control_energy",
            "observer_rms",
            "l2_ratio",
        }
        assert run["plant_inertia"] == pytest.approx([0.00588, 0.00588, 0.01176])
        assert run["controller_inertia"] == [0.004, 0.004, 0.0084]
        with (out / f"{lab}.csv").open() as fh:
            rows = list(csv.DictReader(fh))
        assert list(rows[0]) == list(CSV_COLUMNS)
        assert list(rows[0])[:24] == [  # the contract of the core issue, in its order
            "t",
            "roll",
            "pitch",
            "yaw",
            "att_err",
            "omega_x",
            "omega_y",
            "omega_z",
            "tau_cmd_x",
            "tau_cmd_y",
            "tau_cmd_z",
            "tau_x",
            "tau_y",
            "tau_z",
            "d_x",
            "d_y",
            "d_z",
            "dhat_x",
            "dhat_y",
            "dhat_z",
            "quat_w",
            "quat_x",
            "quat_y",
            "quat_z",
        ]
        assert len(rows) == 500
        assert float(rows[1]["t"]) == pytest.approx(0.001)
        if lab == "hinf":
            assert rows[3]["dhat_x"] == "" and s["runs"][lab]["metrics"]["observer_rms"] is None
        else:
            assert float(rows[3]["dhat_x"]) != 0.0
        # the CSV's att_err agrees with its own quaternion columns
        q = np.array(
            [[float(r[k]) for k in ("quat_w", "quat_x", "quat_y", "quat_z")] for r in rows]
        )
        e = 2 * np.arctan2(np.linalg.norm(q[:, 1:], axis=1), np.abs(q[:, 0]))
        assert np.allclose(e, [float(r["att_err"]) for r in rows], atol=1e-10)
        iae = sum(float(r["att_err"]) for r in rows) * 0.001
        assert iae == pytest.approx(run["metrics"]["iae"], rel=1e-9)


def test_controller_selection_seed_and_default_folder(short, capsys):
    assert main(["run", str(short), "--controller", "hinf", "--seed", "5"]) == 0
    with open("runs/paper/summary.json") as fh:
        s = json.load(fh)
    assert list(s["runs"]) == ["hinf"] and s["seed"] == 5
    assert main(["run", str(short), "--controller", "nope"]) == 2
    assert "valid: hinf, composite" in capsys.readouterr().err


def test_rotor_csv_has_thrust_columns(tmp_path):
    text = scenario_text(
        controllers='[controllers.c]\ncontroller = "hinf"\na = 0.15\nb = 0.5\ninertia_nominal = [0.0042, 0.0042, 0.0084]\n',
        actuation="rotors",
        duration=0.1,
    )
    p = tmp_path / "r.toml"
    p.write_text(text)
    assert main(["run", str(p), "--out", str(tmp_path / "o")]) == 0
    header = (tmp_path / "o" / "c.csv").read_text().splitlines()[0].split(",")
    assert header[-10:] == [
        "f1",
        "f2",
        "f3",
        "f4",
        "f1_act",
        "f2_act",
        "f3_act",
        "f4_act",
        "thrust_cmd",
        "saturated",
    ]


def test_abnormal_run_exits_1(tmp_path, capsys):
    text = scenario_text(
        controllers='[controllers.c]\ncontroller = "test_scripted"\nnan_after = 0.05\n',
        duration=0.1,
    )
    p = tmp_path / "n.toml"
    p.write_text(text)
    assert main(["run", str(p), "--out", str(tmp_path / "o")]) == 1
    assert "controller_nonfinite" in capsys.readouterr().err
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["runs"]["c"]["termination"] == "controller_nonfinite"
    assert s["runs"]["c"]["termination_time"] == pytest.approx(0.05)


def test_list_and_validate(capsys):
    assert main(["list", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {"hinf", "composite"} <= set(data["controllers"])
    assert {"exp_decay", "constant", "sinusoid"} <= set(data["disturbances"])
    assert {"paper", "rotors_stand"} <= set(data["scenarios"])
    assert main(["validate", str(PAPER)]) == 0
    assert main(["validate", "paper"]) == 0  # shipped scenarios by name


def test_bad_arguments_exit_2(capsys):
    assert_exit = []
    for argv in (
        ["run"],
        ["run", str(PAPER), "--seed", "x"],
        ["frobnicate"],
        ["run", str(PAPER), "--seed", "-1"],
    ):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert_exit.append(exc.value.code)
    assert assert_exit == [2, 2, 2, 2]
    assert "Traceback" not in capsys.readouterr().err


def test_output_folder_safety(short, tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["run", str(short), "--out", str(out)]) == 2
    assert "did not write" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert main(["run", str(short), "--out", str(out), "--force"]) == 0
    assert (out / "notes.txt").read_text() == "mine"
    # a user file with one of our names is never overwritten, even with --force
    (out / "summary.json").unlink()
    (out / "summary.json").write_text("user's")
    other = tmp_path / "o2"
    other.mkdir()
    (other / "summary.json").write_text("user's")
    assert main(["run", str(short), "--out", str(other), "--force"]) == 2
    assert (other / "summary.json").read_text() == "user's"


def test_rerun_replaces_only_own_outputs(short, tmp_path):
    out = tmp_path / "o"
    assert main(["run", str(short), "--out", str(out)]) == 0
    assert (out / "composite.csv").exists()
    assert main(["run", str(short), "--out", str(out), "--controller", "hinf"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [".quad_ctrl-outputs.json", "hinf.csv", "summary.json"]


def test_unwritable_output_is_refused_before_simulation(short, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["run", str(short), "--out", str(blocker / "sub")]) == 2
    assert main(["run", str(short), "--out", str(blocker)]) == 2


@pytest.mark.slow
def test_console_script_no_traceback(tmp_path):
    bad = tmp_path / "b.toml"
    bad.write_text("seed = 'x'\n")
    r = run_cli([sys.executable, "-m", "quad_ctrl.cli", "validate", str(bad)])
    assert r.returncode == 2 and "Traceback" not in r.stderr and "seed" in r.stderr
