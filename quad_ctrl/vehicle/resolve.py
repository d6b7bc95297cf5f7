"""Where a vehicle comes from: shipped names, paths, and the SHA-256 of its MJCF text."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

from quad_ctrl.errors import ConfigError
from quad_ctrl.paths import models_dir
from quad_ctrl.vehicle.constants import SHIPPED_VEHICLES


def shipped_vehicles() -> dict[str, Path]:
    """Shipped vehicles by name -> their MJCF (``models/<name>/<name>.xml``)."""
    out = {}
    root = models_dir()
    for name in SHIPPED_VEHICLES:
        p = root / name / f"{name}.xml"
        if p.is_file():
            out[name] = p
    return out


def resolve_vehicle(
    model: str | Path | None, base_dir: str | Path | None = None
) -> tuple[str, Path]:
    """(label, file) of a vehicle: a shipped name, or a path relative to ``base_dir``.

    Args:
        model: ``None`` (the default ``quadrotor``), a shipped name, or an MJCF path.
        base_dir: folder a relative path is taken from (the scenario file's folder); default
            the working directory.

    Returns:
        The label recorded in outputs (the shipped name, or the resolved path as text) and the
        MJCF file to load (a shipped vehicle's ``scene.xml``, which includes its model).

    Raises:
        ConfigError: the file does not exist or is a folder.
    """
    if model is None:
        model = "quadrotor"
    text = str(model)
    if text in SHIPPED_VEHICLES and "/" not in text and not text.endswith(".xml"):
        own = models_dir() / text / f"{text}.xml"  # shipped_vehicles()'s entry, if it is there
        if own.is_file():
            scene = own.parent / "scene.xml"
            return text, scene if scene.is_file() else own
    shipped = shipped_vehicles()
    p = Path(text).expanduser()
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    if not p.exists():
        raise ConfigError(
            f"{p}: vehicle model file not found (a relative path is taken from the scenario "
            f"file's folder, or from the working directory for --vehicle; shipped vehicles: "
            f"{', '.join(shipped)})"
        )
    if p.is_dir():
        raise ConfigError(f"{p}: vehicle model is a folder, not an MJCF file")
    p = p.resolve()
    return str(p), p


#: model_sha256's answers: file -> (the stat signature of every file hashed, the hash)
_SHA: dict[str, tuple[tuple[tuple[int, ...], ...], list[Path], str]] = {}
#: a file changed less than this long before it was hashed is hashed again next time [ns]
_RACY_NS = 2_000_000_000


def _signature(p: Path) -> tuple[int, ...]:
    st = os.stat(p)
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


def model_sha256(path: Path) -> str:
    """SHA-256 of an MJCF's text: the file, then every file it includes (depth first).

    Read bounded (:func:`quad_ctrl.vehicle.mjcf_files.read_mjcf`, assets not read). The hash
    is kept with each file's (device, inode, size, mtime, ctime) and reused while none of them
    changed; files changed within :data:`_RACY_NS` of being hashed are never reused (a write
    inside one tick of the file system's coarse clock leaves mtime and ctime as they were), so
    a reused hash is the hash a fresh read gives.
    """
    from quad_ctrl.vehicle.mjcf_files import read_mjcf

    key = str(Path(path).absolute())
    hit = _SHA.get(key)
    if hit is not None:
        sigs, paths, sha = hit
        try:
            if tuple(_signature(p) for p in paths) == sigs:
                return sha
        except OSError:
            pass
        del _SHA[key]
    t0 = time.time_ns()
    files = read_mjcf(path, assets=False)
    try:
        sigs = tuple(_signature(p) for p in files.text_paths)
    except OSError:
        return files.sha256
    if all(max(s[3], s[4]) < t0 - _RACY_NS for s in sigs):
        if len(_SHA) >= 64:
            _SHA.clear()
        _SHA[key] = (sigs, list(files.text_paths), files.sha256)
    return files.sha256


@dataclass(frozen=True)
class _Resolved:
    model: str
    path: Path
