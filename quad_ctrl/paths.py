"""Locate the shipped models and scenarios, from a checkout or an installed wheel."""

from __future__ import annotations

import errno
import os
from pathlib import Path

__all__ = [
    "broken_link",
    "models_dir",
    "resolve_scenario",
    "scenarios_dir",
    "shipped_scenarios",
]

_PKG = Path(__file__).resolve().parent


def _data_dir(name: str) -> Path:
    # Wheel installs carry the data inside the package (pyproject force-include);
    # an editable install or a checkout finds it beside the package.
    for candidate in (_PKG / "_data" / name, _PKG.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"quad_ctrl data folder {name!r} not found beside {_PKG}")


def models_dir() -> Path:
    """Folder holding ``quadrotor/scene.xml`` and friends."""
    return _data_dir("models")


def scenarios_dir() -> Path:
    """Folder holding the shipped ``*.toml`` scenarios."""
    return _data_dir("scenarios")


def shipped_files(folder: str) -> dict[str, Path]:
    """Shipped ``*.toml`` files of a data folder by file stem (none if the folder is absent).

    ``folder``: ``scenarios``, ``sweeps``, ``tunes`` or ``reports``.
    """
    try:
        where = _data_dir(folder)
    except FileNotFoundError:
        return {}
    return {p.stem: p for p in sorted(where.glob("*.toml"))}


def shipped_scenarios() -> dict[str, Path]:
    """Shipped scenarios by file stem (``paper`` -> ``.../scenarios/paper.toml``)."""
    return shipped_files("scenarios")


def resolve_shipped(name: str | os.PathLike[str], folder: str = "scenarios") -> Path:
    """The file meant by ``name``: a path, or the name of a shipped file of ``folder``.

    The one rule used by the CLI and the Python API alike: an existing file, or anything that
    looks like a path (ends in ``.toml`` or holds a folder separator), is taken as a path;
    otherwise a shipped name (``paper``, ``paper_mc``) is its shipped file, even beside a folder
    of that name (``quad-ctrl run paper --out paper`` makes one). Anything else is returned as a
    path, which then is reported as not found (or as a folder).

    Args:
        name: file path or shipped name.
        folder: the data folder of the shipped names (``scenarios``, ``sweeps``, ``tunes``,
            ``reports``).

    Returns:
        The path to read (not checked for existence).
    """
    p = Path(name)
    text = os.fspath(name)
    if (p.exists() and not p.is_dir()) or p.suffix == ".toml" or "/" in text or os.sep in text:
        return p
    return shipped_files(folder).get(text, p)


def resolve_scenario(name: str | os.PathLike[str]) -> Path:
    """:func:`resolve_shipped` for a scenario (a path, or a shipped scenario's name)."""
    return resolve_shipped(name, "scenarios")


def broken_link(path: Path) -> str | None:
    """Why a path that does not exist is missing, when a symbolic link is the cause, else None.

    ``Path.exists`` is False alike for a missing file, a link to one and a link loop; the loop
    (``a.toml -> b.toml -> a.toml``, or a folder on the way that loops) is named as such, and
    a dangling link names where it points, so that "not found" is said only of a missing file.
    """
    try:
        os.stat(path)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "is a symlink loop (too many levels of symbolic links); not read"
        if os.path.islink(path):
            return f"is a symlink to {os.readlink(path)!r}, which does not exist"
        return None
    return None
