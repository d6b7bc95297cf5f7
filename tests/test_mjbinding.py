"""The one ctypes binding of MuJoCo (quad_ctrl.sim.mjbinding, mjtrap, cbatch) and engine errors.

An engine error (``mju_error``: an arena too small for the model, a corrupt model) ends only its
own run as ``mujoco_error`` with MuJoCo's message, single or in a batch or sweep; a mujoco the
binding was not written for is refused; a closed batch raises.
"""

from __future__ import annotations

import copy
import ctypes
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import run_cli, scenario_text

import quad_ctrl.sim.group as group_mod
from quad_ctrl.errors import MuJoCoBindingError
from quad_ctrl.scenario import load_scenario
from quad_ctrl.sim import cbatch, mjbinding, mjtrap
from quad_ctrl.sim.cbatch import BatchClosedError, CBatch
from quad_ctrl.sim.loop import run_loop

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.toml"
QUAD_XML = ROOT / "models" / "quadrotor" / "quadrotor.xml"
SUPPORTED = "4.0.1"


def _paper(tmp_path: Path, duration: float = 0.3) -> Path:
    p = tmp_path / "paper_short.toml"
    p.write_text(PAPER.read_text().replace("duration = 10.0", f"duration = {duration}"))
    return p


def _tiny_arena_vehicle(tmp_path: Path, memory: int = 1100) -> Path:
    """The shipped quadrotor with ``memory`` bytes of arena, integrating with Euler.

    Euler compiles in 1100 bytes; the RK4 a scenario asks for needs more: MuJoCo's stack
    overflows (an engine error) when the run's model is set up.
    """
    xml = QUAD_XML.read_text().replace(
        '<option timestep="0.001" integrator="RK4"',
        f'<size memory="{memory}"/>\n  <option timestep="0.001" integrator="Euler"',
    )
    assert f'memory="{memory}"' in xml
    p = tmp_path / "tiny_arena.xml"
    p.write_text(xml)
    return p


TINY_SCENARIO = scenario_text(
    controllers="[controllers.hinf]\nbandwidth = 7.0\ndamping = 0.9",
    duration=0.2, seed=0, name="tiny_arena", physics='integrator = "RK4"', period=0.002,
    mount="free", actuation="rotors", plant='model = "tiny_arena.xml"',
    sections="[altitude]\nz_ref = 1.0",
)  # fmt: skip


# --------------------------------------------------------------------------------------------
# version, layouts, probe


def test_a_version_outside_the_allow_list_is_refused_naming_installed_and_supported(
    monkeypatch,
):
    assert mjbinding.check_version() == mujoco.__version__ == SUPPORTED
    with pytest.raises(MuJoCoBindingError, match=r"mujoco 4\.0\.0 is installed.*4\.0\.1"):
        mjbinding.check_version("4.0.0")
    # the library is loaded only through the checks: a patched version string is refused
    monkeypatch.setattr(mujoco, "__version__", "4.1.0")
    monkeypatch.setattr(mjbinding, "_LIB", None)
    with pytest.raises(MuJoCoBindingError, match=r"mujoco 4\.1\.0 is installed.*4\.0\.1"):
        mjbinding.library()
    # and an allow-list without the installed version refuses it too
    monkeypatch.setattr(mujoco, "__version__", SUPPORTED)
    monkeypatch.setattr(mjbinding, "LAYOUTS", {"9.9.9": mjbinding.LAYOUTS[SUPPORTED]})
    with pytest.raises(MuJoCoBindingError, match=r"mujoco 4\.0\.1 is installed.*9\.9\.9"):
        mjbinding.library()


def test_the_library_is_the_exact_file_the_python_binding_loaded():
    lib = mjbinding.library()
    path = Path(lib._name)
    assert path == Path(mujoco.__file__).parent / f"libmujoco.so.{SUPPORTED}"
    maps = Path("/proc/self/maps").read_text()
    assert str(path.resolve()) in maps  # mapped once, by the Python binding's import
    assert mjbinding.library() is lib  # loaded once per process


def test_a_struct_whose_size_or_offsets_differ_from_the_record_is_refused(monkeypatch):
    mjbinding.check_layouts(SUPPORTED)  # the mirrors as written agree with the record
    rec = copy.deepcopy(mjbinding.LAYOUTS)
    size, offsets = rec[SUPPORTED]["mjLogMessage"]
    rec[SUPPORTED]["mjLogMessage"] = (size - 8, offsets)
    monkeypatch.setattr(mjbinding, "LAYOUTS", rec)
    with pytest.raises(MuJoCoBindingError, match=r"mjLogMessage \(1064 bytes.*1056 bytes"):
        mjbinding.check_layouts(SUPPORTED)
    rec = copy.deepcopy(mjbinding.LAYOUTS)
    rec[SUPPORTED]["mjBatchConfig"][1]["persistent"] = 8
    monkeypatch.setattr(mjbinding, "LAYOUTS", rec)
    with pytest.raises(MuJoCoBindingError, match="mjBatchConfig"):
        mjbinding.check_layouts(SUPPORTED)


def test_the_probe_reads_back_through_the_python_binding_what_ctypes_wrote():
    got = mjbinding.probe(force=True)
    assert got["qpos"] == (0.25, -0.5, 0.75)
    assert got["warning"] == (17, 3) and got["number_view"] == 3
    assert got["nthread"] == 1 and got["persistent"] is True
    assert got["trapped"] == (1, "mj_step: invalid integrator")


def test_the_probe_catches_a_mirror_whose_fields_are_swapped(monkeypatch):
    class Swapped(ctypes.Structure):  # number and lastinfo in each other's place
        _fields_ = [("number", ctypes.c_int), ("lastinfo", ctypes.c_int)]

    monkeypatch.setattr(cbatch, "WarningStat", Swapped)
    with pytest.raises(MuJoCoBindingError, match="the ctypes binding reads"):
        mjbinding.probe(force=True)


# --------------------------------------------------------------------------------------------
# the trapped step


def test_an_arena_overflow_in_the_trapped_step_is_mujocos_message_and_the_process_goes_on():
    spec = mujoco.MjSpec.from_file(str(QUAD_XML))
    spec.memory = 1200
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    m = spec.compile()  # fits with Euler
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4  # RK4 needs more stack than the arena
    d_py, d = mujoco.MjData(m), mujoco.MjData(m)
    with pytest.raises(mujoco.FatalError) as exc:  # the Python binding's message: independent
        mujoco.mj_step(m, d_py)
    assert "mj_stackAlloc: out of memory" in str(exc.value)
    buf, t = np.zeros(mjtrap.ERRBUF_LEN, np.uint8), np.zeros(1)
    step = mjtrap.trapped_step()
    assert step(m._address, d._address, buf.ctypes.data, t.ctypes.data) == 1
    assert mjtrap.message(buf) == str(exc.value)
    assert d.pstack > 0  # the trap left the engine's stack frame open ...
    mujoco.mj_resetData(m, d)  # ... which the reset closes; the data is usable again
    assert d.pstack == 0
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    ref = mujoco.MjData(m)
    for _ in range(5):
        mujoco.mj_step(m, ref)
        assert step(m._address, d._address, buf.ctypes.data, t.ctypes.data) == 0
    assert t[0] == d.time == ref.time == pytest.approx(0.005)
    np.testing.assert_array_equal(d.qpos, ref.qpos)  # the trapped step is mj_step, bit for bit


def test_a_warning_in_the_trapped_step_goes_to_the_previous_handler_not_the_trap():
    m = mujoco.MjModel.from_xml_path(str(QUAD_XML))
    d = mujoco.MjData(m)
    d.ctrl[0] = np.nan  # MuJoCo warns (mjWARN_BADCTRL), zeroes the controls and steps on
    buf, t = np.zeros(mjtrap.ERRBUF_LEN, np.uint8), np.zeros(1)
    assert mjtrap.trapped_step()(m._address, d._address, buf.ctypes.data, t.ctypes.data) == 0
    assert d.warning[mujoco.mjtWarning.mjWARN_BADCTRL].number > 0
    assert mjtrap.message(buf) == "" and t[0] == d.time == m.opt.timestep


# --------------------------------------------------------------------------------------------
# runs


def _corrupt(monkeypatch, bad: set[int]) -> list[bool]:
    """Each run its own copy of its plant model; runs ``bad`` get an invalid integrator.

    MuJoCo's ``mj_step`` then raises "invalid integrator" (an engine error) in those runs'
    first step; returns the ``batched`` flags plant_models was called with.
    """
    orig = group_mod.plant_models
    calls: list[bool] = []

    def patched(scenarios, *, batched):
        calls.append(batched)
        models, principal, _ = orig(scenarios, batched=False)
        models = [copy.copy(mk) for mk in models]
        for k in bad:
            models[k].opt.integrator = 99
        return models, principal, False

    monkeypatch.setattr(group_mod, "plant_models", patched)
    return calls


def _same(a, b) -> None:
    """Two outcomes bit-identical (metrics, attitude, termination)."""
    assert dataclasses.asdict(a.metrics) == dataclasses.asdict(b.metrics)
    np.testing.assert_array_equal(a.quat_final_wxyz, b.quat_final_wxyz)
    assert (a.termination, a.termination_time) == (b.termination, b.termination_time)


def test_an_engine_error_in_a_single_runs_step_ends_it_as_mujoco_error(tmp_path, monkeypatch):
    sc = load_scenario(_paper(tmp_path))
    before = run_loop([(sc, "hinf")])[0]
    assert before.termination == "completed"
    _corrupt(monkeypatch, {0})
    (o,) = run_loop([(sc, "hinf")])
    assert o.termination == "mujoco_error" and o.termination_time == 0.0
    assert o.message == "MuJoCo raised at t = 0 s: mj_step: invalid integrator"
    monkeypatch.undo()
    _same(run_loop([(sc, "hinf")])[0], before)  # the process and the engine are unharmed


def test_in_a_batch_only_the_failed_run_is_mujoco_error_and_the_others_equal_single_runs(
    tmp_path, monkeypatch
):
    base = load_scenario(_paper(tmp_path))
    runs = []
    for scale in (1.1, 1.4, 1.7, 1.25):
        f = base.file.model_copy(
            update={"plant": base.file.plant.model_copy(update={"inertia_scale": scale})}
        )
        runs.append(dataclasses.replace(base, file=f))
    singles = run_loop([(r, "hinf") for r in runs], batch=False)
    calls = _corrupt(monkeypatch, {2})
    res = run_loop([(r, "hinf") for r in runs])
    assert calls == [True]  # one group of four: a batch on the runs' own models
    assert [o.termination for o in res] == ["completed", "completed", "mujoco_error", "completed"]
    assert res[2].message == "MuJoCo raised at t = 0 s: mj_step: invalid integrator"
    for k in (0, 1, 3):
        _same(res[k], singles[k])


def test_an_arena_too_small_for_the_model_ends_each_run_as_mujoco_error(tmp_path):
    _tiny_arena_vehicle(tmp_path)
    (tmp_path / "tiny.toml").write_text(TINY_SCENARIO)
    sc = load_scenario(tmp_path / "tiny.toml")  # the vehicle file compiles (with Euler)
    ok = load_scenario(_paper(tmp_path))
    for batch in (False, True):
        res = run_loop([(sc, "hinf"), (ok, "hinf"), (sc, "hinf")], batch=batch)
        assert [o.termination for o in res] == ["mujoco_error", "completed", "mujoco_error"]
        for o in (res[0], res[2]):
            assert o.termination_time == 0.0
            assert "MuJoCo raised at set-up" in o.message
            assert "mj_stackAlloc: out of memory" in o.message and "narena = 1100" in o.message


def test_one_failing_run_does_not_end_the_sweep(tmp_path, monkeypatch):
    from quad_ctrl.studies.sweep.run import run_sweep
    from quad_ctrl.studies.sweep.schema import load_sweep

    p = tmp_path / "s.toml"
    p.write_text(
        f'name = "t"\nbase = "{_paper(tmp_path)}"\nseed = 3\nruns = 4\nchunk = 4\n'
        'controllers = ["hinf"]\nduration = 0.3\n[success]\nrule = "completed"\n[[parameters]]\n'
        'key = "plant.inertia_scale"\ndist = "uniform"\nlow = 1.0\nhigh = 1.8\n'
    )
    sw = load_sweep(p)
    _corrupt(monkeypatch, {1})
    run_sweep(sw, tmp_path / "out", progress=False)
    chunks = sorted((tmp_path / "out" / ".chunks").glob("chunk-*.parquet"))
    rows = sorted((r for c in chunks for r in pq.read_table(c).to_pylist()), key=lambda r: r["run"])
    assert [r["termination"] for r in rows] == [
        "completed",
        "mujoco_error",
        "completed",
        "completed",
    ]
    assert rows[1]["message"] == "MuJoCo raised at t = 0 s: mj_step: invalid integrator"
    assert rows[1]["success"] is False and rows[0]["success"] is True


# --------------------------------------------------------------------------------------------
# the batch object


def test_a_closed_batch_raises_instead_of_touching_freed_memory():
    m = mujoco.MjModel.from_xml_path(str(QUAD_XML))
    b = CBatch(m, 2, nthread=1)
    b.reset(0)
    b.step()
    b.close()
    b.close()  # idempotent
    assert b.closed
    calls = [
        lambda: b.address, b.step, b.forward, lambda: b.reset(0), b.state, b.warning_number,
        b.status, lambda: b.component(mujoco.mjtState.mjSTATE_QPOS), lambda: b.expand("body_mass"),
        b.set_const, lambda: b.error(0),
    ]  # fmt: skip
    for call in calls:
        with pytest.raises(BatchClosedError, match="closed"):
            call()


def test_calls_mujoco_would_end_the_process_for_are_refused_first():
    m = mujoco.MjModel.from_xml_path(str(QUAD_XML))
    b = CBatch(m, 2, nthread=1)
    other = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='1'/>"
                                           "</body></worldbody></mujoco>")  # fmt: skip
    with pytest.raises(ValueError, match="layout"):
        b.set_models([m, other])
    with pytest.raises(ValueError, match="keyframe"):
        b.reset(m.nkey)
    with pytest.raises(ValueError, match="one bit"):
        b.offset(mujoco.mjtState.mjSTATE_INTEGRATION)
    b.set_models([m, copy.copy(m)])
    with pytest.raises(ValueError, match="caller models"):
        b.expand("body_mass")
    b.close()


def test_a_failed_simulation_of_a_batch_is_named_and_the_others_step_on():
    m = mujoco.MjModel.from_xml_path(str(QUAD_XML))
    bad = copy.copy(m)
    bad.opt.integrator = 99
    b = CBatch(m, 3, nthread=1)
    b.set_models([m, bad, m])
    b.reset(m.key("hover").id)
    with pytest.raises(cbatch.EngineError, match="invalid integrator") as exc:
        b.step()
    assert exc.value.errors == {1: "mj_step: invalid integrator"}
    np.testing.assert_array_equal(b.status(), [0, 1, 0])
    t = b.component(mujoco.mjtState.mjSTATE_TIME)[:, 0]
    assert t[0] == t[2] == m.opt.timestep and t[1] == 0.0  # the failed row was not saved
    b.close()


# --------------------------------------------------------------------------------------------
# the CLI


def _cli(code: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return run_cli([sys.executable, "-c", code], cwd=cwd)


@pytest.mark.slow
def test_cli_refuses_an_unsupported_mujoco_with_exit_2_and_no_traceback(tmp_path):
    r = _cli(
        "import sys, mujoco; mujoco.__version__ = '4.2.0'\n"
        "from quad_ctrl.cli import main\n"
        f"sys.exit(main(['run', {str(_paper(tmp_path))!r}, '--out', 'o']))",
        tmp_path,
    )
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    assert "mujoco 4.2.0 is installed" in r.stderr and "4.0.1" in r.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_cli_run_whose_engine_fails_mid_run_exits_1_with_mujocos_message(tmp_path):
    # the plant models of this process get an invalid integrator: mj_step raises in the
    # compiled single-run driver, where MuJoCo's own handler would have called exit(1)
    code = (
        "import copy, sys\n"
        "import quad_ctrl.sim.group as L\n"
        "orig = L.plant_models\n"
        "def bad(scs, *, batched):\n"
        "    ms, p, one = orig(scs, batched=batched)\n"
        "    ms = [copy.copy(m) for m in ms]\n"
        "    for m in ms: m.opt.integrator = 99\n"
        "    return ms, p, one\n"
        "L.plant_models = bad\n"
        "from quad_ctrl.cli import main\n"
        f"sys.exit(main(['run', {str(_paper(tmp_path))!r}, '--out', 'o']))"
    )
    r = _cli(code, tmp_path)
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    runs = json.loads((tmp_path / "o" / "summary.json").read_text())["runs"]
    assert runs and all(v["termination"] == "mujoco_error" for v in runs.values())
    assert all(v["message"].endswith("mj_step: invalid integrator") for v in runs.values())
