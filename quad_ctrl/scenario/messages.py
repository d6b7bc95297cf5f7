"""Error messages of scenario files: ``file:line: key.path: problem (got value)``."""

from __future__ import annotations

import re
from typing import Any

from pydantic import ValidationError

from quad_ctrl.errors import ConfigError


def _tuplify(obj: Any, depth: int = 0) -> Any:
    if depth > 64:
        raise ConfigError("nesting deeper than 64 levels")
    if isinstance(obj, dict):
        return {k: _tuplify(v, depth + 1) for k, v in obj.items()}
    if isinstance(obj, list):
        return tuple(_tuplify(v, depth + 1) for v in obj)
    return obj


def _short(value: Any) -> str:
    r = repr(value)
    return r if len(r) <= 60 else r[:40] + f"...<{len(r)} chars>"


_HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")


def find_line(text: str, loc: tuple[str | int, ...]) -> int | None:
    """1-based line where key path ``loc`` is defined in TOML ``text`` (best effort)."""
    if not text or not loc:
        return None
    keys = [k for k in loc if isinstance(k, str)]
    if not keys:
        return None
    table: list[str] = []
    best: int | None = None
    for n, line in enumerate(text.splitlines(), start=1):
        m = _HEADER.match(line)
        if m:
            table = [p.strip().strip('"') for p in m.group(1).split(".")]
            if table == keys:
                best = best or n
            continue
        km = re.match(r"^\s*([A-Za-z0-9_\-\"]+)\s*=", line)
        if km:
            full = [*table, km.group(1).strip('"')]
            if full == keys:
                return n
            if best is None and full[: len(keys)] == keys:
                best = n
    if best is None and len(keys) > 1:
        return find_line(text, tuple(keys[:-1]))
    return best


def _fmt_loc(loc: tuple[str | int, ...]) -> str:
    out = ""
    for k in loc:
        out += f"[{k}]" if isinstance(k, int) else (f".{k}" if out else str(k))
    return out or "(top level)"


def _clean_loc(loc: tuple[Any, ...], data: Any) -> tuple[str | int, ...]:
    """Keep the parts of a pydantic error location that are real keys/indices of ``data``.

    pydantic inserts union-member tags (``constrained-float``, ``tuple[...]``) into locations;
    walking the parsed TOML keeps only what the user wrote.
    """
    out: list[str | int] = []
    node = data
    for part in loc:
        if isinstance(node, dict) and part in node:
            out.append(part)
            node = node[part]
        elif isinstance(node, tuple | list) and isinstance(part, int) and 0 <= part < len(node):
            out.append(part)
            node = node[part]
        elif isinstance(node, dict) and isinstance(part, str) and not ("[" in part or "-" in part):
            out.append(part)  # a missing required key
            node = None
        elif isinstance(node, tuple | list) and isinstance(part, int):
            out.append(part)  # a missing item
            node = None
    return tuple(out)


def validation_messages(
    err: ValidationError,
    source: str,
    text: str,
    prefix: tuple[str | int, ...] = (),
    data: Any = None,
) -> list[str]:
    """One ``source:line: key.path: problem (got value)`` message per error in ``err``.

    Errors a union reports once per alternative at the same place are reported once, at the
    most specific location (the bad item of a vector rather than the union as a whole).
    """
    raw = [
        (e, _clean_loc(tuple(x for x in e["loc"] if x != "__root__"), data)) for e in err.errors()
    ]
    # an unknown key usually explains a missing one (a typo): report it first; then the most
    # specific location (e.g. the bad item of a vector rather than the union as a whole)
    raw.sort(key=lambda el: (el[0]["type"] != "extra_forbidden", -len(el[1])))
    out: list[str] = []
    kept: list[tuple[str | int, ...]] = []
    for e, inner in raw:
        loc = prefix + inner
        kind = e["type"]
        text_msg = str(e["msg"])
        cross = re.match(r"^(?:Value error, )?@([\w.]+): (.*)$", text_msg, re.S)
        if cross:  # a cross-field rule names its own key path
            loc = prefix + tuple(cross.group(1).split("."))
        elif any(k[: len(loc)] == loc for k in kept):
            continue  # another alternative of a union already reported here
        kept.append(loc)
        line = find_line(text, loc)
        where = f"{source}:{line}" if line else source
        if cross:
            msg = f"{_fmt_loc(loc)}: {cross.group(2)}"
        elif kind == "extra_forbidden":
            msg = f"{_fmt_loc(loc)}: unknown key (value {_short(e.get('input'))})"
        elif kind == "missing" and loc and isinstance(loc[-1], int):
            msg = f"{_fmt_loc(loc[:-1])}: too few items (item {loc[-1]} is missing)"
        elif kind == "missing":
            msg = f"{_fmt_loc(loc)}: required key is missing"
        elif kind in ("too_long", "too_short"):
            msg = f"{_fmt_loc(loc)}: {text_msg}"
        else:
            msg = f"{_fmt_loc(loc)}: {text_msg} (got {_short(e.get('input'))})"
        out.append(f"{where}: {msg}")
    return out


def _raise_validation(
    err: ValidationError,
    source: str,
    text: str,
    prefix: tuple[str | int, ...] = (),
    data: Any = None,
) -> None:
    """Raise one ConfigError carrying every message of ``err`` (see validation_messages)."""
    raise ConfigError.from_messages(validation_messages(err, source, text, prefix, data)) from None


def _where(source: str, text: str, loc: tuple[str | int, ...]) -> str:
    line = find_line(text, loc)
    return f"{source}:{line}" if line else source
