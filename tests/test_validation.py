"""What validate accepts, the run can compute: refusals name the key and the value."""

import json
import sys

import matplotlib
import numpy as np
import pytest
from conftest import PAPER, SCENARIOS, run_cli, scenario_text

from quad_ctrl.errors import ConfigError, OutputError
from quad_ctrl.scenario import load_scenario, parse_scenario
from quad_ctrl.sim.dryrun import preflight
from quad_ctrl.timesteps import whole_steps_error

ROTOR_FAULT = (SCENARIOS / "rotor_fault.toml").read_text()


def _refused(text, *needles):
    with pytest.raises(ConfigError) as exc:
        parse_scenario(text, "s.toml")
    msg = str(exc.value)
    for n in needles:
        assert n in msg, msg
    return msg


def test_a_gain_that_is_not_a_number_is_refused_naming_key_and_value():
    text = PAPER.read_text().replace("a = 2.1708", 'a = "x"', 1)
    _refused(text, "controllers.hinf.a", "'x'")


def test_a_bandwidth_whose_gains_overflow_is_refused_naming_it():
    text = ROTOR_FAULT.replace("bandwidth = 7.0", "bandwidth = 1e300", 1)
    _refused(text, "controllers.hinf.bandwidth", "1e+300", "overflow")


@pytest.mark.parametrize(
    ("key", "old", "new", "nearest"),
    [
        ("rotors.delay", "delay = 0.002 ", "delay = 0.0025 ", ("0.002 s", "0.003 s")),
        ("rotors.delay", "delay = 0.002 ", "delay = 0.0004 ", ("0 s", "0.001 s")),
    ],
)
def test_a_delay_between_physics_steps_is_refused_with_the_nearest_valid_values(
    key, old, new, nearest
):
    assert old in ROTOR_FAULT
    _refused(ROTOR_FAULT.replace(old, new, 1), key, new.split("=")[1].strip(), *nearest)


def test_a_sensor_delay_between_physics_steps_is_refused():
    text = PAPER.read_text().replace('latency = "none"', 'latency = "none"\ndelay = 0.0025', 1)
    _refused(text, "sensors.delay", "0.0025", "0.002 s", "0.003 s")


def test_whole_step_delays_pass_within_a_relative_tolerance():
    assert whole_steps_error(0.003, 0.001) is None  # 2.9999999999999996 steps in binary
    assert whole_steps_error(0.0, 0.001) is None
    assert whole_steps_error(0.002 * (1 + 1e-12), 0.001) is None
    assert whole_steps_error(0.002 * (1 + 1e-6), 0.001) is not None
    sc = parse_scenario(ROTOR_FAULT.replace("delay = 0.002 ", "delay = 0.003 ", 1), "s.toml")
    assert sc.file.rotors.delay == 0.003


def _sweep(tmp_path, param):
    base = tmp_path / "rf.toml"
    base.write_text(ROTOR_FAULT.replace("duration = 6.0", "duration = 2.1"))
    p = tmp_path / "sw.toml"
    p.write_text(
        f'name = "d"\nbase = "rf.toml"\nseed = 0\nruns = 2\ncontrollers = ["hinf"]\n'
        f"[[parameters]]\n{param}\n"
    )
    return p


def test_a_swept_delay_must_be_a_grid_of_whole_steps(tmp_path):
    from quad_ctrl.studies.sweep.schema import load_sweep

    with pytest.raises(ConfigError, match=r"rotors\.delay.*uniform"):
        load_sweep(_sweep(tmp_path, 'key = "rotors.delay"\ndist = "uniform"\nlow = 0\nhigh = 0.01'))
    with pytest.raises(ConfigError, match=r"0\.0015 s is 1\.5 physics steps"):
        load_sweep(
            _sweep(tmp_path, 'key = "sensors.delay"\ndist = "grid"\nvalues = [0.001, 0.0015]')
        )
    sw = load_sweep(
        _sweep(tmp_path, 'key = "rotors.delay"\ndist = "grid"\nvalues = [0.0, 0.001, 0.003]')
    )
    assert sw.file.parameters[0].values == (0.0, 0.001, 0.003)


@pytest.mark.parametrize("name", sorted(p.stem for p in SCENARIOS.glob("*.toml")))
def test_every_shipped_scenario_sets_up_without_stepping(name):
    sc = parse_scenario((SCENARIOS / f"{name}.toml").read_text(), str(SCENARIOS / f"{name}.toml"))
    authority = preflight(sc, [c.label for c in sc.controllers], set_up=True)
    if sc.file.vehicle.actuation == "rotors":
        assert authority is not None
        assert all(a["authority"] > 0 for a in authority["axes"].values())
    else:
        assert authority is None


def test_a_zero_time_step_in_the_file_is_refused(tmp_path):
    from conftest import ROOT

    from quad_ctrl.vehicle import inspect_vehicle

    text = (ROOT / "models" / "quadrotor" / "quadrotor.xml").read_text()
    p = tmp_path / "q.xml"
    p.write_text(text.replace('timestep="0.001"', 'timestep="0"', 1))
    with pytest.raises(ConfigError, match="timestep"):
        inspect_vehicle(str(p))


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
@pytest.mark.parametrize(
    "values",
    [[-1e308, 1e308], [1e308] * 5, [np.nan, np.inf, -np.inf], [5e-324, 0.0], [], [3.0] * 4],
)
def test_figure_ranges_stay_finite_on_degenerate_data(tmp_path, values):
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from quad_ctrl.outputs import figrange, figstyle

    y = np.array(values, dtype=float)
    lo, hi = figrange.bulk_limits([y])
    edges, _, _ = figstyle.shared_bin_edges([y])
    assert np.isfinite([lo, hi]).all() and hi > lo
    assert np.isfinite(edges).all() and np.all(np.diff(edges) > 0)
    fig, ax = plt.subplots()
    t = np.arange(y.size, dtype=float)
    ax.plot(t, y)
    figrange.bulk_ylim_with_inset(ax, [(t, y, {})])
    ok = figrange.finite_values([y])
    counts, _ = np.histogram(np.clip(ok, edges[0], edges[-1]), bins=edges)
    ax.stairs(counts, edges)
    fig.savefig(tmp_path / "f.png")
    plt.close(fig)
    assert counts.sum() == np.isfinite(y).sum()


def test_a_deeply_nested_summary_is_refused_by_plot(tmp_path):
    from quad_ctrl.outputs.plots import load_run_dir

    (tmp_path / "summary.json").write_text('{"runs":' + "[" * 100000 + "]" * 100000 + "}")
    with pytest.raises(OutputError, match="nested too deep"):
        load_run_dir(tmp_path)


@pytest.mark.slow
def test_validate_refuses_with_exit_2_and_no_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(ROTOR_FAULT.replace("delay = 0.002 ", "delay = 0.0025 ", 1))
    r = run_cli([sys.executable, "-m", "quad_ctrl.cli", "validate", str(bad)])
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and "rotors.delay" in r.stderr
    assert json.dumps(r.stderr)  # printable


def test_a_bandwidth_whose_gains_underflow_is_refused_naming_it():
    text = ROTOR_FAULT.replace("bandwidth = 10.0", "bandwidth = 1e-300", 1)
    _refused(text, "controllers.pid.bandwidth", "underflow")


def test_a_gain_check_that_overflows_is_a_refusal_naming_the_controller():
    # hinf's own check a c > b^2 J_max squares b: 1e308^2 is beyond floating point
    text = PAPER.read_text().replace("b = 2.0", "b = 1e308", 1)
    _refused(text, "controllers.hinf")


def test_a_time_step_whose_ratio_overflows_is_refused_naming_control_period():
    text = PAPER.read_text().replace("timestep = 0.001 ", "timestep = 1e-320 ", 1)
    _refused(text, "control.period")


def test_a_plant_inertia_beyond_mujocos_range_is_refused_naming_the_key():
    text = PAPER.read_text().replace("inertia_scale = 1.4", "inertia_scale = 1e300", 1)
    _refused(text, "plant.inertia_scale", "mjMAXVAL")


@pytest.mark.parametrize("name", [".", "..", "..."])
def test_a_name_of_only_dots_is_refused_it_names_no_output_folder(name):
    """`..` passed validate, then `run` wrote into runs/.. (the working folder's own files)."""
    text = PAPER.read_text().replace('name = "paper"', f'name = "{name}"')
    with pytest.raises(ConfigError, match=r"name: String should match pattern"):
        parse_scenario(text)
    parse_scenario(PAPER.read_text().replace('name = "paper"', 'name = "p.1"'))  # dots inside: fine


@pytest.mark.parametrize("kind", ["sweep", "tune"])
def test_a_sweep_or_tune_name_of_only_dots_is_refused(kind):
    import re

    from quad_ctrl.studies.sweep.schema import SweepFile
    from quad_ctrl.studies.tune.schema import TuneFile

    field = (SweepFile if kind == "sweep" else TuneFile).model_fields["name"]
    pattern = next(m.pattern for m in field.metadata if hasattr(m, "pattern"))
    for bad in (".", "..", "..."):
        assert not re.fullmatch(pattern, bad)
    for good in ("gust_mc", "gust_mc.v2", ".hidden", "a"):
        assert re.fullmatch(pattern, good)


def test_an_error_in_a_later_table_of_an_array_names_that_tables_line(tmp_path):
    """A typo in the second ``[[disturbances]]`` is reported at its own line, not the first's."""
    from quad_ctrl.scenario.messages import find_line

    text = (
        "[[disturbances]]\ntype = 'a'\nscale = 1\n"  # lines 1-3
        "[[disturbances]]\ntype = 'b'\nscale = 2\n"  # lines 4-6
        "[disturbances.extra]\nk = 3\n"  # lines 7-8: a sub-table of the second
        "[controllers.hinf]\na = [1, 2]\n"  # lines 9-10
    )
    assert find_line(text, ("disturbances", 0, "scale")) == 3
    assert find_line(text, ("disturbances", 1, "scale")) == 6
    assert find_line(text, ("disturbances", 1, "extra", "k")) == 8
    assert find_line(text, ("disturbances", 1, "nope")) == 4  # its table's header
    assert find_line(text, ("disturbances", 1)) == 4
    assert find_line(text, ("controllers", "hinf", "a", 1)) == 10  # an item: the key's line
    one = "[[disturbances]]\ntype = 'constant'\nframe = 'body'\nvalue = [0.1, 0.0, 0.0]\n"
    two = one.replace("frame = 'body'", "frame = 'bodyy'")  # a key both tables hold
    src = tmp_path / "two.toml"
    ctrl = '[controllers.c]\ncontroller = "hinf"\n'
    src.write_text(scenario_text(controllers=ctrl, disturbances=one + two))
    lines = src.read_text().splitlines()
    bad = lines.index("frame = 'bodyy'") + 1
    assert lines.index("frame = 'body'") + 1 < bad  # the first table's line comes first
    with pytest.raises(ConfigError) as err:
        load_scenario(src)
    assert f"two.toml:{bad}: disturbances[1].frame" in str(err.value)
