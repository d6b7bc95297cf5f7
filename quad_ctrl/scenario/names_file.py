"""A vehicle file's own element names, carried beside it: ``<model stem>.names.toml``.

``--vehicle path/to/x.xml`` replaces a scenario's ``[vehicle] model`` and drops its
``[vehicle.names]`` (they name another file's elements). A vehicle folder can carry the names
of its own file in ``x.names.toml`` beside ``x.xml``, with the keys of ``[vehicle.names]``
(``body``, ``rotors``, ``gyro``, ``accel``, ``quat``, ``pos``, ``vel``) at the top level or in
a ``[names]`` table; ``--vehicle`` then takes them, so such a file flies any shipped scenario.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from quad_ctrl.errors import ConfigError, escape_text

__all__ = ["names_file", "sidecar_names"]

_MAX_BYTES = 65_536


def names_file(model: Path) -> Path:
    """The names file of vehicle file ``model`` (``x.xml`` -> ``x.names.toml``)."""
    return model.with_name(f"{model.stem}.names.toml")


def sidecar_names(model: Path) -> dict[str, Any] | None:
    """The ``[vehicle.names]`` table beside ``model``, or None when there is no such file.

    ConfigError naming the file for anything that is not a small TOML file with that table
    (its keys are validated with the scenario, as ``[vehicle.names]``).
    """
    from quad_ctrl.resources import read_regular

    path = names_file(model)
    if not path.exists():
        return None
    src = escape_text(path)
    blob = read_regular(path, "vehicle names file", _MAX_BYTES)
    try:
        data = tomllib.loads(blob.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError, ValueError) as exc:
        raise ConfigError(f"{src}: not a TOML names file: {escape_text(exc)}") from None
    table = data.get("names", data)
    if not isinstance(table, dict) or (set(data) - {"names"} and "names" in data):
        raise ConfigError(f"{src}: give the names at the top level or in one [names] table")
    return table
