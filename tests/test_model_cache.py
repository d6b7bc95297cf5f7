"""A kept compiled model is the compile itself: every array, every MJB byte, every step.

:mod:`quad_ctrl.vehicle.model_cache` keeps the models ``build_model`` and the file check
compile as MJB under the exact inputs. The reference here is a compile with the cache switched
off (no folder), in the same process.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

from quad_ctrl import mjlog
from quad_ctrl.vehicle import build, checked, model_cache
from quad_ctrl.vehicle.build import build_model

#: (mount, vehicle, build_model keywords): each shipped vehicle and every kind of edit
VARIANTS = [
    ("stand", "quadrotor", {}),
    ("free", "quadrotor", {}),
    ("free", "x2_class", {"ground": True, "payload_mass": 0.1, "payload_offset": (0.01, 0, 0)}),
    ("stand", "micro", {"inertia_scale": (1.2, 0.9, 1.0), "fluid": False}),
    ("stand", "quadrotor", {"inertia": (0.004, 0.005, 0.008), "timestep": 0.002}),
    ("free", "quadrotor", {"rotor_time_constant": 0.03, "rotor_delay": 0.002}),
    ("stand", "quadrotor", {"sensor_delay": 0.003, "integrator": "Euler"}),
]


@pytest.fixture
def cache_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The models kept in ``tmp_path`` (numba's NUMBA_CACHE_DIR), none yet."""
    from numba.core import config

    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(model_cache, "_written", [0])
    model_cache._folder.cache_clear()
    checked._check_file.cache_clear()  # the file's own compile is asked for again
    yield tmp_path / "cache"
    model_cache._folder.cache_clear()
    checked._check_file.cache_clear()


def _uncached(monkeypatch: pytest.MonkeyPatch, mount: str, vehicle: str, kw: dict) -> object:
    with monkeypatch.context() as m:
        m.setattr(model_cache, "_folder", lambda: None)
        return build_model(mount, vehicle=vehicle, **kw)


def _mjb(m: mujoco.MjModel) -> bytes:
    buf = np.empty(mujoco.mj_sizeModel(m), dtype=np.uint8)
    mujoco.mj_saveModel(m, None, buf)
    return buf.tobytes()


def _arrays(m: mujoco.MjModel) -> dict[str, np.ndarray]:
    out = {}
    for name in dir(m):
        if name.startswith("_"):
            continue
        v = getattr(m, name)
        if isinstance(v, np.ndarray):
            out[name] = v
    return out


def _kept_files(folder: Path) -> list[Path]:
    return sorted(folder.rglob("vehicle-*.mjb"))


def _steps(m: mujoco.MjModel, n: int = 200) -> np.ndarray:
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.ctrl[:] = d.ctrl * 1.01 + 0.001  # off hover: it moves
    out = []
    for _ in range(n):
        mujoco.mj_step(m, d)
        out.append(np.concatenate([d.qpos, d.qvel, d.act, d.sensordata]))
    return np.array(out)


@pytest.mark.parametrize(("mount", "vehicle", "kw"), VARIANTS)
def test_a_kept_model_is_its_compile_array_for_array_and_step_for_step(
    cache_dir: Path, monkeypatch: pytest.MonkeyPatch, mount: str, vehicle: str, kw: dict
) -> None:
    first = build_model(mount, vehicle=vehicle, **kw)  # compiled and kept
    assert len(_kept_files(cache_dir)) == 2  # the file's own compile and the built one
    loads = []
    real = model_cache._read

    def spied(folder: Path, key: str) -> object:
        hit = real(folder, key)
        loads.append(hit is not None)
        return hit

    monkeypatch.setattr(model_cache, "_read", spied)
    monkeypatch.setattr(build, "_edited", lambda *a: pytest.fail("edited again: not a hit"))
    kept = build_model(mount, vehicle=vehicle, **kw)
    assert loads == [True]
    monkeypatch.undo()
    ref = _uncached(monkeypatch, mount, vehicle, kw)
    assert _mjb(kept) == _mjb(ref) == _mjb(first)
    a, b = _arrays(kept), _arrays(ref)
    assert set(a) == set(b) and len(a) > 100
    for name in a:
        assert a[name].dtype == b[name].dtype and a[name].shape == b[name].shape, name
        assert a[name].tobytes() == b[name].tobytes(), name
    assert kept.opt.timestep == ref.opt.timestep and kept.nkey == ref.nkey == 1
    # every size and scalar but the compilation signature (the link to the MjSpec that
    # compiled a model, for mj_copyBack: a model read from MJB has none, 0)
    scalars = [k for k in dir(ref) if not k.startswith("_") and type(getattr(ref, k)) is int]
    assert len(scalars) > 50
    assert {k: getattr(kept, k) for k in scalars if k != "signature"} == {
        k: getattr(ref, k) for k in scalars if k != "signature"
    }
    assert kept.signature == 0 and ref.signature != 0
    assert _steps(kept).tobytes() == _steps(ref).tobytes()


def test_other_inputs_are_other_keys_to_the_last_bit(cache_dir: Path) -> None:
    h = 0.001
    a = build_model("stand", timestep=h)
    b = build_model("stand", timestep=float(np.nextafter(h, 1.0)))
    assert a.opt.timestep != b.opt.timestep
    assert len(_kept_files(cache_dir)) == 3  # one file check, two builds
    assert model_cache.exact_text(h) != model_cache.exact_text(np.nextafter(h, 1.0))
    assert model_cache.exact_text((1.0, 2.0)) != model_cache.exact_text((1.0, 2.0000000000000004))
    assert model_cache.exact_text(((1.0, 2.0), (3.0,))) != model_cache.exact_text(
        ((1.0,), (2.0, 3.0))
    )
    with pytest.raises(TypeError, match="no exact text"):
        model_cache.exact_text(object())


def test_a_damaged_or_foreign_file_is_a_miss_and_is_written_anew(cache_dir: Path) -> None:
    # the name's digest is checked before MuJoCo reads a byte: no "truncated" warning either
    want = _mjb(build_model("stand"))
    other = _mjb(build_model("free"))
    files = _kept_files(cache_dir)
    built = [f for f in files if f.read_bytes() == want]
    assert len(built) == 1
    (path,) = built
    flipped = bytearray(want)
    flipped[len(want) // 2] ^= 0x01
    for bad in (bytes(flipped), want[:1000], b"", other):  # bit flip, cut, empty, another model
        path.write_bytes(bad)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert _mjb(build_model("stand")) == want
        assert path.read_bytes() == want  # the same name: written anew
    assert not (Path.cwd() / "MUJOCO_LOG.TXT").exists()


def test_a_compile_that_warns_is_never_kept_and_warns_each_time(
    cache_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = build._compile_final
    calls = []

    def noisy(spec: mujoco.MjSpec) -> mujoco.MjModel:
        calls.append(1)
        warnings.warn("a compiler warning", UserWarning, stacklevel=1)
        return real(spec)

    monkeypatch.setattr(build, "_compile_final", noisy)
    for _ in range(2):
        with pytest.warns(UserWarning, match="a compiler warning"):
            build_model("stand")
    assert len(calls) == 8  # 2 compiles a build; each build probed, then made again as seen
    assert len(_kept_files(cache_dir)) == 1  # the file's own compile only

    def logged(spec: mujoco.MjSpec) -> mujoco.MjModel:
        mjlog.WARNINGS.append("a MuJoCo warning")
        return real(spec)

    monkeypatch.setattr(build, "_compile_final", logged)
    try:
        build_model("stand")
    finally:
        mjlog.take()
    assert len(_kept_files(cache_dir)) == 1


def test_at_most_max_files_are_kept_the_least_recently_used_go(
    cache_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(model_cache, "MAX_FILES", 2)
    build_model("stand", timestep=0.001)  # the file's compile, then this build
    build_model("stand", timestep=0.002)  # evicts the oldest
    assert len(_kept_files(cache_dir)) == 2
    monkeypatch.setattr(build, "_edited", lambda *a: pytest.fail("edited again: not a hit"))
    build_model("stand", timestep=0.002)  # still kept


def test_a_process_writes_at_most_max_writes_files(
    cache_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(model_cache, "MAX_WRITES", 3)
    for h in (0.001, 0.002, 0.004, 0.005):  # the file's compile and 4 builds: 5 compiles
        build_model("stand", timestep=h)
    assert len(_kept_files(cache_dir)) == 3
    assert build_model("stand", timestep=0.005).opt.timestep == 0.005  # compiled, not kept
