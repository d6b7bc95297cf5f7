"""Error messages of scenario files: ``file:line: key.path: problem (got value)``."""

from __future__ import annotations

import difflib
import re
import types
import typing
from contextvars import ContextVar
from typing import Any

from pydantic import BaseModel, ValidationError

from quad_ctrl.errors import ConfigError

#: key paths ``--set`` gave in the scenario being validated (set by ``parse_scenario``): a
#: message at or under one says ``(from --set)``, not a line of the file that does not hold it
SET_KEYS: ContextVar[tuple[tuple[str | int, ...], ...]] = ContextVar("SET_KEYS", default=())
_WITH_SET = " (with --set)"


def _from_set(loc: tuple[str | int, ...], text: str) -> bool:
    """Whether key path ``loc`` is from ``--set`` (:data:`SET_KEYS`).

    It is if ``--set`` gave it or a key holding it, or if it holds a key ``--set`` gave and the
    file ``text`` does not have it (a table ``--set`` made).
    """
    for key in SET_KEYS.get():
        if not any(isinstance(k, int) for k in loc):  # a location given without its index
            key = tuple(k for k in key if isinstance(k, str))
        if key and loc[: len(key)] == key:
            return True
        if loc and key[: len(loc)] == loc and find_line(text, loc, exact=True) is None:
            return True
    return False


def _suggest(model: type[BaseModel] | None, loc: tuple[str | int, ...]) -> str:
    """``; did you mean 'x'?`` for an unknown key ``loc[-1]``: close valid keys of its table.

    The valid keys are the fields (or aliases) of the table's model, found by walking ``loc``
    from ``model``; difflib's close matches (ratio >= 0.6), or nothing.
    """
    node: Any = model
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        fields = getattr(node, "model_fields", None) if isinstance(node, type) else None
        info = next((f for n, f in (fields or {}).items() if (f.alias or n) == part), None)
        if info is None:
            return ""
        node = _table_type(info.annotation)
    fields = getattr(node, "model_fields", None) if isinstance(node, type) else None
    if not fields or not isinstance(loc[-1], str):
        return ""
    close = difflib.get_close_matches(loc[-1], [f.alias or n for n, f in fields.items()], n=3)
    return f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


def _table_type(tp: Any) -> Any:
    """The model a field's annotation holds (through Annotated, Optional and tuples), or None."""
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return _table_type(typing.get_args(tp)[0])
    if origin in (typing.Union, types.UnionType, tuple):
        found = [_table_type(a) for a in typing.get_args(tp) if a is not type(None)]
        return next((f for f in found if f is not None), None)
    return tp if isinstance(tp, type) and issubclass(tp, BaseModel) else None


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


def find_line(text: str, loc: tuple[str | int, ...], *, exact: bool = False) -> int | None:
    """1-based line where key path ``loc`` is defined in TOML ``text`` (best effort).

    An integer in ``loc`` after an array of tables (``[[disturbances]]``) is the table's place
    in it: ``("disturbances", 1, "scale")`` is found under the second ``[[disturbances]]``
    header. Integers after the last key (an item of an array value) are the key's line.
    Without ``exact``, a key the text does not hold gets the line of its table or a parent's.
    """
    if not text or not loc:
        return None
    if not isinstance(loc[-1], str):  # a table of an array of tables, as such
        found = _find(text, list(loc), True)
        if found is not None:
            return found
    want = list(loc)
    while want and not isinstance(want[-1], str):
        want.pop()  # an item of an array value: the key's own line
    return _find(text, want, exact) if want else None


def _find(text: str, want: list[str | int], exact: bool) -> int | None:
    table: list[str | int] = []
    arrays: dict[tuple[str | int, ...], int] = {}  # an array of tables' path -> its last index
    best: int | None = None
    for n, line in enumerate(text.splitlines(), start=1):
        m = _HEADER.match(line)
        if m:
            names = [p.strip().strip('"') for p in m.group(1).split(".")]
            table = _table_path(names, arrays, line.lstrip().startswith("[["))
            if table == want:
                best = best or n
            continue
        km = re.match(r"^\s*([A-Za-z0-9_\-\"]+)\s*=", line)
        if km:
            full = [*table, km.group(1).strip('"')]
            if full == want:
                return n
            if best is None and full[: len(want)] == want and not exact:
                best = n
    if best is None and len(want) > 1 and not exact:
        return _find(text, want[:-1], False)  # the table (an array's: its own header)
    return best


def _table_path(
    names: list[str], arrays: dict[tuple[str | int, ...], int], is_array: bool
) -> list[str | int]:
    """A header's key path, with the index of every array of tables it lies in."""
    path: list[str | int] = []
    for j, name in enumerate(names):
        path.append(name)
        last = j == len(names) - 1
        key = tuple(path)
        if last and is_array:  # a new table of this array
            arrays[key] = arrays.get(key, -1) + 1
            path.append(arrays[key])
        elif key in arrays:  # inside the array's latest table
            path.append(arrays[key])
    return path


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
    model: type[BaseModel] | None = None,
) -> list[str]:
    """One ``source:line: key.path: problem (got value)`` message per error in ``err``.

    Errors a union reports once per alternative at the same place are reported once, at the
    most specific location (the bad item of a vector rather than the union as a whole). An
    unknown key gets the close valid keys of its table when ``model`` (the schema validated,
    at ``prefix``) is given; a key from ``--set`` says so instead of a line (:func:`_where`).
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
        where = _where(source, text, loc)
        if cross:
            msg = f"{_fmt_loc(loc)}: {cross.group(2)}"
        elif kind == "extra_forbidden":
            hint = _suggest(model, inner)
            msg = f"{_fmt_loc(loc)}: unknown key (value {_short(e.get('input'))}){hint}"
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
    model: type[BaseModel] | None = None,
) -> None:
    """Raise one ConfigError carrying every message of ``err`` (see validation_messages)."""
    msgs = validation_messages(err, source, text, prefix, data, model)
    raise ConfigError.from_messages(msgs) from None


def _where(source: str, text: str, loc: tuple[str | int, ...]) -> str:
    """``source:line`` of key path ``loc``; ``source (from --set)`` for a key --set gave."""
    if _from_set(loc, text):
        base = source[: -len(_WITH_SET)] if source.endswith(_WITH_SET) else source
        return f"{base} (from --set)"
    line = find_line(text, loc)
    return f"{source}:{line}" if line else source
