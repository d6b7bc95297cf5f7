"""Answers of pure numerical solves kept under their inputs' exact bits, in memory and on disk.

The set-up asks two solvers questions that depend on a few float64 numbers only: scipy's CARE
for the hover LQR gain (:func:`quad_ctrl.controllers.gain_checks.care_gain`, in memory) and
scipy's HiGHS for the torque authority's linear programmes
(:func:`quad_ctrl.vehicle.authority.torque_authority`, in memory and on disk, so a fresh process
with a warm cache neither imports ``scipy.optimize`` nor solves). One rule for both:

* the key is a sha256 of the inputs' exact bits (shapes included) and of everything else that
  decides the answer (a ``stamp``: the formulation's source, the solver's version), so a kept
  answer is the one a fresh solve gives, bit for bit;
* only a clean solve is kept (:func:`solve_clean`: no warning, no floating-point event, no
  exception), since a kept answer is returned without them; any other is solved again on every
  call, under the caller's own warning and ``np.errstate`` settings.

The disk folder is where numba keeps a kernel of the defining file (``NUMBA_CACHE_DIR`` when
set, ``__pycache__`` beside the source when writable, the user's cache folder otherwise), so an
empty ``NUMBA_CACHE_DIR`` is a cold start for both. A folder that cannot be written, or a file
that cannot be read or is not ours, only costs a fresh solve.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

__all__ = ["ExactCache", "numba_cache_folder", "solve_clean", "write_atomic"]

_T = TypeVar("_T")
#: version of the file format on disk (a change makes every older file a miss)
_FORMAT = "quad_ctrl exact answer v1"


def solve_clean(solve: Callable[[], _T]) -> _T | None:
    """``solve()`` if it raised no warning, no floating-point event and no exception, else None.

    The solve runs with every warning recorded and every ``np.errstate`` event reported; a None
    tells the caller to solve again as a fresh solve (its warnings, errors and errstate).
    """
    events: list[Any] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with np.errstate(all="call", call=lambda *a: events.append(a)):
                out = solve()
        except Exception:  # refused (LinAlgError, ...): the caller's fresh solve raises it
            return None
    return None if caught or events else out


class ExactCache:
    """Clean answers (float64 arrays) by the exact bits of their inputs; at most ``max_entries``.

    Args:
        name: the answers' name, in the disk files' names (``torque_authority-<key>.json``).
        stamp: bytes of what decides the answer besides the inputs (part of every key).
        disk_of: a function of the defining file: its answers are kept on disk in numba's cache
            folder of that function's file; None keeps them in memory only.
        max_entries: the in-memory bound (cleared when reached).
    """

    def __init__(
        self,
        name: str,
        stamp: bytes,
        *,
        disk_of: Callable[..., Any] | None = None,
        max_entries: int = 4096,
    ) -> None:
        self.name, self._stamp, self._disk_of, self._max = name, stamp, disk_of, max_entries
        self._memory: dict[str, np.ndarray] = {}
        self._folder: Path | bool | None = False  # False: not looked up yet

    def key(self, *inputs: Any) -> str:
        """sha256 (hex) of the stamp and every input's dtype, shape and bytes (as float64)."""
        h = hashlib.sha256(_FORMAT.encode() + b"\0" + self.name.encode() + b"\0" + self._stamp)
        for x in inputs:
            a = np.ascontiguousarray(np.asarray(x, dtype=np.float64))
            h.update(repr(a.shape).encode())
            h.update(a.tobytes())
        return h.hexdigest()

    def get(self, key: str) -> np.ndarray | None:
        """A copy of the kept answer of ``key`` (memory, then disk), or None."""
        hit = self._memory.get(key)
        if hit is None:
            hit = self._read(key)
            if hit is not None:
                self._remember(key, hit)
        return None if hit is None else hit.copy()

    def put(self, key: str, value: np.ndarray) -> None:
        """Keep a clean answer (a copy) under ``key``, in memory and (when kept there) on disk."""
        value = np.array(value, dtype=np.float64)
        self._remember(key, value)
        self._write(key, value)

    def clear(self) -> None:
        """Forget the in-memory answers (the disk files stay)."""
        self._memory.clear()

    def __len__(self) -> int:
        return len(self._memory)

    def _remember(self, key: str, value: np.ndarray) -> None:
        if len(self._memory) >= self._max:
            self._memory.clear()
        self._memory[key] = value

    def folder(self) -> Path | None:
        """The disk folder of the answers (numba's cache folder of ``disk_of``), or None."""
        if self._folder is False:
            self._folder = None if self._disk_of is None else numba_cache_folder(self._disk_of)
        return self._folder if isinstance(self._folder, Path) else None

    def _path(self, key: str) -> Path | None:
        folder = self.folder()
        return None if folder is None else folder / f"{self.name}-{key[:32]}.json"

    def _read(self, key: str) -> np.ndarray | None:
        path = self._path(key)
        if path is None:
            return None
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            if data.get("format") != _FORMAT or data.get("key") != key:
                return None
            if data.get("digest") != _digest(key, data["shape"], data["values"]):
                return None  # altered or damaged after it was written
            values = np.array([float.fromhex(v) for v in data["values"]], dtype=np.float64)
            if not np.all(np.isfinite(values)):
                return None  # a clean answer is finite (solve_clean)
            return values.reshape(tuple(int(n) for n in data["shape"]))
        except (OSError, ValueError, TypeError, KeyError, AttributeError):
            return None  # absent, unreadable or not ours: a fresh solve (written anew)

    def _write(self, key: str, value: np.ndarray) -> None:
        path = self._path(key)
        if path is None:
            return
        shape, values = list(value.shape), [float(v).hex() for v in value.ravel()]
        text = json.dumps(
            {
                "format": _FORMAT,
                "key": key,
                "shape": shape,
                "values": values,
                "digest": _digest(key, shape, values),
            }
        )
        write_atomic(path, text.encode("utf-8"))  # a failed write: the next process solves


def write_atomic(path: Path, data: bytes) -> bool:
    """Write ``data`` to ``path`` atomically; False if the cache folder is read-only or full.

    A reader sees no file, the old one or the whole new one; no temporary is left behind.
    """
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
        tmp = None
        return True
    except OSError:
        return False
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def _digest(key: str, shape: Any, values: Any) -> str:
    """sha256 (hex) of a kept answer's key, shape and values.

    A file edited after it was written (by hand or by a damaged disk) reads as a miss.
    """
    return hashlib.sha256(json.dumps([key, shape, values]).encode()).hexdigest()


def numba_cache_folder(fn: Callable[..., Any]) -> Path | None:
    """Where numba would cache a kernel defined as ``fn`` (created), or None if nowhere."""
    from numba.core import caching

    source = fn.__code__.co_filename
    for cls in (
        caching.UserProvidedCacheLocator,
        caching.InTreeCacheLocator,
        caching.UserWideCacheLocator,
    ):
        try:
            loc = cls.from_function(fn, source)
            if loc is None:
                continue
            loc.ensure_cache_path()
            return Path(loc.get_cache_path())
        except OSError:
            continue
    return None
