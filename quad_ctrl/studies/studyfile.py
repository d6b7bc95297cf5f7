"""Reading a study file (a sweep or a tune): strict TOML into its schema, and its base scenario."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from quad_ctrl.errors import ConfigError, escape_text
from quad_ctrl.scenario.messages import _raise_validation, _tuplify

__all__ = ["base_scenario_path", "read_study_file"]

M = TypeVar("M", bound=BaseModel)


def read_study_file(
    path: str | Path, what: str, max_bytes: int, model: type[M], shipped: str = ""
) -> tuple[M, str]:
    """The validated ``model`` of a study file and the file's name for messages (ConfigError).

    Regular files only, at most ``max_bytes``, UTF-8 TOML; every schema error names the file,
    the line, the key and the value. ``shipped``: the data folder of the kind's shipped files
    (``sweeps``, ...), listed when ``path`` is not found.
    """
    from quad_ctrl.paths import broken_link, shipped_files
    from quad_ctrl.resources import read_regular

    src = escape_text(path)
    if shipped and not Path(path).exists() and broken_link(Path(path)) is None:
        names = shipped_files(shipped)
        hint = f" (nor a shipped one: {', '.join(names)})" if names else ""
        raise ConfigError(f"{src}: {what} not found{hint}")
    blob = read_regular(Path(path), what, max_bytes)  # regular files only (no FIFO)
    try:
        text = blob.decode("utf-8")
        raw = tomllib.loads(text)
    except UnicodeDecodeError:
        raise ConfigError(f"{src}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{src}: TOML syntax error: {exc}") from None
    except (RecursionError, ValueError) as exc:
        raise ConfigError(f"{src}: TOML rejected: {exc}") from None
    data: Any = _tuplify(raw)
    try:
        return model.model_validate(data), src
    except ValidationError as exc:
        _raise_validation(exc, src, text, data=data, model=model)
        raise


def base_scenario_path(study: Path, base: str, src: str, key: str = "base") -> Path:
    """The scenario file a study's ``base`` names (ConfigError if none).

    A path beside the study file or as given wins over a shipped name (as for ``run``); a
    folder, a pipe or an unknown name is refused.
    """
    from quad_ctrl.paths import broken_link, shipped_scenarios

    near = (study.parent / base, Path(base))
    found = next((c for c in near if c.is_file()), None)
    if found is not None:
        return found
    shipped = shipped_scenarios()
    if base in shipped:
        return shipped[base]
    there = next((c for c in near if c.exists()), None)
    if there is not None:
        kind = "a folder" if there.is_dir() else "a pipe, device or socket"
        raise ConfigError(
            f"{src}: {key}: {escape_text(there)!r} is {kind}, not a scenario file; not read"
        )
    link = next((r for r in map(broken_link, near) if r is not None), None)
    if link is not None:
        raise ConfigError(f"{src}: {key}: {escape_text(base)!r} {link}")
    raise ConfigError(
        f"{src}: {key}: scenario {escape_text(base)!r} not found (shipped: {', '.join(shipped)})"
    )
