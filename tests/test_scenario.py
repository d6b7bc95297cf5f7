"""Strict scenarios: every broken file is refused with file, key path, value and line; exit 2."""

import re

import pytest
from conftest import PAPER, SCENARIOS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quad_ctrl import CONTROLLERS, ConfigError, load_scenario, parse_scenario
from quad_ctrl.cli import main

TEXT = PAPER.read_text()


def mutate(old, new, count=1):
    assert old in TEXT, old
    return TEXT.replace(old, new, count)


# (name, file text, expected key path, expected fragment of the message)
CORPUS = [
    ("string_for_float", mutate("duration = 10.0", 'duration = "10.0"'), "duration", "'10.0'"),
    (
        "string_step",
        mutate("timestep = 0.001 ", 'timestep = "0.002" '),
        "physics.timestep",
        "'0.002'",
    ),
    ("bool_for_float", mutate("a = 2.1708", "a = true"), "controllers.hinf.a", "True"),
    ("unknown_top", "bogus = 1\n" + TEXT, "bogus", "unknown key"),
    (
        "unknown_table_key",
        mutate('integrator = "RK4"', 'integrator = "RK4"\nsubsteps = 2'),
        "physics.substeps",
        "unknown key",
    ),
    (
        "unknown_ctrl_key",
        mutate("b = 2.0\n", "b = 2.0\nki = 1.0\n"),
        "controllers.hinf.ki",
        "unknown key",
    ),
    (
        "unknown_dist_key",
        mutate("rate = 1.0 ", "rate = 1.0\nphase = 0.1 "),
        "disturbances[0].phase",
        "unknown key",
    ),
    ("unknown_table", mutate("[metrics]", "[metric]"), "metric", "unknown key"),
    ("nan", mutate("timestep = 0.001 ", "timestep = nan "), "physics.timestep", "finite"),
    ("inf", mutate("rate = 1.0 ", "rate = inf "), "disturbances[0].rate", "finite"),
    (
        "neg_inf_amp",
        mutate("amplitude = [2.0, 2.0, 2.5]", "amplitude = [2.0, -inf, 2.5]"),
        "disturbances[0].amplitude[1]",
        "finite",
    ),
    (
        "zero_step",
        mutate("timestep = 0.001 ", "timestep = 0.0 "),
        "physics.timestep",
        "greater than 0",
    ),
    (
        "neg_period",
        mutate("period = 0.001 ", "period = -0.001 "),
        "control.period",
        "greater than 0",
    ),
    ("zero_duration", mutate("duration = 10.0", "duration = 0.0"), "duration", "greater than 0"),
    (
        "not_multiple",
        mutate("period = 0.001 ", "period = 0.0025 "),
        "control.period",
        "whole multiple",
    ),
    ("bad_gain_a", mutate("a = 2.1708", "a = -2.0"), "controllers.hinf.a", "greater than 0"),
    (
        "bad_gain_lambda",
        mutate("lambda = 1.0", "lambda = 0.0"),
        "controllers.composite.lambda",
        "greater than 0",
    ),
    (
        "bad_gain_condition",
        mutate("a = 2.1708", "a = 0.001"),
        "controllers.hinf.a",
        "a c > b^2 J_max",
    ),
    ("bad_mount", mutate('mount = "stand"', 'mount = "gimbal"'), "vehicle.mount", "'gimbal'"),
    (
        "bad_frame",
        mutate('frame = "body"', 'frame = "inertial"'),
        "disturbances[0].frame",
        "'inertial'",
    ),
    (
        "unknown_controller",
        mutate("[controllers.hinf]", '[controllers.hinf]\ncontroller = "pidd"'),
        "controllers.hinf",
        # every registered name, plugins installed beside quad_ctrl included
        "unknown controller 'pidd'; valid: " + ", ".join(CONTROLLERS.names()),
    ),
    (
        "unknown_disturbance",
        mutate('type = "exp_decay"', 'type = "gusty"'),
        "disturbances[0].type",
        "valid: band_limited, chirp, constant",
    ),
    (
        "short_vector",
        mutate("amplitude = [2.0, 2.0, 2.5]", "amplitude = [2.0, 2.0]"),
        "disturbances[0].amplitude",
        "too few",
    ),
    (
        "long_vector",
        mutate("amplitude = [2.0, 2.0, 2.5]", "amplitude = [2.0, 2.0, 2.5, 1.0]"),
        "disturbances[0].amplitude",
        "at most 3",
    ),
    ("missing_seed", mutate("seed = 0\n", ""), "seed", "missing"),
    (
        "missing_table",
        mutate('[vehicle]\nmount = "stand"\nactuation = "torque"\n', ""),
        "vehicle",
        "missing",
    ),
    (
        "huge_seed",
        mutate("seed = 0", "seed = 99999999999999999999999"),
        "seed",
        "less than or equal",
    ),
    ("negative_seed", mutate("seed = 0", "seed = -1"), "seed", "greater than or equal"),
    (
        "both_rates",
        mutate("euler_rates_zyx", "omega_body = [0.0, 0.0, 0.0]\neuler_rates_zyx"),
        "initial.omega_body",
        "not both",
    ),
    (
        "table_for_value",
        mutate("duration = 10.0", "duration = {x = 1}"),
        "duration",
        "valid number",
    ),
    (
        "thrust_without_rotors",
        mutate('actuation = "torque"', 'actuation = "torque"\ncollective_thrust = 7.0'),
        "vehicle.collective_thrust",
        "rotors",
    ),
    (
        "t_end_before_start",
        mutate("rate = 1.0 ", "rate = 1.0\nt_start = 2.0\nt_end = 1.0 "),
        "disturbances[0].t_end",
        "after t_start",
    ),
    (
        "bad_label",
        mutate("[controllers.hinf]", '[controllers."hi nf"]'),
        "controllers.hi nf",
        "label",
    ),
    ("empty_controllers", TEXT.split("[controllers.hinf]")[0], "controllers", "missing"),
    (
        "short_scale",
        mutate("inertia_scale = 1.4", "inertia_scale = [1.4, 1.4]"),
        "plant.inertia_scale",
        "too few",
    ),
    (
        "zero_scale_item",
        mutate("inertia_scale = 1.4", "inertia_scale = [1.4, 1.4, 0.0]"),
        "plant.inertia_scale[2]",
        "greater than 0",
    ),
    (
        "unphysical_inertia",
        mutate("inertia_scale = 1.4", "inertia = [0.001, 0.001, 0.01]"),
        "plant.inertia",
        "not a rigid body",
    ),
    (
        "unphysical_scale",
        mutate("inertia_scale = 1.4", "inertia_scale = [1.0, 1.0, 3.0]"),
        "plant.inertia_scale",
        "not a rigid body",
    ),
    (
        "both_inertias",
        mutate("inertia_scale = 1.4", "inertia_scale = 1.4\ninertia = [0.005, 0.005, 0.01]"),
        "plant.inertia",
        "not both",
    ),
    (
        "ctrl_not_table",
        TEXT.split("[controllers.hinf]")[0] + "[controllers]\nhinf = 3\n",
        "controllers.hinf",
        "valid dictionary",
    ),
    (
        "dist_not_tables",
        "disturbances = [1, 2]\n"
        + TEXT.split("[[disturbances]]")[0]
        + "[controllers.hinf]"
        + TEXT.split("[controllers.hinf]")[1],
        "disturbances[0]",
        "valid dictionary",
    ),
    ("float_seed", mutate("seed = 0", "seed = 1.5"), "seed", "valid integer"),
    ("date_seed", mutate("seed = 0", "seed = 1979-05-27T07:32:00Z"), "seed", "valid integer"),
    ("int_name", mutate('name = "paper"', "name = 5"), "name", "valid string"),
    (
        "underflow_step",
        mutate("timestep = 0.001 ", "timestep = 1e-400 "),
        "physics.timestep",
        "greater than 0",
    ),
    ("overflow_gain", mutate("a = 2.1708", "a = 1e309"), "controllers.hinf.a", "finite"),
    (
        "scalar_for_vector",
        mutate("euler_zyx = [0.25, 0.25, 0.25]", "euler_zyx = 0.25"),
        "initial.euler_zyx",
        "valid tuple",
    ),
    (
        "nested_unknown",
        mutate("[controllers.composite]", "[controllers.hinf.sub]\nx = 1\n[controllers.composite]"),
        "controllers.hinf.sub",
        "unknown key",
    ),
    (
        "array_of_controllers",
        mutate("[controllers.hinf]", "[[controllers]]"),
        "controllers",
        "valid dictionary",
    ),
]


@pytest.mark.parametrize(("name", "text", "path", "fragment"), CORPUS, ids=[c[0] for c in CORPUS])
def test_corpus_refused_with_path_value_and_line(tmp_path, capsys, name, text, path, fragment):
    f = tmp_path / f"{name}.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_scenario(f)
    msg = str(exc.value)
    assert msg.startswith(str(f)), msg
    assert path in msg, msg
    assert fragment in msg, msg
    # CLI: one line per error on stderr, each naming the file, exit 2, nothing written
    out_dir = tmp_path / "out"
    rc = main(["run", str(f), "--out", str(out_dir)])
    err = capsys.readouterr().err
    assert rc == 2
    lines = err.splitlines()
    assert len(lines) == len(exc.value.messages) >= 1 and "Traceback" not in err and path in err
    assert all(ln.startswith(f"quad-ctrl: error: {f}") for ln in lines), err
    assert not out_dir.exists()


def test_line_numbers_point_at_the_key(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(mutate("lambda = 1.0", "lambda = -1.0"))
    with pytest.raises(ConfigError) as exc:
        load_scenario(f)
    line = int(re.match(rf"{re.escape(str(f))}:(\d+):", str(exc.value)).group(1))
    assert f.read_text().splitlines()[line - 1].startswith("lambda = -1.0")


HOSTILE = {
    "empty": b"",
    "whitespace": b"  \n\n",
    "not_utf8": b"seed = 0\n\xff\xfe\n",
    "syntax": b"seed = 0\nduration = [\n",
    "deep_nesting": b"x = " + b"[" * 5000 + b"]" * 5000,
    "deep_tables": b"x = " + b"{a = " * 2000 + b"1" + b"}" * 2000,
    "huge_int": b"seed = " + b"9" * 5000,
    "nul_bytes": b"seed = 0\x00\n",
    "binary": bytes(range(256)),
}


@pytest.mark.parametrize("name", list(HOSTILE))
def test_hostile_files(tmp_path, capsys, name):
    f = tmp_path / "h.toml"
    f.write_bytes(HOSTILE[name])
    with pytest.raises(ConfigError, match=re.escape(str(f))):
        load_scenario(f)
    assert main(["validate", str(f)]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match="is a folder"):
        load_scenario(tmp_path)


def test_a_symlink_loop_and_a_dangling_link_are_named_as_such(tmp_path, capsys):
    (tmp_path / "a.toml").symlink_to("b.toml")
    (tmp_path / "b.toml").symlink_to("a.toml")
    (tmp_path / "d.toml").symlink_to("gone.toml")
    with pytest.raises(ConfigError) as exc:
        load_scenario(tmp_path / "a.toml")
    assert str(exc.value) == (
        f"{tmp_path / 'a.toml'}: is a symlink loop (too many levels of symbolic links); not read"
    )
    with pytest.raises(ConfigError, match=r"d.toml: is a symlink to 'gone.toml', which does not"):
        load_scenario(tmp_path / "d.toml")
    assert main(["validate", str(tmp_path / "a.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "symlink loop" in err and "not found" not in err


def test_a_timestep_whose_step_count_overflows_names_the_timestep(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(mutate("timestep = 0.001 ", "timestep = 5e-324 "))
    with pytest.raises(ConfigError) as exc:
        load_scenario(f)
    (msg,) = exc.value.messages
    line = TEXT.splitlines().index(next(x for x in TEXT.splitlines() if x.startswith("timestep")))
    assert msg.startswith(f"{f}:{line + 1}: physics.timestep: 5e-324 s is too small"), msg
    assert "control.period" not in msg.split(":", 3)[2] and "1e+08" in msg


@pytest.mark.parametrize(
    ("angles", "ok"),
    [("[1e308, 0.0, 0.0]", False), ("[0.0, 0.0, -7.0]", False), ("[0.0, 14.3, 0.0]", False),
     ("[6.283185307179586, -6.283185307179586, 4.71238898038469]", True)],
)  # fmt: skip
def test_initial_angles_beyond_one_turn_are_refused_naming_the_key(tmp_path, angles, ok):
    f = tmp_path / "s.toml"
    f.write_text(mutate("euler_zyx = [0.25, 0.25, 0.25]", f"euler_zyx = {angles}"))
    if ok:  # every attitude has angles within one turn; up to 2 pi itself is accepted
        assert load_scenario(f).file.initial.euler_zyx == tuple(
            float(a) for a in angles[1:-1].split(",")
        )
        return
    with pytest.raises(ConfigError) as exc:
        load_scenario(f)
    (msg,) = exc.value.messages
    assert re.match(rf"{re.escape(str(f))}:\d+: initial\.euler_zyx\[[012]\]: Input should be", msg)
    assert "6.283185307179586" in msg


def test_an_unknown_key_suggests_the_close_valid_keys_of_its_table(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        mutate("duration = 10.0", "duraton = 10.0")
        .replace("lambda = 1.0", "lamda = 1.0", 1)
        .replace("[metrics]", "[metrics]\nsettling_bnd = 0.1", 1)
    )
    with pytest.raises(ConfigError) as exc:
        load_scenario(f)
    msgs = exc.value.messages
    assert any(
        m.endswith("duraton: unknown key (value 10.0); did you mean 'duration'?") for m in msgs
    )
    assert any(
        "settling_bnd: unknown key (value 0.1); did you mean 'settling_band' or" in m for m in msgs
    )
    assert any("lamda: unknown key (value 1.0); did you mean 'lambda'" in m for m in msgs), msgs
    f.write_text("bogus = 1\n" + TEXT)  # nothing close: no suggestion
    with pytest.raises(ConfigError) as exc:
        load_scenario(f)
    assert exc.value.messages[0].endswith("bogus: unknown key (value 1)")


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_scenario_validates(path):
    sc = load_scenario(path)
    assert sc.n_steps > 0 and sc.controllers


def test_scenario_is_data_not_code(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(mutate('name = "paper"', "name = \"__import__('os').system('touch pwned')\""))
    with pytest.raises(ConfigError, match="name"):
        load_scenario(f)
    assert not (tmp_path / "pwned").exists()


_LINES = TEXT.splitlines()


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.integers(0, len(_LINES) - 1),
    st.sampled_from(
        [
            "",
            "x",
            "= 1",
            "[",
            "]",
            '"',
            "nan",
            "-1",
            "true",
            "1e400",
            "[1, 2]",
            "{a = 1}",
            "\\u0000",
        ]
    ),
    st.booleans(),
)
def test_mutations_only_ever_raise_config_error(line, junk, replace):
    lines = list(_LINES)
    lines[line] = junk if replace else lines[line] + junk
    text = "\n".join(lines)
    try:
        parse_scenario(text, "fuzz.toml")
    except ConfigError as exc:
        message = str(exc)
    else:
        return
    assert message.startswith("fuzz.toml")
