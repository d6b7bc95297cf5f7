"""Controllers log signals of their own: ``extra_signals``, ``Command.extra``, ``OUT_EXTRA``.

A controller declares its signals by name (and unit) on the class; the numpy form returns them
in ``Command.extra``, the compiled form writes them after the command in ``out``. The loop logs
them per control step: ``RunResult.extra``, CSV columns ``extra_<name>`` (written exactly) and
the recording's ``/<label>/extra/<name>``. Each value is checked here against what the law
itself produced (recorded by the numpy form; for the compiled form, quantities the log holds
independently: the law's own step count, the gyro reading and the time it was given).
"""

import copy
import io
import json
import math
import os
import sys
from contextlib import redirect_stdout
from typing import ClassVar

import numba
import numpy as np
import pytest
from conftest import PAPER, ROOT, run_cli, scenario_text

from quad_ctrl import CONTROLLERS, Command, Controller, ControllerParams, parse_scenario, run
from quad_ctrl.controllers.base import EXTRA_PREFIX, MAX_EXTRA_SIGNALS, check_extra_signals
from quad_ctrl.controllers.kernel_api import (
    OBS_GYRO,
    OBS_T,
    OUT_EXTRA,
    OUT_TORQUE,
    CompiledLaw,
)
from quad_ctrl.outputs.csvfile import BATTERY_COLUMNS, CSV_COLUMNS, ROTOR_COLUMNS, write_csv
from quad_ctrl.outputs.recording import SERIES, rrd_contents, write_rrd
from quad_ctrl.sim.loop import run_loop
from quad_ctrl.sim.runner import result_from_outcome

PLUGIN_DIR = ROOT / "examples" / "quad_ctrl_example_plugin"


# --------------------------------------------------------------------------------------------
# test-only controllers (registered per test, never left in the registry)


class _Params(ControllerParams):
    kd: float = 0.05
    nan_after: float = 1e9  # [s] the extra signal turns NaN from this time on
    bad: str = "none"  # the numpy form's mistake: none, shape, missing, unknown, absent, ...


class NumpyLogged(Controller):
    """tau = -kd omega; logs the time it was given and |tau|, remembering what it returned."""

    Params = _Params
    params: _Params
    extra_signals: ClassVar[tuple[str, ...]] = ("t_seen", "tau_norm")
    extra_units: ClassVar[tuple[str, ...]] = ("s", "N m")
    returned: ClassVar[list[dict[str, np.ndarray]]] = []

    def reset(self) -> None:
        NumpyLogged.returned = []

    def compute(self, obs):
        tau = -self.params.kd * obs.gyro_body
        n = tau.shape[0]
        extra = {
            "t_seen": np.full(n, obs.t),
            "tau_norm": np.sqrt(np.sum(tau * tau, axis=1)) * (1.0 + obs.t),
        }
        if obs.t >= self.params.nan_after - 1e-12:
            extra["tau_norm"] = np.full(n, np.nan)
        bad = self.params.bad
        if bad == "shape":
            extra["tau_norm"] = np.zeros((n, 2))
        elif bad == "missing":
            del extra["tau_norm"]
        elif bad == "unknown":
            extra["s_x"] = np.zeros(n)
        elif bad == "complex":
            extra["tau_norm"] = extra["tau_norm"] + 1j
        elif bad == "text":
            extra["tau_norm"] = np.full(n, "1.5")
        elif bad == "masked":  # what np.ma.masked_invalid makes of a value it hides
            extra["tau_norm"] = np.ma.masked_array(extra["tau_norm"], mask=np.ones(n, bool))
        elif bad == "int64":  # a counter beyond 2**53: float64 would round it
            extra["tau_norm"] = np.full(n, 2**63 - 1, dtype=np.int64)
        elif bad == "uint64":
            extra["tau_norm"] = np.full(n, 2**64 - 1, dtype=np.uint64)
        elif bad == "longdouble" and np.finfo(np.longdouble).nmant > 52:  # x86: 64-bit mantissa
            extra["tau_norm"] = np.full(n, np.longdouble(1) / 3)
        elif bad == "exact":  # each converts to float64 without change: logged as given
            extra["tau_norm"] = np.full(n, 2**60 + 2**8, dtype=np.int64)
            extra["t_seen"] = np.ma.masked_array(np.full(n, np.float16(0.1)), mask=False)
        NumpyLogged.returned.append({k: np.array(v, copy=True) for k, v in extra.items()})
        return Command(torque_body=tau, extra=None if bad == "absent" else extra)


@numba.njit(cache=True)
def _counting_law(obs, params, state, out):
    """tau = -kd omega; extras: its own call count, the gyro x and the time it was given."""
    state[0] += 1.0
    for j in range(3):
        out[OUT_TORQUE + j] = -params[0] * obs[OBS_GYRO + j]
    out[OUT_EXTRA] = state[0]
    out[OUT_EXTRA + 1] = obs[OBS_GYRO]
    out[OUT_EXTRA + 2] = math.nan if obs[OBS_T] >= params[1] - 1e-12 else obs[OBS_T]


@numba.njit(cache=True)
def _forgetful_law(obs, params, state, out):
    """tau = -kd omega; writes its first extra signal, never its second."""
    for j in range(3):
        out[OUT_TORQUE + j] = -params[0] * obs[OBS_GYRO + j]
    out[OUT_EXTRA] = obs[OBS_T]


class KernelLogged(Controller):
    """The compiled counting law (its numpy form is the same law, for the contract)."""

    Params = _Params
    params: _Params
    extra_signals: ClassVar[tuple[str, ...]] = ("calls", "gyro_x_seen", "t_seen")

    def reset(self) -> None:
        self.calls = 0.0

    def compute(self, obs):
        self.calls += 1.0
        n = obs.gyro_body.shape[0]
        t = np.nan if obs.t >= self.params.nan_after - 1e-12 else obs.t
        extra = {
            "calls": np.full(n, self.calls),
            "gyro_x_seen": obs.gyro_body[:, 0].copy(),
            "t_seen": np.full(n, t),
        }
        return Command(torque_body=-self.params.kd * obs.gyro_body, extra=extra)

    def compiled(self):
        p = np.array([self.params.kd, self.params.nan_after])
        return CompiledLaw(_counting_law, p, 1)


@pytest.fixture
def logged(monkeypatch):
    """``test_np_logged`` and ``test_kernel_logged`` in the controller registry, for one test."""
    CONTROLLERS.names()  # entry points loaded first: the fixture's entries are then removed
    for name, cls in (("test_np_logged", NumpyLogged), ("test_kernel_logged", KernelLogged)):
        monkeypatch.setitem(CONTROLLERS._items, name, cls)
        monkeypatch.setitem(CONTROLLERS._origin, name, "tests")


def _scenario(controller: str, *, duration: float = 0.2, omega: float = 1.5, **params):
    table = f'[controllers.c]\ncontroller = "{controller}"\n'
    table += "".join(f"{k} = {json.dumps(v)}\n" for k, v in params.items())
    text = scenario_text(
        controllers=table,
        duration=duration,
        period=0.002,
        initial=f"euler_zyx = [0.2, -0.1, 0.3]\nomega_body = [{omega}, -0.5, 0.2]",
    )
    return parse_scenario(text, "extra.toml")


def _csv(result, path):
    write_csv(result, path)
    lines = path.read_text().splitlines()
    return lines[0].split(","), [line.split(",") for line in lines[1:]]


# --------------------------------------------------------------------------------------------
# declarations


@pytest.mark.parametrize(
    ("attrs", "fragment"),
    [
        ({"extra_signals": ("s_x", "s_x")}, "extra signal 's_x' is declared twice"),
        ({"extra_signals": ("s x",)}, "extra signal 's x' is not a name"),
        ({"extra_signals": ("1s",)}, "extra signal '1s' is not a name"),
        ({"extra_signals": ("s" * 33,)}, "is not a name"),
        ({"extra_signals": "s_x"}, "extra_signals must be a sequence (tuple or list) of strings"),
        ({"extra_signals": {"s_x"}}, "extra_signals must be a sequence (tuple or list) of strings"),
        (
            {"extra_signals": ("s_x", "S_x")},
            "extra signals 's_x' and 'S_x' differ only in case",
        ),
        ({"extra_signals": ["ab", "x", "AB"]}, "extra signals 'ab' and 'AB' differ only in case"),
        ({"extra_signals": (3,)}, "extra_signals must hold strings"),
        (
            {"extra_signals": tuple(f"s{i}" for i in range(MAX_EXTRA_SIGNALS + 1))},
            f"declares {MAX_EXTRA_SIGNALS + 1} signals, at most {MAX_EXTRA_SIGNALS}",
        ),
        (
            {"extra_signals": ("a", "b"), "extra_units": ("rad",)},
            "extra_units has 1 entries for 2 extra_signals",
        ),
        ({"extra_signals": ("a",), "extra_units": ("N,m",)}, "the unit of extra signal 'a'"),
    ],
)
def test_a_bad_declaration_fails_where_the_class_is_defined_naming_it(attrs, fragment):
    with pytest.raises(ValueError, match="controller class BadLogger: ") as info:
        type("BadLogger", (NumpyLogged,), dict(attrs))
    assert fragment in str(info.value)


def test_a_list_declaration_is_accepted_and_kept_as_a_tuple(logged, monkeypatch):
    # users write lists: the class holds the tuple it means, and the run logs the signals
    cls = type("ListLogger", (NumpyLogged,), {"extra_signals": ["t_seen", "tau_norm"]})
    cls.extra_units = ["s", "N m"]  # set after definition: checked again when the run is set up
    assert cls.extra_signals == ("t_seen", "tau_norm")
    assert check_extra_signals(cls) == (("t_seen", "tau_norm"), ("s", "N m"))
    monkeypatch.setitem(CONTROLLERS._items, "test_list_logged", cls)
    monkeypatch.setitem(CONTROLLERS._origin, "test_list_logged", "tests")
    r = run(_scenario("test_list_logged", duration=0.02), "c")
    assert r.completed and r.extra_units == {"t_seen": "s", "tau_norm": "N m"}
    assert r.extra["t_seen"].tobytes() == r.t.tobytes()


def test_extra_columns_cannot_clash_with_fixed_columns_or_entities():
    fixed = [*CSV_COLUMNS, *ROTOR_COLUMNS, *BATTERY_COLUMNS]
    assert not [c for c in fixed if c.startswith(EXTRA_PREFIX)]
    assert "extra" not in SERIES  # the recording's /<label>/extra/<name> is theirs alone
    assert check_extra_signals(NumpyLogged) == (("t_seen", "tau_norm"), ("s", "N m"))
    names, units = check_extra_signals(KernelLogged)
    assert names == ("calls", "gyro_x_seen", "t_seen") and units == (None, None, None)
    assert check_extra_signals(Controller) == ((), ())


def test_a_declaration_changed_after_definition_is_refused_when_the_run_is_set_up(
    logged, monkeypatch
):
    monkeypatch.setattr(NumpyLogged, "extra_signals", ("dup", "dup"))
    r = run(_scenario("test_np_logged"), "c")
    assert r.termination == "controller_error" and len(r.t) == 0
    assert "extra signal 'dup' is declared twice" in r.message and "'c'" in r.message


# --------------------------------------------------------------------------------------------
# the numpy form


def test_numpy_form_values_reach_the_result_and_csv_exactly(logged, tmp_path):
    r = run(_scenario("test_np_logged"), "c")
    assert r.completed
    got = NumpyLogged.returned
    assert len(got) == len(r.t) == 100
    for name in ("t_seen", "tau_norm"):
        want = np.concatenate([g[name] for g in got])
        assert r.extra[name].tobytes() == want.tobytes()  # bit for bit, step by step
    assert r.extra_units == {"t_seen": "s", "tau_norm": "N m"}
    # row k holds what the law returned at control step k: the time it was given is the row's
    assert r.extra["t_seen"].tobytes() == r.t.tobytes()
    header, rows = _csv(r, tmp_path / "c.csv")
    assert header[-2:] == ["extra_t_seen", "extra_tau_norm"]
    assert header[: len(CSV_COLUMNS)] == list(CSV_COLUMNS)  # the fixed columns unmoved
    for j, name in enumerate(("t_seen", "tau_norm")):
        col = np.array([float(row[len(header) - 2 + j]) for row in rows])
        assert col.tobytes() == r.extra[name].tobytes()  # 17 digits: the float64 itself


def test_a_controller_without_extras_writes_the_csv_it_always_did(tmp_path):
    sc = parse_scenario(
        PAPER.read_text().replace("duration = 10.0", "duration = 0.05"), "paper.toml"
    )
    r = run(sc, "composite")
    assert r.extra == {} and r.extra_units == {}
    header, _ = _csv(r, tmp_path / "p.csv")
    assert header == list(CSV_COLUMNS) + list(ROTOR_COLUMNS) * (r.rotor_thrust is not None)


@pytest.mark.parametrize(
    ("bad", "fragment"),
    [
        ("shape", "returned extra signal 'tau_norm' of shape (1, 2), expected (1,)"),
        ("missing", "did not return its extra signal 'tau_norm' in Command.extra"),
        ("unknown", "returned extra signal 's_x', not one of extra_signals"),
        ("absent", "returned no Command.extra; the class declares extra_signals"),
        # the imaginary part is never dropped in silence (numpy's cast would only warn)
        ("complex", "returned extra signal 'tau_norm' of dtype complex128, expected real numbers"),
        ("text", "returned extra signal 'tau_norm' of dtype <U3, expected real numbers"),
        # the log has no missing values: the data under a mask is never logged as measured
        ("masked", "returned extra signal 'tau_norm' as a masked array with 1 masked value(s)"),
        # float64 holds integers exactly only to 2**53: a rounded counter is refused, not logged
        (
            "int64",
            "'tau_norm' holding 9223372036854775807 (int64), which float64 cannot hold "
            "exactly (it would be logged as 9.223372036854776e+18)",
        ),
        (
            "uint64",
            "'tau_norm' holding 18446744073709551615 (uint64), which float64 cannot "
            "hold exactly (it would be logged as 1.8446744073709552e+19)",
        ),
    ],
)
def test_a_wrong_return_ends_the_run_naming_the_controller_and_the_signal(logged, bad, fragment):
    r = run(_scenario("test_np_logged", bad=bad), "c")
    assert r.termination == "controller_error" and r.termination_time == 0.0
    assert r.message.startswith("controller 'c' raised at t = 0 s: in compute(): ValueError: ")
    assert fragment in r.message


@pytest.mark.skipif(np.finfo(np.longdouble).nmant <= 52, reason="longdouble is float64 here")
def test_a_longdouble_extra_that_float64_would_round_is_refused(logged):
    r = run(_scenario("test_np_logged", bad="longdouble"), "c")
    assert r.termination == "controller_error" and r.termination_time == 0.0
    assert "controller 'c'" in r.message and "extra signal 'tau_norm' holding 0.333" in r.message
    assert "(it would be logged as 0.3333333333333333)" in r.message


def test_extras_that_convert_exactly_are_logged_as_the_values_returned(logged):
    # an int64 beyond 2**53 that float64 holds (2**60 + 2**8), and a float16 (0.1 in float16
    # is 0.0999755859375 exactly) in a masked array hiding nothing: logged without change
    r = run(_scenario("test_np_logged", bad="exact"), "c")
    assert r.completed and len(r.t) == 100
    assert np.all(r.extra["tau_norm"] == 2.0**60 + 2.0**8)
    assert int(r.extra["tau_norm"][0]) == 2**60 + 2**8
    assert np.all(r.extra["t_seen"] == 0.0999755859375)


def test_a_run_that_fails_at_its_first_step_writes_a_csv_of_no_rows(logged, tmp_path):
    # the CSV writer sizes the extra columns by the declaration, not by the rows (there are none)
    r = run(_scenario("test_np_logged", bad="shape"), "c")
    assert r.termination == "controller_error" and len(r.t) == 0
    header, rows = _csv(r, tmp_path / "c.csv")
    assert header[-2:] == ["extra_t_seen", "extra_tau_norm"] and rows == []


@pytest.mark.slow  # compiles a law of its own (17 s at load 11)
def test_an_extra_the_compiled_law_never_writes_ends_the_run_naming_it(logged, monkeypatch):
    # the loop sets the extra slots to NaN before each call: an unwritten one is no silent 0
    monkeypatch.setattr(
        KernelLogged, "compiled", lambda self: CompiledLaw(_forgetful_law, np.array([0.05]), 0)
    )
    monkeypatch.setattr(KernelLogged, "extra_signals", ("t_seen", "never"))
    r = run(_scenario("test_kernel_logged"), "c")
    assert r.termination == "controller_nonfinite" and r.termination_time == 0.0
    assert r.message == "controller 'c' returned a non-finite extra signal 'never' at t = 0 s"


def test_extras_without_a_declaration_are_refused(logged, monkeypatch):
    monkeypatch.setattr(NumpyLogged, "extra_signals", ())
    monkeypatch.setattr(NumpyLogged, "extra_units", ())
    r = run(_scenario("test_np_logged"), "c")
    assert r.termination == "controller_error"
    assert "returned Command.extra ['t_seen', 'tau_norm'] but the class declares no" in r.message


@pytest.mark.parametrize("force_python", [True, False], ids=["numpy", "compiled"])
@pytest.mark.slow
def test_a_non_finite_extra_ends_the_run_naming_it(logged, force_python):
    name = "test_kernel_logged"
    r = run(_scenario(name, nan_after=0.05), "c", force_python=force_python)
    assert r.termination == "controller_nonfinite"
    assert r.termination_time == pytest.approx(0.05, abs=1e-12)
    assert r.message == "controller 'c' returned a non-finite extra signal 't_seen' at t = 0.05 s"
    assert len(r.t) == 25 and np.all(np.isfinite(r.extra["t_seen"]))  # rows before it


# --------------------------------------------------------------------------------------------
# the compiled form


@pytest.mark.slow
def test_compiled_form_values_reach_the_result_exactly_per_step(logged, tmp_path):
    sc = _scenario("test_kernel_logged")
    r = run(sc, "c")
    assert r.completed and len(r.t) == 100
    # what the law filled: its own call count, and the gyro reading and time it was given
    assert r.extra["calls"].tobytes() == np.arange(1.0, 101.0).tobytes()
    assert r.extra["gyro_x_seen"].tobytes() == r.gyro_meas_body[:, 0].tobytes()
    assert r.extra["t_seen"].tobytes() == r.t.tobytes()
    assert r.extra_units == {"calls": None, "gyro_x_seen": None, "t_seen": None}
    header, rows = _csv(r, tmp_path / "k.csv")
    assert header[-3:] == ["extra_calls", "extra_gyro_x_seen", "extra_t_seen"]
    gyro = np.array([float(row[header.index("extra_gyro_x_seen")]) for row in rows])
    assert gyro.tobytes() == r.gyro_meas_body[:, 0].tobytes()
    # the numpy form of the same law: the same trajectory and signals
    p = run(sc, "c", force_python=True)
    for key in r.extra:
        assert p.extra[key].tobytes() == r.extra[key].tobytes(), key
    assert p.quat_wxyz.tobytes() == r.quat_wxyz.tobytes()


@pytest.mark.parametrize("force_python", [True, False], ids=["numpy", "compiled"])
@pytest.mark.slow
def test_a_batch_records_each_vehicles_own_extras(logged, force_python):
    omegas = (0.5, 1.5, -2.0)
    runs = [(_scenario("test_kernel_logged", omega=w), "c") for w in omegas]
    outs = run_loop(runs, record=True, force_python=force_python)
    assert len(outs) == 3
    alone = [result_from_outcome(o) for o in run_loop(runs, record=True, batch=False)]
    for o, one in zip(outs, alone, strict=True):
        r = result_from_outcome(o)
        assert r.completed and r.extra["calls"].tobytes() == np.arange(1.0, 101.0).tobytes()
        assert r.extra["gyro_x_seen"].tobytes() == r.gyro_meas_body[:, 0].tobytes()
        assert r.extra["gyro_x_seen"].tobytes() == one.extra["gyro_x_seen"].tobytes()
    assert len({result_from_outcome(o).extra["gyro_x_seen"][0] for o in outs}) == 3


@pytest.mark.slow
def test_metrics_only_batches_run_logging_laws_and_keep_no_log(logged):
    """Sweeps and run_many keep metrics rows only: no per-step signal, extras included."""
    from quad_ctrl import run_many

    scs = [_scenario("test_kernel_logged", omega=w) for w in (0.5, 1.5)]
    rows = run_many(scs, "c")
    assert [row["termination"] for row in rows] == ["completed", "completed"]
    assert not [k for k in rows[0] if k.startswith(EXTRA_PREFIX)]
    outs = run_loop([(sc, "c") for sc in scs], record=False)
    assert all(
        o.log is None and o.extra_signals == ("calls", "gyro_x_seen", "t_seen") for o in outs
    )
    recorded = run(scs[1], "c")
    assert rows[1]["iae"] == recorded.metrics.iae  # the same run, recorded or not


# --------------------------------------------------------------------------------------------
# the example plugin, the recording, the CLI


@pytest.fixture
def example_plugin(monkeypatch):
    """The example plugin's controllers as installed entry points (the source tree's)."""
    monkeypatch.syspath_prepend(str(PLUGIN_DIR))
    sys.modules.pop("quad_ctrl_example_plugin", None)
    import quad_ctrl_example_plugin as plug

    CONTROLLERS.names()
    for name, cls in (
        ("example_qpd", plug.QuaternionPD),
        ("example_qpd_logged", plug.QuaternionPDLogged),
    ):
        if name not in CONTROLLERS._items:
            monkeypatch.setitem(CONTROLLERS._items, name, cls)
            monkeypatch.setitem(CONTROLLERS._origin, name, "tests: example plugin")
    yield plug
    sys.modules.pop("quad_ctrl_example_plugin", None)


def _example_scenario(duration: float = 1.0):
    text = (PLUGIN_DIR / "example_qpd.toml").read_text()
    text = text.replace('controller = "example_qpd"', 'controller = "example_qpd_logged"')
    return parse_scenario(text.replace("duration = 5.0", f"duration = {duration}"), "qpd.toml")


@pytest.mark.slow
def test_example_plugin_logs_its_error_norm_in_both_forms(example_plugin):
    from quad_ctrl.rotations import geodesic_angle

    sc = _example_scenario()
    kern, numpy_form = run(sc, "qpd"), run(sc, "qpd", force_python=True)
    assert kern.completed and numpy_form.completed
    assert kern.extra_units == {"qerr_norm": "-"}
    # the same operations in the same order: the two forms agree bit for bit
    assert kern.extra["qerr_norm"].tobytes() == numpy_form.extra["qerr_norm"].tobytes()
    # |q_vec| = sin(theta / 2) of the error between the attitude the law saw and its reference
    theta = geodesic_angle(kern.quat_est_wxyz, kern.quat_ref_wxyz)
    np.testing.assert_allclose(kern.extra["qerr_norm"], np.sin(theta / 2), rtol=0, atol=1e-12)
    # logging leaves the law as it was: the unlogged example flies the same trajectory
    plain = copy.deepcopy(sc.raw)
    plain["controllers"]["qpd"]["controller"] = "example_qpd"
    unlogged = run(parse_scenario_from(plain), "qpd")
    assert unlogged.quat_wxyz.tobytes() == kern.quat_wxyz.tobytes() and unlogged.extra == {}


def parse_scenario_from(raw):
    from quad_ctrl.scenario import scenario_from_data

    return scenario_from_data(raw, "qpd.toml")


def test_the_margins_linearise_a_logging_law_as_the_plain_one(example_plugin):
    from quad_ctrl.studies.margins.law import linearise_law

    sc = _example_scenario()
    raw = copy.deepcopy(sc.raw)
    raw["controllers"]["qpd"]["controller"] = "example_qpd"
    q = np.array([1.0, 0.0, 0.0, 0.0])
    args = (q, q, np.array([0.0, 0.0, 9.81]))
    logged_law = linearise_law(sc, "qpd", *args)
    plain_law = linearise_law(parse_scenario_from(raw), "qpd", *args)
    assert not isinstance(logged_law, str), logged_law
    for part in ("a", "b", "c", "d"):
        np.testing.assert_array_equal(getattr(logged_law, part), getattr(plain_law, part))


@pytest.mark.slow
def test_the_recording_has_an_entity_per_extra_signal(example_plugin, tmp_path):
    sc = _example_scenario(duration=0.2)
    results = {"qpd": run(sc, "qpd"), "hinf": run(sc, "hinf")}
    path = tmp_path / "x.rrd"
    write_rrd(path, sc, results)
    contents = rrd_contents(path)
    rows = contents[("/qpd/extra/qerr_norm", False)]
    assert len(rows) == len(results["qpd"].t) == 100
    static = " ".join(contents[("/qpd/extra/qerr_norm", True)])
    assert "qpd qerr_norm [-]" in static  # the series is named with its declared unit
    assert not [k for k in contents if k[0].startswith("/hinf/extra")]
    values = sorted(float(v) for v in results["qpd"].extra["qerr_norm"])
    logged_text = " ".join(rows)
    assert repr(values[-1]) in logged_text and repr(values[0]) in logged_text


@pytest.mark.slow
def test_cli_run_writes_the_extra_column_plot_reads_it_list_names_it(example_plugin, tmp_path):
    from quad_ctrl.cli import main

    scenario = tmp_path / "qpd.toml"
    text = (PLUGIN_DIR / "example_qpd.toml").read_text().replace("duration = 5.0", "duration = 0.1")
    scenario.write_text(text.replace('"example_qpd"', '"example_qpd_logged"'))
    out = tmp_path / "o"
    assert main(["run", str(scenario), "--out", str(out)]) == 0
    header = (out / "qpd.csv").read_text().splitlines()[0].split(",")
    assert (
        header[-1] == "extra_qerr_norm"
        and "extra_qerr_norm" not in ((out / "hinf.csv").read_text().splitlines()[0])
    )
    runs = json.loads((out / "summary.json").read_text())["runs"]
    assert runs["qpd"]["extra_signals"] == {"qerr_norm": "-"}  # name -> unit, CSV order
    assert "extra_signals" not in runs["hinf"]
    # the run folder with its extra column stays readable: plot draws it again
    assert main(["plot", str(out), "--out", str(tmp_path / "figs")]) == 0
    assert (tmp_path / "figs" / "attitude.png").stat().st_size > 0
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main(["list", "--json"]) == 0
    listed = json.loads(buf.getvalue())["extra_signals"]
    assert listed["example_qpd_logged"] == [
        {"name": "qerr_norm", "unit": "-", "csv_column": "extra_qerr_norm"}
    ]
    assert "example_qpd" not in listed and "composite" not in listed


BAD_PLUGIN = """
from typing import ClassVar
from quad_ctrl import Command, Controller, ControllerParams

class P(ControllerParams):
    pass

class Twice(Controller):
    Params = P
    extra_signals: ClassVar[tuple] = NAMES
    def reset(self):
        pass
    def compute(self, obs):
        return Command(torque_body=0 * obs.gyro_body)
"""


@pytest.mark.parametrize(
    ("names", "fragment"),
    [
        (("s_x", "s_x"), "extra signal 's_x' is declared twice"),
        (("s_x", "S_x"), "extra signals 's_x' and 'S_x' differ only in case"),
    ],
)
@pytest.mark.slow
def test_a_bad_declaration_in_an_installed_plugin_is_exit_2_naming_it(tmp_path, names, fragment):
    site = tmp_path / "site"
    site.mkdir()
    (site / "twice_plugin.py").write_text(BAD_PLUGIN.replace("NAMES", repr(names)))
    dist = site / "twice_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: twice-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[quad_ctrl.controllers]\ntwice = twice_plugin:Twice\n")
    scenario = tmp_path / "s.toml"
    text = PAPER.read_text().replace("duration = 10.0", "duration = 0.05")
    scenario.write_text(text + '\n[controllers.tw]\ncontroller = "twice"\n')
    env = {**os.environ, "PYTHONPATH": f"{site}{os.pathsep}{ROOT}", "MUJOCO_GL": "egl"}
    r = run_cli([sys.executable, "-m", "quad_ctrl.cli", "validate", str(scenario)], env=env)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "controllers.tw: controller plugin 'twice'" in r.stderr
    assert f"controller class Twice: {fragment}" in r.stderr
