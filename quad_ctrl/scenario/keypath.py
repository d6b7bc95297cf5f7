"""Dotted scenario key paths (``plant.inertia_scale[2]``, ``controllers.hinf.a``).

Setting one in parsed scenario data, and ``--set KEY=VALUE`` overrides: the one implementation
behind sweep parameters, tune parameters and the CLI's ``--set``.
"""

from __future__ import annotations

import math
import re
import tomllib
from typing import Any

from quad_ctrl.errors import ConfigError, escape_text

__all__ = ["KEY_PATH", "apply_overrides", "key_parts", "parse_override", "set_key"]

#: a key path: names joined by dots, each optionally indexed once (``a.b[2].c``)
KEY_PATH = re.compile(r"[A-Za-z_]\w*(\[\d+\])?(\.[A-Za-z_]\w*(\[\d+\])?)*")
_PART = re.compile(r"([A-Za-z_]\w*)(?:\[(\d+)\])?")
#: the fields ``disturbances[i].scale`` multiplies
SCALED_FIELDS = ("amplitude", "value", "std", "impulse", "offset", "speed")


def key_parts(key: str) -> tuple[str | int, ...]:
    """A key path as its parts: ``disturbances[0].scale`` -> ``("disturbances", 0, "scale")``."""
    out: list[str | int] = []
    for part in key.split("."):
        m = _PART.fullmatch(part)
        if m is None:
            return tuple(out)
        out.append(m.group(1))
        if m.group(2) is not None:
            out.append(int(m.group(2)))
    return tuple(out)


def set_key(raw: dict[str, Any], key: str, value: Any, *, src: str = "") -> None:
    """Set ``key`` in parsed scenario data ``raw`` (in place); ConfigError if it cannot be.

    A missing table or 3-vector on the way is created (validation judges it afterwards); a
    scalar indexed at the end (``plant.inertia_scale[2]``) is expanded to three copies first;
    ``disturbances[i].scale`` multiplies that entry's amplitude fields
    (:data:`SCALED_FIELDS`) instead of setting a key.
    """
    parts = key.split(".")
    node: Any = raw
    for n, part in enumerate(parts):
        m = _PART.fullmatch(part)
        if m is None:
            raise ConfigError(f"{src}: key {escape_text(key)!r}: {part!r} is not a key name")
        name, idx = m.group(1), m.group(2)
        last = n == len(parts) - 1
        if name == "scale" and last and isinstance(node, dict):  # disturbances[i].scale
            if isinstance(value, bool) or not isinstance(value, int | float):
                who = src if src.endswith(key) else f"{src}: {escape_text(key)}"
                raise ConfigError(f"{who}: a scale is a number (got {escape_text(repr(value))})")
            scaled = {f: _scaled(node[f], value, key, f, src) for f in SCALED_FIELDS if f in node}
            node.update(scaled)
            return
        if not isinstance(node, dict):
            raise ConfigError(f"{src}: key {escape_text(key)!r}: {part!r} is not inside a table")
        if last and idx is None:
            node[name] = value
            return
        if name not in node:  # a missing optional table or vector: create it (validation judges)
            node[name] = [0.0, 0.0, 0.0] if idx is not None else {}
        if idx is not None:
            seq = node[name]
            if isinstance(seq, (int, float)) and last:  # scalar to expand, e.g. inertia_scale
                seq = node[name] = [float(seq)] * 3
            if not isinstance(seq, list) or int(idx) >= len(seq):
                raise ConfigError(f"{src}: key {escape_text(key)!r}: no item {idx} in {name!r}")
            if last:
                seq[int(idx)] = value
                return
            node = seq[int(idx)]
        else:
            node = node[name]


def _scaled(v: Any, scale: Any, key: str, field: str, src: str) -> Any:
    """``v`` (a number or a list of them) times ``scale``; ConfigError naming ``key`` on overflow.

    A finite scale whose product with a finite amplitude is not finite (1e308 x 0.02) is the
    scale's fault: it is refused naming the key the user set, not the amplitude it made.
    """
    items = v if isinstance(v, list) else [v]
    out = [x * scale for x in items]
    for x, y in zip(items, out, strict=True):
        if isinstance(y, float) and not math.isfinite(y) and math.isfinite(x):
            if isinstance(scale, int | float) and math.isfinite(scale):
                who = src if src.endswith(key) else f"{src}: {escape_text(key)}"
                raise ConfigError(
                    f"{who}: {scale!r} times {field} {x!r} is {y!r}, beyond float64's range "
                    "(the scale must leave the amplitude finite)"
                )
    return out if isinstance(v, list) else out[0]


def parse_override(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` of ``--set``: the key path and the TOML value (ConfigError if neither).

    VALUE is a TOML value (``1.2``, ``[0.1, 0.2, 0.3]``, ``"stand"``, ``true``); a bare word
    that is not one (``stand``, ``none``) is taken as that string.
    """
    key, sep, value = text.partition("=")
    key, value = key.strip(), value.strip()
    if not sep or not KEY_PATH.fullmatch(key):
        raise ConfigError(
            f"--set {escape_text(text)!r}: give KEY=VALUE with a dotted scenario key "
            "(e.g. plant.inertia_scale=1.2, controllers.hinf.a=3.0)"
        )
    try:
        return key, _lists(tomllib.loads(f"v = {value}")["v"])
    except (tomllib.TOMLDecodeError, RecursionError, ValueError):
        if re.fullmatch(r"[A-Za-z_][\w.-]*", value):
            return key, value
        raise ConfigError(
            f"--set {escape_text(key)}: {escape_text(value)!r} is not a TOML value (strings "
            "with spaces or symbols need quotes: KEY='\"a b\"')"
        ) from None


def _lists(v: Any) -> Any:
    return [_lists(x) for x in v] if isinstance(v, (list, tuple)) else v


def apply_overrides(
    raw: dict[str, Any], overrides: list[str] | tuple[str, ...], source: str = ""
) -> dict[str, Any]:
    """A copy of ``raw`` with every ``--set KEY=VALUE`` applied in order.

    ``source``: the file the overrides apply to (its name leads the messages, if given).
    """
    import copy

    out = copy.deepcopy(raw)
    for text in overrides:
        key, value = parse_override(text)
        set_key(out, key, value, src=f"{source}: --set {key}" if source else f"--set {key}")
    return out
