"""The suite's own helpers (tests/conftest.py): the scenario-text builder, the subprocess helpers
that fail with the process's output, and the poll with a deadline."""

import subprocess
import tomllib

import pytest
from conftest import SCRIPTED_ZERO, finish, run_cli, scenario_text, wait_until

from quad_ctrl import parse_scenario

# a process that says something on both streams at once, then hangs (sh starts in milliseconds)
HANG = ["sh", "-c", "echo out-marker; echo err-marker >&2; exec sleep 600"]


def test_every_builder_argument_lands_in_its_table():
    text = scenario_text(
        controllers=SCRIPTED_ZERO,
        disturbances='[[disturbances]]\ntype = "constant"\nframe = "body"\nvalue = [0.0, 0.0, 0.1]',
        duration=0.3, timestep=0.0005, period=0.002, mount="free", actuation="rotors",
        initial="position = [0.0, 0.0, 1.0]", plant='drag = "off"', extra="[altitude]\nz_ref = 1.0",
        seed=7, name="built", physics='integrator = "Euler"', sections='[sensors]\nlatency = "none"',
    )  # fmt: skip
    raw = tomllib.loads(text)
    assert raw["name"] == "built" and raw["seed"] == 7 and raw["duration"] == 0.3
    assert raw["physics"] == {"timestep": 0.0005, "integrator": "Euler"}
    assert raw["control"] == {"period": 0.002}
    assert raw["vehicle"] == {"mount": "free", "actuation": "rotors", "drag": "off"}
    assert raw["initial"] == {"position": [0.0, 0.0, 1.0]}
    assert raw["sensors"] == {"latency": "none"} and raw["altitude"] == {"z_ref": 1.0}
    assert raw["disturbances"] == [{"type": "constant", "frame": "body", "value": [0.0, 0.0, 0.1]}]
    assert raw["controllers"] == {"c": {"controller": "test_scripted", "torque": [0.0] * 3}}
    sc = parse_scenario(text, "built.toml")  # and it is a valid scenario
    assert sc.name == "built" and sc.file.physics.integrator == "Euler"


def test_the_builders_empty_initial_table_is_the_default_start():
    with_table = parse_scenario(scenario_text(controllers=SCRIPTED_ZERO), "a.toml")
    text = scenario_text(controllers=SCRIPTED_ZERO).replace("[initial]\n", "", 1)
    assert "[initial]" not in text
    assert parse_scenario(text, "a.toml").file == with_table.file


@pytest.mark.slow
def test_a_command_that_does_not_end_fails_the_test_with_its_output():
    with pytest.raises(pytest.fail.Exception) as exc:
        run_cli(HANG, timeout=10)
    msg = str(exc.value)
    assert "did not end within 10 s (killed)" in msg
    assert "out-marker" in msg and "err-marker" in msg


@pytest.mark.slow
def test_a_started_process_that_does_not_end_fails_the_test_with_its_output():
    proc = subprocess.Popen(HANG, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    with pytest.raises(pytest.fail.Exception) as exc:
        finish(proc, timeout=10)
    assert proc.returncode == -9  # killed, not left running
    msg = str(exc.value)
    assert "did not end within 10 s (killed)" in msg
    assert "out-marker" in msg and "err-marker" in msg


@pytest.mark.slow
def test_a_command_that_ends_gives_its_exit_code_and_output():
    r = run_cli(["sh", "-c", "echo hello; echo world >&2; exit 3"])
    assert (r.returncode, r.stdout, r.stderr) == (3, "hello\n", "world\n")


def test_a_poll_returns_once_its_condition_holds_and_fails_naming_it_at_its_deadline():
    calls = []
    wait_until(lambda: calls.append(1) or len(calls) >= 3, "three calls")
    assert len(calls) == 3
    with pytest.raises(pytest.fail.Exception, match=r"^the impossible: not within 0\.05 s$"):
        wait_until(lambda: False, "the impossible", timeout=0.05)
