"""Third-party controllers through the ``quad_ctrl.controllers`` entry-point group."""

import importlib.metadata
import sys

import pytest
from conftest import ROOT

from quad_ctrl import ConfigError, parse_scenario, run
from quad_ctrl.registry import Registry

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
    from quad_ctrl.controllers.hinf import CompositeController, HinfController

    fresh = Registry("controller", entry_point_group="quad_ctrl.controllers")
    fresh.add("hinf", HinfController)
    fresh.add("composite", CompositeController)
    monkeypatch.setattr(reg_mod.CONTROLLERS, "_items", fresh._items)
    monkeypatch.setattr(reg_mod.CONTROLLERS, "_origin", fresh._origin)
    monkeypatch.setattr(reg_mod.CONTROLLERS, "_loaded_entry_points", False)
    yield reg_mod.CONTROLLERS
    sys.modules.pop("quad_ctrl_example_plugin", None)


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


def test_example_plugin_numpy_and_compiled_forms_fly_the_same_trajectory(plugin_registry):
    sc = parse_scenario((PLUGIN_DIR / "example_qpd.toml").read_text(), "example_qpd.toml")
    kernel = run(sc, "qpd")
    numpy_form = run(sc, "qpd", force_python=True)
    assert kernel.completed and numpy_form.completed
    import numpy as np

    np.testing.assert_allclose(kernel.quat_wxyz, numpy_form.quat_wxyz, rtol=0, atol=1e-12)
    np.testing.assert_allclose(kernel.torque_body, numpy_form.torque_body, rtol=0, atol=1e-12)
    assert kernel.metrics.final_error < 0.05  # the PD settles against the constant torque
