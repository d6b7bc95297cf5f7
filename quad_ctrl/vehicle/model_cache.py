"""Compiled vehicle models kept on disk as MJB, under the exact inputs of their compile.

A shipped scene's compile costs tens of milliseconds, most of it MuJoCo generating the
skybox and floor textures; a warm ``quad-ctrl run`` compiled five models before this cache.
:func:`load_model` returns the model a compile gives, loaded from MuJoCo's own binary format
(``mj_saveModel`` / ``MjModel.from_binary_path``), when :func:`keep_model` kept one under the
same key (:func:`cached_model` is both around one compile):

* the key is a sha256 of the exact inputs: every byte MuJoCo reads (the MJCF text, each
  include and asset, by name: :attr:`MjcfFiles.files_sha256`), every argument of the edit in
  an exact text (floats as ``float.hex``), and a stamp of what else decides the result: the
  mujoco and numpy versions and the source of every module of :mod:`quad_ctrl.vehicle`
  (which makes the edits) and :mod:`quad_ctrl.timesteps`;
* only a clean compile is kept: one that raised no Python warning (MuJoCo's compiler
  warnings) and logged no MuJoCo warning (:mod:`quad_ctrl.mjlog`), since a kept model is
  returned without them; a compile that warned is compiled again under the caller's own
  warning filters and never kept; a compile that fails raises as before and keeps nothing;
* a file is ``vehicle-<key>-<sha256 of key and bytes>.mjb`` (prefixes), written atomically
  (mkstemp, then ``os.replace``); a file whose bytes do not match its name (damaged, edited,
  or another key's), or that MuJoCo cannot load, is a miss (deleted, compiled and written
  anew). At most :data:`MAX_FILES` are kept per folder (the least recently used go first),
  and one process writes at most :data:`MAX_WRITES` new ones.

The MJB holds every size, option and array of the model, so the loaded model equals the
compiled one array for array (tests/test_model_cache.py compares them all, and their MJB
bytes, for each shipped vehicle and the edits). The one field it does not hold is
``signature``, the link of a compiled model to the MjSpec that compiled it (for
``mj_copyBack``): a loaded model has none (0), like any model read from an MJB file;
quad_ctrl never copies a model back into a spec. The folder is numba's cache folder of this
file (:func:`quad_ctrl.solve_cache.numba_cache_folder`), so an empty ``NUMBA_CACHE_DIR`` is a
cold start for models, kernels and kept answers alike.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import os
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

__all__ = [
    "MAX_FILES",
    "MAX_WRITES",
    "cached_model",
    "clean_compile",
    "exact_text",
    "keep_model",
    "load_model",
    "model_key",
]

#: version of the key and file scheme (a change makes every older file a miss)
_FORMAT = b"quad_ctrl compiled model v1"
#: compiled models kept per folder (a shipped scene's MJB is about 5 MB, mostly textures)
MAX_FILES = 32
#: new files one process writes at most: a run's set-up needs 3 (the file's compile, the
#: inspection's and the loop's model); a sweep that compiles a model per run keeps its first
#: few and then compiles as before, without writing 5 MB per run
MAX_WRITES = 8
_written: list[int] = [0]
_PREFIX = "vehicle-"


@functools.lru_cache(maxsize=1)
def _stamp() -> bytes:
    """The mujoco and numpy versions and the source of the modules that shape a model."""
    here = Path(__file__).parent
    h = hashlib.sha256(_FORMAT)
    h.update(f"\0mujoco {mujoco.__version__}\0numpy {np.__version__}".encode())
    for p in [*sorted(here.glob("*.py")), here.parent / "timesteps.py"]:
        h.update(b"\0" + p.name.encode() + b"\0" + p.read_bytes())
    return h.digest()


def exact_text(value: Any) -> str:
    """A text of ``value`` that tells any two different values apart (floats as hex).

    None, bools, ints, strings and paths are their ``repr``; floats (numpy's too)
    ``float.hex``; a sequence or array its shape and elements; a dict its sorted items; a
    dataclass its type name and fields. Other types are refused (TypeError): a key must never
    be a lossy ``repr``.
    """
    if value is None or isinstance(value, (bool, str, Path)):
        return repr(value)
    if isinstance(value, np.bool_):
        return repr(bool(value))
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = (exact_text(getattr(value, f.name)) for f in dataclasses.fields(value))
        return type(value).__qualname__ + "(" + ",".join(fields) + ")"
    if isinstance(value, dict):
        return "{" + ",".join(exact_text(kv) for kv in sorted(value.items())) + "}"
    if isinstance(value, (int, np.integer)):
        return f"i{int(value)}"
    if isinstance(value, (float, np.floating)):
        return float(value).hex()
    if isinstance(value, (tuple, list, np.ndarray)):
        try:
            a = np.asarray(value)
        except ValueError:  # ragged: element by element
            a = np.empty(0, dtype=object)
        if a.dtype.kind in "biuf":
            hexes = ",".join(float(v).hex() for v in a.ravel().tolist())
            return f"a{a.dtype.str}{a.shape}[{hexes}]"
        return "(" + ",".join(exact_text(v) for v in value) + ")"
    raise TypeError(f"no exact text for a key of type {type(value).__name__}")


def model_key(kind: str, files_sha256: str, args: Iterable[Any]) -> str:
    """sha256 (hex) of the stamp, the kind of compile, the files' bytes and the arguments."""
    h = hashlib.sha256(_stamp())
    h.update(b"\0" + kind.encode() + b"\0" + files_sha256.encode())
    for a in args:
        h.update(b"\0" + exact_text(a).encode())
    return h.hexdigest()


def clean_compile(compile_model: Callable[[], mujoco.MjModel]) -> tuple[mujoco.MjModel, bool]:
    """``compile_model()`` and whether it was clean (no Python warning, no MuJoCo warning).

    An exception propagates as it is. A compile that warned is compiled once more under the
    caller's own warning filters (so the caller sees its warnings, or its "error" filter
    raises them) and is reported not clean.
    """
    from quad_ctrl import mjlog

    before = len(mjlog.WARNINGS)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = compile_model()
    if caught:
        return compile_model(), False
    return model, len(mjlog.WARNINGS) == before


def load_model(key: str) -> mujoco.MjModel | None:
    """The model kept under ``key`` (:func:`model_key`), or None (a miss)."""
    folder = _folder()
    return None if folder is None else _read(folder, key)


def keep_model(key: str, model: mujoco.MjModel) -> None:
    """Keep a clean compile's ``model`` under ``key`` (nothing if the folder is not writable)."""
    folder = _folder()
    if folder is not None:
        _write(folder, key, model)


def cached_model(
    key: str, compile_model: Callable[[], tuple[mujoco.MjModel, bool]]
) -> mujoco.MjModel:
    """The model kept under ``key``, else ``compile_model()`` (kept if it says it was clean).

    Args:
        key: :func:`model_key` of everything the compile reads.
        compile_model: compiles (raising what it raises) and returns (model, clean), e.g.
            :func:`clean_compile` of the spec's compile.
    """
    hit = load_model(key)
    if hit is not None:
        return hit
    model, clean = compile_model()
    if clean:
        keep_model(key, model)
    return model


@functools.lru_cache(maxsize=1)
def _folder() -> Path | None:
    """The numba cache folder of this file (looked up once per process), or None."""
    from quad_ctrl.solve_cache import numba_cache_folder

    return numba_cache_folder(cached_model)


def _files(folder: Path, key: str) -> list[Path]:
    try:
        return sorted(folder.glob(f"{_PREFIX}{key[:32]}-*.mjb"))
    except OSError:
        return []


def _read(folder: Path, key: str) -> mujoco.MjModel | None:
    for path in _files(folder, key):
        try:
            blob = path.read_bytes()
            if _digest(key, blob) != path.stem.rsplit("-", 1)[1]:
                raise ValueError("altered, damaged or another key's file")
            model = mujoco.MjModel.from_binary_path(str(path))
        except (OSError, ValueError, IndexError):
            with contextlib.suppress(OSError):
                path.unlink()  # not ours or damaged: compiled and written anew
            continue
        with contextlib.suppress(OSError):
            os.utime(path)  # recently used: evicted last
        return model
    return None


def _write(folder: Path, key: str, model: mujoco.MjModel) -> None:
    if _written[0] >= MAX_WRITES:
        return
    _written[0] += 1
    buf = np.empty(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    blob = buf.tobytes()
    path = folder / f"{_PREFIX}{key[:32]}-{_digest(key, blob)}.mjb"
    from quad_ctrl.solve_cache import write_atomic

    if write_atomic(path, blob):  # else a read-only or full cache: the next process compiles
        _evict(folder)


def _digest(key: str, blob: bytes) -> str:
    """The file name's check: sha256 of the key and the MJB bytes (hex prefix)."""
    return hashlib.sha256(key.encode() + b"\0" + blob).hexdigest()[:32]


def _evict(folder: Path) -> None:
    """Delete the least recently used files beyond :data:`MAX_FILES`."""
    aged = []
    for p in folder.glob(f"{_PREFIX}*.mjb"):
        with contextlib.suppress(OSError):
            aged.append((p.stat().st_mtime_ns, p.name, p))
    for _, _, p in sorted(aged)[: max(0, len(aged) - MAX_FILES)]:
        with contextlib.suppress(OSError):
            p.unlink()
