"""Third-party controllers through the ``quad_ctrl.controllers`` entry-point group."""

import importlib.metadata
import json
import os
import re
import sys

import numba
import numpy as np
import pytest
from conftest import PAPER, ROOT, run_cli, scenario_text
from pydantic import Field, field_validator

from quad_ctrl import (
    CONTROLLERS,
    Command,
    ConfigError,
    Controller,
    ControllerParams,
    parse_scenario,
    run,
)
from quad_ctrl.controllers.kernel_api import OBS_GYRO, OUT_TORQUE, CompiledLaw
from quad_ctrl.disturbances import DISTURBANCES, Disturbance, DisturbanceParams
from quad_ctrl.errors import PluginError
from quad_ctrl.registry import Registry
from quad_ctrl.sim import loop as loop_mod
from quad_ctrl.sim.loop import run_loop

PLUGIN_DIR = ROOT / "examples" / "quad_ctrl_example_plugin"


@pytest.fixture
def plugin_registry(monkeypatch):
    """A fresh controller registry that sees the example plugin as an installed entry point."""
    monkeypatch.syspath_prepend(str(PLUGIN_DIR))
    ep = importlib.metadata.EntryPoint(
        name="example_qpd",
        value="quad_ctrl_example_plugin:QuaternionPD",
        group="quad_ctrl.controllers",
    )
    real = importlib.metadata.entry_points

    def fake(**kw):
        if kw.get("group") == "quad_ctrl.controllers":
            return importlib.metadata.EntryPoints([ep])
        return real(**kw)

    monkeypatch.setattr(importlib.metadata, "entry_points", fake)
    from quad_ctrl.controllers import registry as reg_mod
    from quad_ctrl.controllers.laws.hinf import CompositeController, HinfController

    fresh = Registry("controller", entry_point_group="quad_ctrl.controllers")
    fresh.add("hinf", HinfController)
    fresh.add("composite", CompositeController)
    monkeypatch.setattr(reg_mod.CONTROLLERS, "_items", fresh._items)
    monkeypatch.setattr(reg_mod.CONTROLLERS, "_origin", fresh._origin)
    monkeypatch.setattr(reg_mod.CONTROLLERS, "_loaded_entry_points", False)
    yield reg_mod.CONTROLLERS
    sys.modules.pop("quad_ctrl_example_plugin", None)


@pytest.mark.slow
def test_plugin_is_listed_validated_and_flies(plugin_registry):
    assert "example_qpd" in plugin_registry.names()
    assert "entry point" in plugin_registry.origin("example_qpd")
    text = (PLUGIN_DIR / "example_qpd.toml").read_text()
    sc = parse_scenario(text, "example_qpd.toml")
    r = run(sc, "qpd")
    assert r.completed and r.metrics.final_error < 0.05
    # the plugin's own schema is applied: kd must be > 0, unknown keys refused
    with pytest.raises(ConfigError, match=r"controllers\.qpd\.kd: Input should be greater than 0"):
        parse_scenario(text.replace("kd = 0.1", "kd = -0.1"), "bad.toml")
    with pytest.raises(ConfigError, match=r"controllers\.qpd\.ki: unknown key"):
        parse_scenario(text.replace("kd = 0.1", "kd = 0.1\nki = 1.0"), "bad.toml")


def test_plugin_cannot_shadow_a_builtin(monkeypatch):
    ep = importlib.metadata.EntryPoint(name="hinf", value="os:getcwd", group="g")
    monkeypatch.setattr(
        importlib.metadata, "entry_points", lambda **kw: importlib.metadata.EntryPoints([ep])
    )
    reg = Registry("controller", entry_point_group="g")
    reg.add("hinf", object)
    assert reg.get("hinf") is object
    # not dropped silently: reported, with the reason
    assert [(e["name"], e["entry_point"], e["error"]) for e in reg.errors] == [
        ("hinf", "os:getcwd", "name 'hinf' is a built-in controller (built-ins win)")
    ]


@pytest.mark.slow
def test_example_plugin_numpy_and_compiled_forms_fly_the_same_trajectory(plugin_registry):
    sc = parse_scenario((PLUGIN_DIR / "example_qpd.toml").read_text(), "example_qpd.toml")
    kernel = run(sc, "qpd")
    numpy_form = run(sc, "qpd", force_python=True)
    assert kernel.completed and numpy_form.completed
    import numpy as np

    np.testing.assert_allclose(kernel.quat_wxyz, numpy_form.quat_wxyz, rtol=0, atol=1e-12)
    np.testing.assert_allclose(kernel.torque_body, numpy_form.torque_body, rtol=0, atol=1e-12)
    assert kernel.metrics.final_error < 0.05  # the PD settles against the constant torque


# --------------------------------------------------------------------------------------------
# plugins cannot break the host: every call into plugin code is checked or isolated


def _hostile_text(name: str, k: float = 1.0, omega: float = 0.0) -> str:
    """Controller ``c`` = plugin ``name`` with gain ``k``, from a tilt and a roll rate ``omega``."""
    return scenario_text(
        controllers=f'[controllers.c]\ncontroller = "{name}"\nk = {float(k)!r}',
        duration=0.1, seed=0, name="hostile", period=0.002,
        initial=f"euler_zyx = [0.3, -0.2, 0.4]\nomega_body = [{float(omega)!r}, 0.0, 0.0]",
    )  # fmt: skip


def _scenario(name: str, k: float = 1.0, omega: float = 0.0):
    return parse_scenario(_hostile_text(name, k, omega), "hostile.toml")


class GainParams(ControllerParams):
    k: float = Field(gt=0, description="rate gain [N m s/rad] x 0.01")

    @field_validator("k")
    @classmethod
    def _bug_above_5(cls, v: float) -> float:
        if v > 5.0:
            raise ZeroDivisionError("Params bug")  # not a validation error: the plugin's bug
        return v


class RateDamper(Controller):
    """tau = -0.01 k omega (numpy); raises in reset for k > 3, in compute for k in (2, 3]."""

    Params = GainParams
    params: GainParams

    def reset(self) -> None:
        if self.params.k > 3.0:
            raise RuntimeError("reset bug")

    def compute(self, obs):
        if self.params.k > 2.0:
            raise RuntimeError("compute bug")
        if np.any(np.abs(obs.gyro_body[:, 0]) > 1.0):  # for some vehicles of a batch only
            raise ValueError("rate bug")
        return Command(torque_body=-0.01 * self.params.k * obs.gyro_body)


@numba.njit(cache=False)
def _damper_law(obs, params, state, out):
    if params[0] > 2.0:
        raise ValueError("law bug")
    for j in range(3):
        out[OUT_TORQUE + j] = -0.01 * params[0] * obs[OBS_GYRO + j]


@numba.njit(cache=False)
def _two_argument_law(obs, params):
    pass


@numba.njit(cache=False)
def _returning_law(obs, params, state, out):
    return obs[:3] * 2.0


class CompiledDamper(RateDamper):
    """The same damper as a compiled law (state_size from the class)."""

    state_size = 0
    law = _damper_law

    def reset(self) -> None:
        pass

    def compiled(self):
        return CompiledLaw(type(self).law, np.array([self.params.k]), type(self).state_size)


class TwoArgumentLaw(CompiledDamper):
    law = _two_argument_law


class ReturningLaw(CompiledDamper):
    law = _returning_law


class HugeState(CompiledDamper):
    state_size = 2**40  # 8 TiB per vehicle


class MegaState(CompiledDamper):
    state_size = 1_000_000  # 8 MB per vehicle


class BadInertia(RateDamper):
    """Its nominal_inertia() is two numbers."""

    def reset(self) -> None:
        pass

    def nominal_inertia(self):
        return [1.0, 2.0]


class Loud(Controller):
    """Prints from every call quad_ctrl makes into it (Params, reset, compute, compiled law)."""

    class Params(ControllerParams):
        k: float  # required: the generic contract tests skip these hostile plugins

        @field_validator("k")
        @classmethod
        def _loud(cls, v: float) -> float:
            print("LOUD-params")
            return v

    def reset(self) -> None:
        print("LOUD-reset")
        os.write(1, b"LOUD-fd\n")

    def compute(self, obs):
        print("LOUD-compute")
        return Command(torque_body=np.zeros_like(obs.gyro_body))


@numba.njit(cache=False)
def _loud_law(obs, params, state, out):
    print("LOUD-law")


class LoudCompiled(Loud):
    def compiled(self):
        print("LOUD-compiled")
        return CompiledLaw(_loud_law, np.zeros(1), 0)


def test_a_controller_whose_reset_raises_ends_only_its_run_as_controller_error():
    good, bad = run_loop(
        [(_scenario("test_damper", 1.0), "c"), (_scenario("test_damper", 4.0), "c")]
    )
    assert good.termination == "completed"
    assert bad.termination == "controller_error" and bad.termination_time == 0.0
    assert "in reset(): RuntimeError: reset bug" in bad.message and "test_damper" in bad.message


def test_a_controller_whose_inertia_model_is_no_inertia_fails_before_its_run():
    (o,) = run_loop([(_scenario("test_bad_inertia"), "c")])
    assert o.termination == "controller_error" and o.termination_time == 0.0
    assert "nominal_inertia() must return None or 3 finite moments [kg m^2], got [1.0, 2.0]" in (
        o.message
    )


def test_a_controller_whose_params_raise_is_refused_naming_the_plugin():
    with pytest.raises(
        ConfigError,
        match=r"controllers\.c: controller 'test_damper' \(hostile tests\) "
        r"raised in its Params: ZeroDivisionError: Params bug",
    ):
        _scenario("test_damper", 6.0)


@pytest.mark.slow
def test_in_a_batch_only_the_runs_whose_python_controller_raised_fail():
    # one batch (same law and parameters), two shards; the law raises whenever a vehicle of its
    # call has |gyro_x| > 1 rad/s: at t = 0 exactly the runs started faster than that
    omegas = [1.5 if k % 23 == 7 else 0.2 + 0.001 * k for k in range(130)]
    runs = [(_scenario("test_damper", 1.0, w), "c") for w in omegas]
    outs = run_loop(runs)
    failed = [k for k, o in enumerate(outs) if o.termination != "completed"]
    assert failed == [k for k, w in enumerate(omegas) if w > 1.0]
    for k in failed:
        assert outs[k].termination == "controller_error" and outs[k].termination_time == 0.0
        assert "in compute(): ValueError: rate bug" in outs[k].message
    # the runs that completed are the same numbers as each run alone
    for k in (0, 64, 129):
        alone = run_loop([runs[k]], batch=False)[0]
        np.testing.assert_array_equal(outs[k].quat_final_wxyz, alone.quat_final_wxyz)


@pytest.mark.parametrize(
    ("name", "fragment"),
    [
        ("test_damper", "in compute(): RuntimeError: compute bug"),
        ("test_compiled_damper", "in its compiled law: ValueError: law bug"),
    ],
)
@pytest.mark.slow
def test_in_a_256_run_batch_exactly_the_runs_whose_gain_makes_the_law_raise_fail(name, fragment):
    gains = [2.5 if k % 37 == 5 else 1.0 + k / 512 for k in range(256)]
    outs = run_loop([(_scenario(name, g, 0.3), "c") for g in gains])
    terms = [o.termination for o in outs]
    assert terms == ["controller_error" if g > 2.0 else "completed" for g in gains]
    for o, g in zip(outs, gains, strict=True):
        if g > 2.0:
            assert fragment in o.message and o.termination_time == 0.0
    alone = run_loop([(_scenario(name, gains[100], 0.3), "c")], batch=False)[0]
    np.testing.assert_array_equal(outs[100].quat_final_wxyz, alone.quat_final_wxyz)


@pytest.mark.parametrize(
    ("name", "fragment"),
    [
        (
            "test_two_argument_law",
            "compiled law _two_argument_law does not compile for law(obs, params, state, out)",
        ),
        ("test_returning_law", "compiled law _returning_law returns array(float64, 1d, C)"),
    ],
)
def test_a_compiled_law_off_the_contract_is_refused_naming_it(name, fragment):
    (o,) = run_loop([(_scenario(name), "c")])
    assert o.termination == "controller_error" and o.termination_time == 0.0
    assert fragment in o.message and name in o.message and "Traceback" not in o.message


@pytest.mark.slow
def test_a_compiled_law_state_over_the_budget_is_refused_and_batches_are_split(monkeypatch):
    (o,) = run_loop([(_scenario("test_huge_state"), "c")])
    assert o.termination == "controller_error"
    assert "state_size = 1099511627776" in o.message and "test_huge_state" in o.message
    assert "budget of 1024 MiB" in o.message  # a quarter of the default 4 GiB cap
    sizes = []
    real = loop_mod._Group.__init__

    def spy(self, members, *a, **kw):
        sizes.append(len(members))
        real(self, members, *a, **kw)

    monkeypatch.setattr(loop_mod._Group, "__init__", spy)
    runs = [(_scenario("test_mega_state", 1.0, 0.1 * k), "c") for k in range(5)]
    # --max-memory 64M: 16 MiB of law state per batch, 8 MB per vehicle: two vehicles a batch
    outs = run_loop(runs, max_memory=64 * 2**20)
    assert sizes == [2, 2, 1]
    assert [o.termination for o in outs] == ["completed"] * 5
    sizes.clear()
    alone = run_loop(runs, batch=False)
    assert sizes == [1] * 5
    for a, b in zip(outs, alone, strict=True):
        np.testing.assert_array_equal(a.quat_final_wxyz, b.quat_final_wxyz)


@pytest.mark.parametrize("name", ["test_loud", "test_loud_compiled"])
@pytest.mark.slow
def test_what_a_plugin_prints_goes_to_stderr_never_to_stdout(capfd, name):
    sc = _scenario(name)
    run_loop([(sc, "c")])
    run_loop([(sc, "c")] * 3)  # a batch
    out, err = capfd.readouterr()
    assert out == ""
    assert "LOUD-params" in err and ("LOUD-law" in err if "compiled" in name else True)
    if name == "test_loud":
        assert {"LOUD-reset", "LOUD-fd", "LOUD-compute"} <= set(err.split())
    else:
        assert "LOUD-compiled" in err


HOSTILE_MODULE = """
import os
import sys
from quad_ctrl import Command, Controller, ControllerParams
print("hello from a plugin's import")
os.write(1, b"and from its file descriptor\\n")
NOT_A_CLASS = 3
class NotAController:
    Params = ControllerParams
class NoParams(Controller):
    Params = dict
    def reset(self): pass
    def compute(self, obs): pass
class Loud(Controller):
    def reset(self):
        print("loud reset")
    def compute(self, obs):
        print("loud compute")
        return Command(torque_body=-0.01 * obs.gyro_body)
"""
LOUD_TABLE = '\n[controllers.loud]\ncontroller = "loud"\n'
HOSTILE_ENTRY_POINTS = """[quad_ctrl.controllers]
notclass = hostile_qc_plugin:NOT_A_CLASS
notctrl = hostile_qc_plugin:NotAController
noparams = hostile_qc_plugin:NoParams
loud = hostile_qc_plugin:Loud

[quad_ctrl.disturbances]
notdist = hostile_qc_plugin:Loud
"""


@pytest.mark.slow
def test_installed_entry_points_that_are_no_controller_are_refused_and_listed(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    (site / "hostile_qc_plugin.py").write_text(HOSTILE_MODULE)
    dist = site / "hostile_qc_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: hostile-qc-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(HOSTILE_ENTRY_POINTS)
    env = {**os.environ, "PYTHONPATH": f"{site}{os.pathsep}{ROOT}", "MUJOCO_GL": "egl"}
    cli = [sys.executable, "-m", "quad_ctrl.cli"]
    r = run_cli([*cli, "list", "--json"], env=env)
    assert r.returncode == 0, r.stderr
    listed = json.loads(r.stdout)  # the whole of stdout is one JSON document
    errors = {e["name"]: e["error"] for e in listed["plugin_errors"]}
    assert set(errors) == {"notclass", "notctrl", "noparams", "notdist"}
    assert (
        "class Loud is not a subclass of quad_ctrl.disturbances.base.Disturbance"
        in (errors["notdist"])
    )
    assert errors["notclass"] == "TypeError: names a int (3), not a controller class"
    assert (
        "class NotAController is not a subclass of quad_ctrl.controllers.base.Controller"
        in (errors["notctrl"])
    )
    assert "Params must be a subclass of ControllerParams" in errors["noparams"]
    assert "loud" in listed["controllers"] and "notctrl" not in listed["controllers"]
    assert "hello from a plugin's import" in r.stderr and "from its file descriptor" in r.stderr
    scenario = tmp_path / "s.toml"
    text = PAPER.read_text().replace("duration = 10.0", "duration = 0.05")
    scenario.write_text(text + '\n[controllers.bad]\ncontroller = "notctrl"\n')
    r = run_cli([*cli, "validate", str(scenario)], env=env)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "controllers.bad: controller plugin 'notctrl' (entry point " in r.stderr
    assert "hostile_qc_plugin:NotAController, distribution hostile-qc-plugin) failed to load: " in (
        r.stderr
    )
    scenario.write_text(text + LOUD_TABLE)
    out = tmp_path / "o"
    r = run_cli([*cli, "run", str(scenario), "--controller", "loud", "--out", str(out)], env=env)
    assert r.returncode == 0, r.stderr
    assert "loud reset" in r.stderr and "loud compute" in r.stderr
    assert "loud reset" not in r.stdout and "loud compute" not in r.stdout


def test_a_sweep_fails_exactly_the_runs_whose_gain_makes_the_plugin_raise(tmp_path, capsys):
    import pyarrow.parquet as pq

    from quad_ctrl.cli import main

    base = tmp_path / "base.toml"
    base.write_text(_hostile_text("test_damper", omega=0.3))
    sweep = tmp_path / "s.toml"
    sweep.write_text(
        f'name = "gains"\nbase = "{base}"\nseed = 0\nruns = 2\nchunk = 8\n'
        '[[parameters]]\nkey = "controllers.c.k"\ndist = "grid"\nvalues = [1.0, 2.5, 4.0, 6.0]\n'
    )
    out = tmp_path / "o"
    assert main(["sweep", str(sweep), "--out", str(out)]) == 0, capsys.readouterr().err
    t = pq.read_table(out / "runs.parquet").to_pylist()
    by_run = {r["run"]: r for r in t}
    expected = {  # k: (termination, message fragment); reset raises above 3, Params above 5
        1.0: ("completed", ""),
        2.5: ("controller_error", "in compute(): RuntimeError: compute bug"),
        4.0: ("controller_error", "in reset(): RuntimeError: reset bug"),
        6.0: ("controller_error", "raised in its Params: ZeroDivisionError: Params bug"),
    }
    assert sorted(by_run) == list(range(8))
    for r in by_run.values():
        term, fragment = expected[r["param:controllers.c.k"]]
        assert r["termination"] == term and fragment in r["message"], r
        assert term == "completed" or not r["success"]


class _BuggyDisturbanceParams(DisturbanceParams):
    where: str = "reset"


class BuggyDisturbance(Disturbance):
    """Raises in reset() or in its profile, as ``where`` says; prints when built."""

    Params = _BuggyDisturbanceParams
    params: _BuggyDisturbanceParams

    def __init__(self, params):
        super().__init__(params)
        print("BUGGY-built")

    def reset(self, rng):
        if self.params.where == "reset":
            raise KeyError("reset bug")

    def profile(self, tau):
        if self.params.where == "profile":
            raise ArithmeticError("profile bug")
        return np.zeros((tau.shape[0], 3))


class DhatWithoutFlag(RateDamper):
    """Returns a disturbance estimate (0.5 N m) but does not set has_observer."""

    def reset(self) -> None:
        pass

    def compute(self, obs):
        tau = -0.01 * self.params.k * obs.gyro_body
        return Command(torque_body=tau, dhat_body=np.full(tau.shape, 0.5))


class DhatWithFlag(DhatWithoutFlag):
    has_observer = True


HOSTILE_CONTROLLERS = {
    "test_dhat_without_flag": DhatWithoutFlag,
    "test_dhat_with_flag": DhatWithFlag,
    "test_damper": RateDamper,
    "test_compiled_damper": CompiledDamper,
    "test_two_argument_law": TwoArgumentLaw,
    "test_returning_law": ReturningLaw,
    "test_huge_state": HugeState,
    "test_mega_state": MegaState,
    "test_loud": Loud,
    "test_loud_compiled": LoudCompiled,
    "test_bad_inertia": BadInertia,
}


@pytest.fixture(autouse=True)
def _hostile_plugins(monkeypatch):
    """This module's hostile plugins, registered for its tests only (other modules list the
    registry's names, e.g. in expected error messages)."""
    for name, cls in HOSTILE_CONTROLLERS.items():
        monkeypatch.setitem(CONTROLLERS._items, name, cls)
        monkeypatch.setitem(CONTROLLERS._origin, name, "hostile tests")
    monkeypatch.setitem(DISTURBANCES._items, "test_buggy", BuggyDisturbance)
    monkeypatch.setitem(DISTURBANCES._origin, "test_buggy", "hostile tests")


@pytest.mark.parametrize(
    ("where", "fragment"),
    [("reset", "raised when built or reset: KeyError: 'reset bug'"),
     ("profile", "raised when evaluated: ArithmeticError: profile bug")],
)  # fmt: skip
def test_a_disturbance_plugin_whose_code_raises_is_refused_naming_it(capfd, where, fragment):
    text = _hostile_text("test_damper") + (
        f'[[disturbances]]\ntype = "test_buggy"\nframe = "body"\nwhere = "{where}"\n'
    )
    sc = parse_scenario(text, "hostile.toml")
    with pytest.raises(PluginError, match=r"hostile\.toml: disturbances: plugin disturbance\(s\) "
                       r"'test_buggy' " + re.escape(fragment)):  # fmt: skip
        run_loop([(sc, "c")])
    out, err = capfd.readouterr()
    assert out == "" and "BUGGY-built" in err


def test_a_numpy_dhat_without_has_observer_is_dropped_with_one_warning(capfd):
    from quad_ctrl.sim import outcome

    outcome._WARNED_DHAT.discard(DhatWithoutFlag)
    capfd.readouterr()
    for _ in range(2):  # two runs, one warning
        r = run(_scenario("test_dhat_without_flag"), "c")
        assert r.completed and r.dhat_body is None and r.metrics.observer_rms is None
    err = capfd.readouterr().err
    assert err.count("returned Command.dhat_body but does not set has_observer = True") == 1
    assert "test_plugins.DhatWithoutFlag" in err
    # with the flag it is logged and scored: no disturbance in this scenario, so
    # observer_rms = sqrt(mean |0 - 0.5 (1, 1, 1)|^2) = 0.5 sqrt(3)
    r = run(_scenario("test_dhat_with_flag"), "c")
    assert np.all(r.dhat_body == 0.5)
    assert r.metrics.observer_rms == pytest.approx(0.5 * np.sqrt(3.0), rel=1e-12)
    assert "has_observer" not in capfd.readouterr().err


@pytest.mark.parametrize("name", ["x\u00b2", "\u0436", "a b", ""])
def test_a_registry_name_outside_ascii_letters_digits_and_dashes_is_refused(name):
    reg = Registry("controller")
    with pytest.raises(ValueError, match=r"invalid controller name .* \(ASCII letters"):
        reg.add(name, object)
    reg.add("ok_name-2", object)  # the allowed characters
    assert reg.get("ok_name-2") is object
