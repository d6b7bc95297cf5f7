"""Inputs and resources under attack: valid-then-crash scenarios, caps, non-regular files,
plot inputs, numeric flags, and ranges given to the dm_control environment."""

import json
import os
import threading

import numpy as np
import pytest
from conftest import PAPER

from quad_ctrl import ConfigError, parse_scenario
from quad_ctrl.cli import main
from quad_ctrl.cli.parser import _parser
from quad_ctrl.resources import BASE_BYTES, BYTES_PER_ROW, MAX_PHYSICS_STEPS, estimate_run
from quad_ctrl.sim.dryrun import check_model

TEXT = PAPER.read_text()


def _scenario(tmp_path, name="s.toml", **edits):
    text = TEXT
    for old, new in edits.items():
        assert old in text, old
        text = text.replace(old, new, 1)
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("edits", "fragment"),
    [
        ({"inertia_scale = 1.4": "inertia = [1e-300, 1e-300, 1e-300]"}, "mjMINVAL"),
        (
            {"timestep = 0.001 ": "timestep = 1e-300 ", "period = 0.001 ": "period = 1e-300 "},
            "physics steps",
        ),
        (
            {
                "duration = 10.0": "duration = 1e5",
                "timestep = 0.001 ": "timestep = 0.0005 ",
                "period = 0.001 ": "period = 0.0005 ",
            },
            "maximum of 1e+08",
        ),
    ],
)
def test_validate_refuses_what_the_run_could_not_do(tmp_path, capsys, edits, fragment):
    p = _scenario(tmp_path, **edits)
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err
    assert main(["run", str(p), "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()


def test_validation_compiles_the_model_like_mujoco():
    """check_model runs MuJoCo's own compiler: what it refuses is refused, with its message."""
    import dataclasses

    sc = parse_scenario(TEXT)
    check_model(sc)  # the shipped scenario compiles
    plant = sc.file.plant.model_copy(update={"inertia": (1e-300,) * 3, "inertia_scale": 1.0})
    bad = dataclasses.replace(sc, file=sc.file.model_copy(update={"plant": plant}))
    with pytest.raises(ConfigError, match=r"MuJoCo.s compiler refuses.*mjMINVAL"):
        check_model(bad)  # (validation would refuse it earlier, by the stated bound)


@pytest.mark.parametrize(
    "inertia",
    [
        (0.0042, 0.0042, 0.0084),  # A + B = C: accepted
        (1.0, 1.0, 2.0 + 1e-15),  # just over
        (1.0, 2.0 + 1e-12, 1.0),
        (2.5, 1.0, 1.0),
        (1e-15, 1.0, 1.0),  # mjMINVAL itself: accepted
        (1e-16, 1.0, 1.0),
        (0.0, 1.0, 1.0),
        (0.004, 0.004, 0.0084),  # the paper's nominal J breaks A + B >= C
    ],
)
def test_the_fast_inertia_check_agrees_with_mujocos_compiler(inertia):
    # a sweep of inertia compiles nothing per run: the loop's check must say what the compiler says
    from quad_ctrl.sim.setup import check_diagonal_inertia
    from quad_ctrl.vehicle.build import build_model

    def verdict(f):
        try:
            f()
        except ValueError as exc:
            return " ".join(str(exc).replace("Error:", "").split()).split(" Element")[0]
        return "ok"

    compiler = verdict(lambda: build_model("stand", inertia=inertia))
    ours = verdict(lambda: check_diagonal_inertia(np.asarray(inertia)))
    assert ours == compiler


def test_check_model_of_a_fast_plant_compiles_nothing_per_run(monkeypatch):
    import dataclasses

    from quad_ctrl import vehicle

    sc = parse_scenario(TEXT)
    check_model(sc)  # the base model is compiled (and cached) here
    calls = []
    real = vehicle.build.build_model
    monkeypatch.setattr(
        vehicle.build, "build_model", lambda *a, **k: calls.append(1) or real(*a, **k)
    )
    for scale in (1.1, 1.3, 1.7):
        plant = sc.file.plant.model_copy(update={"inertia_scale": scale})
        check_model(dataclasses.replace(sc, file=sc.file.model_copy(update={"plant": plant})))
    assert calls == []
    plant = sc.file.plant.model_copy(update={"inertia": (1.0, 1.0, 2.5), "inertia_scale": 1.0})
    with pytest.raises(ConfigError, match=r"A \+ B >= C"):
        check_model(dataclasses.replace(sc, file=sc.file.model_copy(update={"plant": plant})))


def test_run_memory_is_estimated_and_refused_up_front(tmp_path, capsys, monkeypatch):
    from quad_ctrl.sim import dryrun
    from quad_ctrl.sim.runner import Simulation

    def must_not_run(*args, **kwargs):
        raise AssertionError("refused before any simulation or set-up")

    monkeypatch.setattr(Simulation, "run", must_not_run)
    monkeypatch.setattr(dryrun, "preflight", must_not_run)
    p = _scenario(tmp_path, **{"duration = 10.0": "duration = 1e5"})
    assert main(["run", str(p), "--out", str(tmp_path / "o"), "--max-memory", "4G"]) == 2
    err = capsys.readouterr().err
    est = estimate_run(parse_scenario(p.read_text()), 2)
    assert est["rows"] == 100_000_000
    assert est["memory_bytes"] == BASE_BYTES + 100_000_000 * 2 * BYTES_PER_ROW
    assert f"needs about {est['memory_bytes'] / 2**30:.3g} GiB" in err
    assert "--max-memory" in err and "4 GiB" in err
    assert not (tmp_path / "o").exists()
    # the estimate of the measured case: 10 s of the paper scenario, 2 controllers
    # the measured case, 10 s of the paper scenario with 2 controllers: peak RSS 313 MiB
    assert 313 <= estimate_run(parse_scenario(TEXT), 2)["memory_bytes"] / 2**20 <= 1.1 * 313
    assert MAX_PHYSICS_STEPS == 10**8


def test_validate_refuses_what_run_refuses_for_memory_and_names_the_size_that_would_do(
    tmp_path, capsys, monkeypatch
):
    """validate holds a scenario to the run's memory cap (it said ok before, and run refused)."""
    from quad_ctrl.sim import dryrun

    def must_not_run(*args, **kwargs):
        raise AssertionError("refused before the dry run")

    p = _scenario(tmp_path, **{"duration = 10.0": "duration = 1e4"})
    est = estimate_run(parse_scenario(p.read_text()), 2)["memory_bytes"]  # 37.5 GiB
    monkeypatch.setattr(dryrun, "preflight", must_not_run)
    assert main(["validate", str(p), "--max-memory", "4G"]) == 2
    err = capsys.readouterr().err
    need = -(-est // 2**30)  # whole GiB, rounded up: 38
    assert f"at least --max-memory {need}G" in err and "Traceback" not in err
    assert main(["run", str(p), "--out", str(tmp_path / "o"), "--max-memory", "4G"]) == 2
    assert f"at least --max-memory {need}G" in capsys.readouterr().err
    monkeypatch.undo()
    # with the size it names the scenario passes validate (a duration this long is not run)
    assert main(["validate", str(p), "--max-memory", f"{need}G"]) == 0
    assert "needs about" in capsys.readouterr().out


# a reader blocked on a FIFO is released by the test's writer after this long [s]
FIFO_DEADLINE_S = 600.0


def _fifo(tmp_path, name, request):
    """A FIFO at ``tmp_path / name``; the test fails if anything opened it for reading.

    Nothing may open it: opening a FIFO for reading blocks until a writer comes. A writer that
    finds a reader (``O_NONBLOCK`` opens for writing only then) marks the test failed; it tries
    once after ``FIFO_DEADLINE_S`` (releasing a blocked reader) and once when the test ends.
    """
    path = tmp_path / name
    os.mkfifo(path)
    done = threading.Event()
    readers = []

    def writer():
        done.wait(FIFO_DEADLINE_S)
        try:
            fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)  # ENXIO: nobody reads it
        except OSError:
            return
        readers.append(path)
        os.write(fd, b"x" * 10)
        os.close(fd)

    thread = threading.Thread(target=writer, daemon=True)
    thread.start()

    def check():
        done.set()
        thread.join()
        assert readers == [], f"{path} was opened for reading (a blocking open)"

    request.addfinalizer(check)
    return path


def test_only_regular_files_are_read(tmp_path, capsys, request):
    fifo = _fifo(tmp_path, "s.toml", request)
    for argv in (
        ["validate", str(fifo)],
        ["validate", "/dev/zero"],
        ["validate", str(tmp_path)],
        ["sweep", str(fifo), "--out", str(tmp_path / "o")],
        ["sweep", "/dev/zero", "--out", str(tmp_path / "o")],
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert "Traceback" not in err
        assert "regular file" in err or "folder" in err, err
    assert not (tmp_path / "o").exists()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("run") / "r"
    p = d.parent / "short.toml"
    p.write_text(TEXT.replace("duration = 10.0", "duration = 0.3"))
    assert main(["run", str(p), "--out", str(d), "--controller", "hinf"]) == 0
    return d


def _copy_run(run_dir, tmp_path):
    d = tmp_path / "copy"
    d.mkdir()
    for name in ("summary.json", "hinf.csv"):
        (d / name).write_bytes((run_dir / name).read_bytes())
    return d


@pytest.mark.parametrize(
    "attack",
    [
        "dev_zero",
        "parent",
        "absolute",
        "symlink_out",
        "fifo",
        "truncated",
        "header_only",
        "fewer_rows",
        "garbage_row",
    ],
)
def test_plot_reads_only_checked_files_inside_the_run_folder(
    run_dir, tmp_path, capsys, attack, request
):
    d = _copy_run(run_dir, tmp_path)
    summary = json.loads((d / "summary.json").read_text())
    csv_text = (d / "hinf.csv").read_text()
    lines = csv_text.splitlines(keepends=True)
    outside = tmp_path / "outside.csv"
    outside.write_text(csv_text)
    if attack == "dev_zero":
        summary["runs"]["hinf"]["csv"] = "/dev/zero"
    elif attack == "parent":
        summary["runs"]["hinf"]["csv"] = "../outside.csv"
    elif attack == "absolute":
        summary["runs"]["hinf"]["csv"] = str(outside)
    elif attack == "symlink_out":
        (d / "hinf.csv").unlink()
        (d / "hinf.csv").symlink_to(outside)
    elif attack == "fifo":
        (d / "hinf.csv").unlink()
        _fifo(d, "hinf.csv", request)
    elif attack == "truncated":
        (d / "hinf.csv").write_text(csv_text[: len(csv_text) // 2])
    elif attack == "header_only":
        (d / "hinf.csv").write_text(lines[0])
    elif attack == "fewer_rows":
        (d / "hinf.csv").write_text("".join(lines[:-10]))
    elif attack == "garbage_row":
        (d / "hinf.csv").write_text("".join(lines[:5]) + "1,2,3\n" + "".join(lines[6:]))
    (d / "summary.json").write_text(json.dumps(summary))
    assert main(["plot", str(d), "--out", str(tmp_path / "figs")]) == 2
    assert "Traceback" not in capsys.readouterr().err
    assert not (tmp_path / "figs").exists()


@pytest.mark.slow
def test_plot_of_an_intact_run_still_works(run_dir, tmp_path):
    d = _copy_run(run_dir, tmp_path)
    assert main(["plot", str(d), "--out", str(tmp_path / "figs")]) == 0
    assert (tmp_path / "figs" / "attitude.png").stat().st_size > 1000


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "paper", "--fps", "1e-9"],
        ["run", "paper", "--fps", "0"],
        ["run", "paper", "--fps", "241"],
        ["run", "paper", "--fps", "nan"],
        ["run", "paper", "--slowmo", "1e9"],
        ["run", "paper", "--size", "4000x4000"],
        ["run", "paper", "--max-memory", "1K"],
        ["analyze", "paper", "--nfreq", "1"],
        ["analyze", "paper", "--roa-samples", "0"],
        ["bench", "--repeats", "0"],
        ["bench", "--duration", "1e9"],
    ],
)
def test_numeric_flags_are_bounded_before_any_work(tmp_path, argv, capsys):
    out = tmp_path / "o"
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--out", str(out)] if argv[0] != "bench" else argv)
    assert exc.value.code == 2
    assert "must be" in capsys.readouterr().err
    assert not out.exists()


def test_every_numeric_flag_states_its_bounds_in_help():
    import argparse
    import re

    parser = _parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    missing = []
    for name, p in sub.choices.items():
        for action in p._actions:
            t = action.type
            numeric = t in (int, float) or getattr(t, "__qualname__", "").startswith(
                ("_bounded", "_byte_size", "_size", "_seed")
            )
            if numeric and not re.search(
                r"\d+(\.\d+)?(e[+-]?\d+)?[A-Z]?\s*-\s*\d", action.help or ""
            ):
                if action.dest != "seed":  # the seed's bounds are in its message: 0..2^63-1
                    missing.append(f"{name} {action.option_strings}")
    assert not missing, missing


def test_env_load_refuses_bad_ranges_at_construction():
    from quad_ctrl import env

    for bad in ((-2.0, -1.0), (2.0, 1.0), (0.0, 1.0), (1.0, float("inf"))):
        with pytest.raises(ValueError, match="inertia_scale_range"):
            env.load("paper", inertia_scale_range=bad)
    with pytest.raises(ValueError, match="max_initial_rate"):
        env.load("paper", max_initial_rate=float("nan"))


@pytest.mark.parametrize("command", ["plot", "compare"])
def test_plot_and_compare_of_a_sweep_folder_say_it_is_a_sweep_folder(tmp_path, capsys, command):
    """A sweep's summary.json has no ``runs``: named as a sweep folder, not a bare KeyError."""
    d = tmp_path / "sw"
    d.mkdir()
    (d / "summary.json").write_text(json.dumps({"sweep": {"source": "s.toml"}, "runs_total": 4}))
    if command == "compare":  # beside a second sweep folder
        (tmp_path / "sw2").mkdir()
        (tmp_path / "sw2" / "summary.json").write_text((d / "summary.json").read_text())
    args = [command, str(d)] + ([str(tmp_path / "sw2")] if command == "compare" else [])
    assert main([*args, "--out", str(tmp_path / "figs")]) == 2
    err = capsys.readouterr().err
    assert "a sweep folder" in err and "not a run folder" in err and "Traceback" not in err
    assert not (tmp_path / "figs").exists()


def test_a_duration_of_part_periods_is_noted_with_the_time_the_run_covers(capsys):
    """1.0 s at a 3 ms control period runs 333 periods, 0.999 s: said, not silent."""
    from quad_ctrl.scenario import load_scenario

    assert load_scenario(PAPER, overrides=["duration=1.0"]).duration_note() is None  # 1 ms

    odd = load_scenario(PAPER, overrides=["control.period=0.003", "duration=1.0"])
    assert odd.n_steps == 999
    assert odd.duration_note() == (
        "duration = 1 s is not a whole number of control periods (control.period = 0.003 s): "
        "the run covers 0.999 s (333 periods)"
    )
    assert main(["validate", str(PAPER), "--set", "control.period=0.003", "--set",
                 "duration=1.0"]) == 0  # fmt: skip
    assert "the run covers 0.999 s" in capsys.readouterr().err
