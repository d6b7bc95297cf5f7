"""``--set KEY=VALUE`` (quad_ctrl.scenario.keypath): the same run as the file edited by hand."""

from __future__ import annotations

import json

import pytest
from conftest import PAPER, ROOT

from quad_ctrl import ConfigError, load_scenario
from quad_ctrl.cli import main
from quad_ctrl.scenario.keypath import parse_override, set_key


def test_set_key_creates_expands_and_scales():
    raw = {"plant": {"inertia_scale": 1.4}, "disturbances": [{"amplitude": [1.0, 2.0, 3.0]}]}
    set_key(raw, "plant.inertia_scale[2]", 2.0)
    assert raw["plant"]["inertia_scale"] == [1.4, 1.4, 2.0]
    set_key(raw, "initial.omega_body[1]", 0.5)
    assert raw["initial"]["omega_body"] == [0.0, 0.5, 0.0]
    set_key(raw, "disturbances[0].scale", 2.0)
    assert raw["disturbances"][0]["amplitude"] == [2.0, 4.0, 6.0]
    with pytest.raises(ConfigError, match="no item 3"):
        set_key(raw, "plant.inertia_scale[3]", 1.0)


@pytest.mark.parametrize(
    ("text", "want"),
    [("a.b=1.5", 1.5), ("a.b=[1, 2, 3]", [1, 2, 3]), ('a.b="x y"', "x y"), ("a.b=none", "none"),
     ("a.b=true", True)],
)  # fmt: skip
def test_values_are_toml_or_a_bare_word(text, want):
    assert parse_override(text) == ("a.b", want)


def test_a_run_with_set_equals_the_file_edited_by_hand(tmp_path):
    text = PAPER.read_text().replace("duration = 10.0", "duration = 1.0")
    base = tmp_path / "p.toml"
    base.write_text(text)
    edited = tmp_path / "e.toml"
    edited.write_text(text.replace("inertia_scale = 1.4", "inertia_scale = 1.2")
                      .replace("a = 2.1708", "a = 3.0", 1))  # fmt: skip
    args = ["--set", "plant.inertia_scale=1.2", "--set", "controllers.hinf.a=3.0"]
    assert (
        main(["run", str(base), "--controller", "hinf", "--out", str(tmp_path / "s"), *args]) == 0
    )
    assert main(["run", str(edited), "--controller", "hinf", "--out", str(tmp_path / "h")]) == 0
    s = json.loads((tmp_path / "s" / "summary.json").read_text())
    h = json.loads((tmp_path / "h" / "summary.json").read_text())
    assert s["overrides"] == ["plant.inertia_scale=1.2", "controllers.hinf.a=3.0"]
    assert "overrides" not in h
    assert s["scenario"]["parsed"] == h["scenario"]["parsed"]
    assert s["runs"]["hinf"]["metrics"] == h["runs"]["hinf"]["metrics"]
    assert (tmp_path / "s" / "hinf.csv").read_bytes() == (tmp_path / "h" / "hinf.csv").read_bytes()


@pytest.mark.parametrize(
    ("arg", "needle"),
    [("controllers.hinf.a=-1", "controllers.hinf.a"), ("plant.nokey=1", "plant.nokey"),
     ("nonsense", "KEY=VALUE"), ("plant.inertia_scale=[1, ", "not a TOML value"),
     # a scale that is no number was a TypeError traceback (a list or text times the amplitude)
     ("disturbances[0].scale=abc", "disturbances[0].scale: a scale is a number (got 'abc')"),
     ("disturbances[0].scale=true", "disturbances[0].scale: a scale is a number (got True)"),
     ("disturbances[0].scale=[1, 2]", "a scale is a number (got [1, 2])")],
)  # fmt: skip
def test_a_bad_set_exits_2_naming_the_key_and_writes_nothing(tmp_path, capsys, arg, needle):
    out = tmp_path / "o"
    assert main(["run", str(PAPER), "--out", str(out), "--set", arg]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert not out.exists()
    with pytest.raises(ConfigError):
        load_scenario(PAPER, overrides=[arg])


@pytest.mark.slow
def test_a_sweep_with_set_changes_its_base_and_says_so(tmp_path):
    import pyarrow.parquet as pq

    sweep = tmp_path / "s.toml"
    sweep.write_text(
        f'name = "t"\nbase = "{PAPER}"\nseed = 1\nruns = 2\nduration = 0.5\n'
        'controllers = ["hinf"]\n[[parameters]]\nkey = "disturbances[0].rate"\n'
        'dist = "uniform"\nlow = 1.0\nhigh = 2.0\n'
    )
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "a")]) == 0
    args = ["--set", "controllers.hinf.a=3.0"]
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "b"), *args]) == 0
    s = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert s["overrides"] == ["controllers.hinf.a=3.0"]
    a = pq.read_table(tmp_path / "a" / "runs.parquet").column("iae").to_pylist()
    b = pq.read_table(tmp_path / "b" / "runs.parquet").column("iae").to_pylist()
    assert a != b  # the other gain flew
    # resuming the changed sweep into the first folder is refused (another base)
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "a"), "--resume", *args]) == 2


def test_bench_and_tune_take_set_as_run_does(tmp_path, capsys):
    from quad_ctrl.studies.bench import bench
    from quad_ctrl.studies.tune import load_tune

    r = bench(str(PAPER), repeats=1, duration=0.05, extras=False,
              overrides=["controllers.composite.a=3.0"])  # fmt: skip
    assert r["overrides"] == ["controllers.composite.a=3.0"] and r["ratio"] > 0
    with pytest.raises(ConfigError, match="no_such"):
        bench(str(PAPER), repeats=1, duration=0.05, extras=False, overrides=["no_such=1"])
    tf = tmp_path / "t.toml"
    tf.write_text(
        f'name = "t"\nbase = "{PAPER}"\ncontroller = "hinf"\nseed = 0\n'
        "[parameters.a]\nlow = 1.0\nhigh = 3.0\n"
        '[draws]\nn_train = 2\nn_test = 2\n[objective]\nmetric = "iae"\n'
        '[search]\nmethod = "random"\npopulation = 2\ngenerations = 1\n'
    )
    t = load_tune(tf, overrides=["duration=0.3"])
    assert t.base.file.duration == 0.3 and t.base.overrides == ("duration=0.3",)
    assert main(["tune", str(tf), "--set", "bogus_key=1", "--out", str(tmp_path / "o")]) == 2
    assert "bogus_key" in capsys.readouterr().err


def test_vehicle_takes_the_names_its_folder_carries(tmp_path):
    """``--vehicle x.xml`` drops the scenario's ``[vehicle.names]`` and takes ``x.names.toml``."""
    from quad_ctrl.sim.runner import run

    src = (ROOT / "models" / "quadrotor" / "quadrotor.xml").read_text()
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / "quad.xml").write_text(src)
    renamed = tmp_path / "renamed"
    renamed.mkdir()
    text = src
    for i in range(1, 5):
        text = text.replace(f'<general name="rotor{i}"', f'<general name="m{i}"')
    text = text.replace('<gyro name="gyro"', '<gyro name="g0"')
    (renamed / "quad.xml").write_text(text)
    with pytest.raises(ConfigError, match="rotor1"):
        load_scenario("step_reference", vehicle=str(renamed / "quad.xml"))
    (renamed / "quad.names.toml").write_text('rotors = ["m1", "m2", "m3", "m4"]\ngyro = "g0"\n')
    a = run(load_scenario("step_reference", vehicle=str(plain / "quad.xml")), "hinf")
    sc = load_scenario("step_reference", vehicle=str(renamed / "quad.xml"))
    assert sc.file.vehicle.names is not None and sc.file.vehicle.names.gyro == "g0"
    b = run(sc, "hinf")
    assert a.metrics.iae == b.metrics.iae and a.termination == b.termination == "completed"
    (renamed / "quad.names.toml").write_text("rotors = [")
    with pytest.raises(ConfigError, match=r"quad\.names\.toml"):
        load_scenario("step_reference", vehicle=str(renamed / "quad.xml"))


def test_a_scale_that_overflows_the_amplitude_names_the_key_set():
    # 1e308 x 2.0 is inf: it was reported as disturbances[0].amplitude[0], a key nobody set
    with pytest.raises(ConfigError) as exc:
        load_scenario(PAPER, overrides=["disturbances[0].scale=1e308"])
    assert list(exc.value.messages) == [
        f"{PAPER}: --set disturbances[0].scale: 1e+308 times amplitude 2.0 is inf, beyond "
        "float64's range (the scale must leave the amplitude finite)"
    ]
    raw = {"disturbances": [{"amplitude": [1.0, 2.0, 3.0], "offset": 1e-300}]}
    set_key(raw, "disturbances[0].scale", 1e300)  # a finite product: scaled as before
    assert raw["disturbances"][0]["amplitude"] == [1e300, 2e300, 3e300]


@pytest.mark.parametrize(
    ("args", "want"),
    [
        # a key --set gave: "(from --set)", not a line of the file (the file does not hold it)
        (
            ["controllers.hinf.lamda=1"],
            "(from --set): controllers.hinf.lamda: unknown key (value 1); did you mean 'gamma'?",
        ),
        (
            ["plant.inertia_scal=2"],
            "(from --set): plant.inertia_scal: unknown key (value 2); "
            "did you mean 'inertia_scale' or 'inertia'?",
        ),
        (
            ["controllers.hinf.a=-1"],
            "(from --set): controllers.hinf.a: Input should be greater than 0 (got -1)",
        ),
        # a table --set made (not in the file) is --set's too
        (
            ["controllers.mine.controller=hinff"],
            "(from --set): controllers.mine: unknown controller 'hinff'",
        ),
        # the step count overflows: physics.timestep's fault, not control.period's
        (["physics.timestep=5e-324"], "(from --set): physics.timestep: 5e-324 s is too small"),
    ],
)
def test_messages_about_keys_from_set_say_so_instead_of_a_line(args, want):
    with pytest.raises(ConfigError) as exc:
        load_scenario(PAPER, overrides=args)
    assert list(exc.value.messages) == [f"{PAPER} {want}"] or any(
        m.startswith(f"{PAPER} {want}") for m in exc.value.messages
    ), exc.value.messages


def test_a_key_of_the_file_keeps_its_line_beside_set(tmp_path):
    # a file key refused because of a --set elsewhere still points at its own line
    with pytest.raises(ConfigError) as exc:
        load_scenario(PAPER, overrides=["physics.timestep=0.0007"])
    (msg,) = exc.value.messages
    head = f"{PAPER} (with --set):"
    assert msg.startswith(head) and "control.period" in msg, msg
    line = int(msg[len(head) :].split(":", 1)[0])
    assert PAPER.read_text().splitlines()[line - 1].startswith("period = 0.001")
