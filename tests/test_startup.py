"""A fresh ``quad-ctrl run`` loads only what it uses: what it imports, and the answers it keeps.

Facts, not timings: a warm process imports neither ``scipy.optimize`` (the torque authority's
linear programmes come from :mod:`quad_ctrl.solve_cache`) nor numba's lowering registries
(``numba.np.arraymath``, which imports ``scipy.linalg``: the package's cached kernels load
without numba's full target refresh, :func:`quad_ctrl.controllers.jit._light_loader`), nor
``tqdm`` (no terminal, no bar), and compiles no MuJoCo model (each is the kept MJB of its
compile, :mod:`quad_ctrl.vehicle.model_cache`); and what is kept equals a fresh solve bit for
bit.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT
from numba import types

from quad_ctrl import solve_cache
from quad_ctrl.controllers import jit
from quad_ctrl.vehicle import authority
from quad_ctrl.vehicle.quadmodel import QuadModel

#: modules a warm run of a shipped scenario must not import (each named for what it costs)
LAZY = ("scipy.optimize", "scipy.linalg", "numba.np.arraymath", "tqdm")

_PROBE = """
import json, sys
import mujoco
compiles = []
real = mujoco.MjSpec.compile
def counted(spec, *a):
    compiles.append(1)
    return real(spec, *a)
mujoco.MjSpec.compile = counted
from quad_ctrl.cli import main
code = main(["-q", "run", "paper", "--set", "duration=0.02", "--force", "--out", sys.argv[1]])
with open(sys.argv[2], "w") as fh:
    json.dump({"code": code, "modules": sorted(sys.modules), "compiles": len(compiles)}, fh)
"""


def _probe(tmp: Path, name: str) -> tuple[set[str], dict[str, bytes], int]:
    out, mods = tmp / name, tmp / f"{name}.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL="egl")
    cmd = [sys.executable, "-c", _PROBE, str(out), str(mods)]
    try:
        p = subprocess.run(cmd, env=env, cwd=tmp, capture_output=True, text=True, timeout=3600)
    except subprocess.TimeoutExpired as exc:  # pragma: no cover - a hung subprocess
        pytest.fail(f"quad-ctrl run did not finish: {exc.stdout!r} {exc.stderr!r}")
    assert p.returncode == 0, p.stderr
    data = json.loads(mods.read_text())
    assert data["code"] == 0, p.stderr
    csvs = {f.name: f.read_bytes() for f in sorted(out.glob("*.csv"))}
    return set(data["modules"]), csvs, int(data["compiles"])


@pytest.mark.slow
def test_a_warm_run_imports_neither_the_lp_solver_nor_numbas_lowering(tmp_path: Path) -> None:
    _, first, _ = _probe(tmp_path, "first")  # fills the caches (kernels, authority, models)
    modules, second, compiles = _probe(tmp_path, "second")
    assert {"quad_ctrl.vehicle.authority", "quad_ctrl.sim.drivers"} <= modules  # it ran
    assert [m for m in LAZY if m in modules] == []
    assert compiles == 0  # every model is the kept MJB of its compile (vehicle.model_cache)
    assert "quad_ctrl.vehicle.model_cache" in modules
    assert second == first and len(first) == 2  # the same CSVs, byte for byte


def _quad_problem() -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    from quad_ctrl.vehicle.build import build_vehicle

    q: QuadModel = build_vehicle("free")
    assert q.allocation is not None and q.thrust_min is not None and q.thrust_max is not None
    return q.allocation, q.thrust_min, q.thrust_max, q.hover_thrust()


def _segment_max(a: np.ndarray, lo: np.ndarray, hi: np.ndarray, thrust: float) -> np.ndarray:
    """Independent answer for 4 rotors: each LP's feasible set is a segment f0 + t v."""
    out = np.zeros(3)
    for j in range(3):
        rows = [0] + [k for k in (1, 2, 3) if k != j + 1]
        m = a[rows]
        f0 = np.linalg.lstsq(m, np.array([thrust, 0.0, 0.0]), rcond=None)[0]
        v = np.linalg.svd(m)[2][-1]  # the null space of the 3 x 4 constraints
        ts = [(b - f0[i]) / v[i] for i in range(4) if abs(v[i]) > 1e-12 for b in (lo[i], hi[i])]
        feasible = [
            t for t in ts if np.all(f0 + t * v >= lo - 1e-9) and np.all(f0 + t * v <= hi + 1e-9)
        ]
        taus = [float(a[j + 1] @ (f0 + t * v)) for t in feasible]
        out[j] = min(max(taus), -min(taus))
    return out


@pytest.fixture
def fresh_answers(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """The authority's answers kept in ``tmp_path`` (numba's NUMBA_CACHE_DIR), none yet."""
    from numba.core import config

    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "cache"))

    def new() -> solve_cache.ExactCache:
        c = solve_cache.ExactCache("torque_authority", b"test", disk_of=authority.torque_authority)
        monkeypatch.setattr(authority, "_ANSWERS", c)
        return c

    return new


def test_the_kept_authority_is_the_fresh_solve_bit_for_bit_across_processes(
    fresh_answers, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    problem = _quad_problem()
    cache = fresh_answers()
    first = authority.torque_authority(*problem)
    fresh = authority._solve(*problem)
    assert first.tobytes() == fresh.tobytes()
    assert first == pytest.approx(_segment_max(*problem), rel=1e-9)  # the LP solves the problem
    folder = cache.folder()
    assert folder is not None and folder.is_relative_to(tmp_path / "cache")  # numba's folder
    (kept,) = folder.glob("torque_authority-*.json")
    first[:] = 0.0  # the caller's copy
    fresh_answers()  # a new process: memory empty, the disk file read

    def no_solve(*a: object) -> np.ndarray:
        raise AssertionError("solved again although the answer was kept")

    monkeypatch.setattr(authority, "_solve", no_solve)
    again = authority.torque_authority(*problem)
    assert again.tobytes() == fresh.tobytes()
    # another thrust is another problem: solved
    with pytest.raises(AssertionError, match="solved again"):
        authority.torque_authority(*problem[:3], problem[3] * 1.5)
    assert kept.exists()


def test_a_corrupt_or_foreign_file_is_a_miss_and_is_written_anew(fresh_answers) -> None:
    problem = _quad_problem()
    cache = fresh_answers()
    want = authority.torque_authority(*problem)
    folder = cache.folder()
    assert folder is not None
    (kept,) = folder.glob("torque_authority-*.json")
    good = json.loads(kept.read_text())
    doubled = (2.0 * float.fromhex(good["values"][0])).hex()
    for bad in (
        "{not json",
        json.dumps({**good, "key": "0" * 64}),
        json.dumps({**good, "values": 3}),
        # well-formed but edited: another number, a NaN, another shape (the digest fails)
        json.dumps({**good, "values": [doubled, *good["values"][1:]]}),
        json.dumps({**good, "values": [float("nan").hex(), *good["values"][1:]]}),
        json.dumps({**good, "shape": [len(good["values"]), 1]}),
    ):
        kept.write_text(bad)
        fresh_answers()
        assert authority.torque_authority(*problem).tobytes() == want.tobytes()
        assert json.loads(kept.read_text()) == good


def test_a_solve_that_warned_is_not_kept_and_warns_each_time(
    fresh_answers, monkeypatch: pytest.MonkeyPatch
) -> None:
    problem = _quad_problem()
    cache = fresh_answers()
    calls = []

    def noisy(*a: object) -> np.ndarray:
        calls.append(1)
        warnings.warn("ill-posed", RuntimeWarning, stacklevel=1)
        return np.ones(3)

    monkeypatch.setattr(authority, "_solve", noisy)
    for _ in range(2):
        with pytest.warns(RuntimeWarning, match="ill-posed"):
            authority.torque_authority(*problem)
    assert len(calls) == 4  # each call: probed, then solved again as the caller sees it
    assert len(cache) == 0
    folder = cache.folder()
    assert folder is None or not list(folder.glob("torque_authority-*.json"))


def test_a_kernel_loads_the_numba_way_when_the_light_preparation_fails(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from quad_ctrl.controllers import laws

    def broken(ctx: object) -> None:
        raise RuntimeError("no light loading here")

    full = []
    disp = laws.hinf_law
    real = type(disp._cache).load_overload

    def counted(self: object, sig: object, ctx: object) -> object:
        full.append(sig)
        return real(self, sig, ctx)

    monkeypatch.setattr(jit, "_ready_for_loading", broken)
    monkeypatch.setattr(type(disp._cache), "load_overload", counted)
    fresh = jit.kernel(disp.py_func)  # a new dispatcher of the same cached function
    sig = (types.float64[::1],) * 4
    fresh.compile(sig)
    assert full == [sig]  # the light read failed: numba's own read (refresh, then load) ran
    assert fresh.signatures == [sig]
    assert fresh.overloads[sig].signature.return_type == types.none
