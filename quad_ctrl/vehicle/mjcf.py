"""Loading an MJCF into an MjSpec and compiling it; missing mesh and texture assets dropped.

The files are read by :func:`quad_ctrl.vehicle.mjcf_files.read_mjcf` (bounded, regular files
only) and parsed from memory, so MuJoCo never opens a file of its own.
"""

from __future__ import annotations

from pathlib import Path, PurePosixPath
from typing import Any

import mujoco
import numpy as np

from quad_ctrl.errors import ConfigError


def _geom_mass_matters(spec: mujoco.MjSpec, geom: Any) -> bool:
    """Whether a geom's own volume enters its body's mass and inertia."""
    ifg = spec.compiler.inertiafromgeom
    body = geom.parent
    if ifg == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE:
        return False
    if ifg == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_AUTO and body.explicitinertial:
        return False
    mass = float(geom.mass)
    if not np.isnan(mass):
        return mass > 0
    return float(geom.density) > 0


def _drop_missing_assets(spec: mujoco.MjSpec, path: Path) -> list[str]:
    """Remove mesh and texture assets whose files are missing; refuse if mass depended on one.

    Returns:
        Warning messages (what was dropped).
    """
    base = Path(spec.modelfiledir or str(path.parent))
    warnings: list[str] = []
    missing_meshes = []
    read = set(spec.assets)  # what read_mjcf read, by base name (MuJoCo's key)
    for mesh in list(spec.meshes):
        if not mesh.file:
            continue
        f = base / (spec.meshdir or "") / mesh.file
        if _key(mesh.file) not in read:
            missing_meshes.append((mesh, f))
    for mesh, f in missing_meshes:
        users = [g for g in spec.geoms if g.meshname == mesh.name]
        for g in users:
            if _geom_mass_matters(spec, g):
                raise ConfigError(
                    f"{path}: mesh file {f} is missing and geom {g.name or '(unnamed)'!r} of "
                    f"body {g.parent.name!r} takes its mass and inertia from it: the inertia is "
                    "not computable (give the body an <inertial>, or a mass-less mesh geom)"
                )
        for g in users:
            spec.delete(g)
        spec.delete(mesh)
        warnings.append(
            f"mesh asset {f} is missing: dropped mesh {mesh.name!r} and its {len(users)} "
            "geom(s), which carry no mass (the inertias come from the other elements)"
        )
    for tex in list(spec.textures):
        if not tex.file:
            continue
        f = base / (spec.texturedir or "") / tex.file
        if _key(tex.file) not in read:
            for mat in spec.materials:
                mat.textures = ["" if t == tex.name else t for t in mat.textures]
            spec.delete(tex)
            warnings.append(f"texture asset {f} is missing: dropped (visual only)")
    # anything else naming a file must have been read: MuJoCo would open it itself
    others = [(t, t.cubefiles, spec.texturedir) for t in spec.textures]
    others += [(h, [h.file], spec.meshdir) for h in spec.hfields]
    others += [(k, [k.file], spec.meshdir) for k in spec.skins]
    for el, names, sub in others:
        kind = type(el).__name__.removeprefix("Mjs").lower()
        for n in names:
            if n and _key(n) not in read:
                raise ConfigError(
                    f"{path}: asset file {base / (sub or '') / n} of {kind} {el.name!r} is "
                    "missing: it cannot be dropped (give the file, or remove the element)"
                )
    return warnings


def _key(name: str) -> str:
    """MuJoCo's in-memory key of a file name: its base name."""
    return PurePosixPath(str(name)).name


def _load_spec(path: Path) -> mujoco.MjSpec:
    """Parse ``path`` and the files it names from what :func:`read_mjcf` read (bounded)."""
    return _load_spec_files(path)[0]


def _load_spec_files(path: Path) -> tuple[mujoco.MjSpec, str]:
    """:func:`_load_spec` and the SHA-256 of every byte it read (``MjcfFiles.files_sha256``)."""
    from quad_ctrl.vehicle.mjcf_files import read_mjcf

    files = read_mjcf(path)
    try:
        spec = mujoco.MjSpec.from_string(files.xml, include=files.includes, assets=files.assets)
    except Exception as exc:  # MuJoCo raises ValueError with the parser's message
        raise ConfigError(f"{path}: not a valid MJCF file: {_oneline(exc)}") from None
    return spec, files.files_sha256


def _oneline(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _compile(spec: mujoco.MjSpec, path: Path) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as exc:
        raise ConfigError(f"{path}: MuJoCo cannot compile the model: {_oneline(exc)}") from None


def _compile_cached(spec: mujoco.MjSpec, path: Path, files_sha256: str) -> mujoco.MjModel:
    """:func:`_compile` of a file's own spec (missing assets and keyframes dropped), kept.

    The key is the files' bytes and the path (:mod:`quad_ctrl.vehicle.model_cache`).
    """
    from quad_ctrl.vehicle.model_cache import cached_model, clean_compile, model_key

    key = model_key("file", files_sha256, [str(path)])
    return cached_model(key, lambda: clean_compile(lambda: _compile(spec, path)))
