"""Generate the README's scenario-key reference from the pydantic schemas (never written twice).

``python -m quad_ctrl.scenario.keyref`` prints the Markdown; ``--write README.md`` replaces the
block between the ``<!-- schema:begin -->`` and ``<!-- schema:end -->`` markers.
"""

from __future__ import annotations

import argparse
import sys
import types
import typing
from pathlib import Path
from typing import Any

from annotated_types import Ge, Gt, Le, Lt, MaxLen
from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from quad_ctrl.controllers import CONTROLLERS
from quad_ctrl.disturbances import DISTURBANCES
from quad_ctrl.scenario.schema import ScenarioFile

__all__ = ["markdown", "replace_block"]

BEGIN, END = "<!-- schema:begin -->", "<!-- schema:end -->"
_COMMON_DIST = {"type", "frame", "t_start", "t_end"}


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is typing.Annotated:
        return _type_name(args[0])
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in args)
    if origin is typing.Literal:
        return " / ".join(repr(a).replace("'", '"') for a in args)
    if origin is tuple and Ellipsis in args:
        return f"array of {_type_name(args[0])}s"
    if origin is tuple:
        inner = {_type_name(a) for a in args if a is not Ellipsis}
        return f"[{len(args)} x {inner.pop()}]" if len(inner) == 1 else "array"
    if origin is dict:
        return "table"
    if tp is type(None):
        return "none"
    return {float: "float", int: "int", str: "string", bool: "bool"}.get(
        tp, getattr(tp, "__name__", str(tp))
    )


_BOUNDS = ((Gt, "gt", ">"), (Ge, "ge", ">="), (Lt, "lt", "<"), (Le, "le", "<="))


def _bounds(tp: Any, info: FieldInfo) -> str:
    metas: list[Any] = list(info.metadata)

    def collect(t: Any) -> None:
        origin = typing.get_origin(t)
        if origin is typing.Annotated:
            for m in typing.get_args(t)[1:]:
                metas.extend(m.metadata if isinstance(m, FieldInfo) else [m])
            collect(typing.get_args(t)[0])
        elif origin in (typing.Union, types.UnionType, tuple):
            for a in typing.get_args(t):
                collect(a)

    collect(tp)
    parts = [
        f"{sym} {getattr(m, attr)}"
        for m in metas
        for cls, attr, sym in _BOUNDS
        if isinstance(m, cls)
    ]
    parts += [
        f"length <= {m.max_length}"
        for m in metas
        if isinstance(m, MaxLen) and _type_name(tp) == "string"
    ]
    text = ", ".join(dict.fromkeys(parts))
    if not text and "float" in _type_name(tp):
        text = "finite"
    return text


def _default(info: FieldInfo) -> str:
    if info.is_required():
        return "**required**"
    d = info.default
    if d is PydanticUndefined:
        return ""
    if isinstance(d, BaseModel):
        return "(table)"
    if d is None:
        return "none"
    if isinstance(d, str):
        return f'"{d}"' if d else '""'
    if isinstance(d, tuple):
        return "[" + ", ".join(repr(x) for x in d) + "]"
    return repr(d)


def _rows(model: type[BaseModel], prefix: str, skip: set[str] = frozenset()) -> list[str]:
    rows = []
    for name, info in model.model_fields.items():
        key = info.alias or name
        if key in skip:
            continue
        tp = info.annotation
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            rows.extend(_rows(tp, f"{prefix}{key}."))
            continue
        inner = [a for a in typing.get_args(tp) if a is not type(None)]
        optional_table = len(inner) == 1 and isinstance(inner[0], type)
        if optional_table and issubclass(inner[0], BaseModel):  # an optional table: its keys
            desc = (info.description or "").replace("|", "/")
            rows.append(f"| `{prefix}{key}` | table or none |  | none | {desc} |")
            rows.extend(_rows(inner[0], f"{prefix}{key}."))
            continue
        desc = (info.description or "").replace("|", "/")
        rows.append(
            f"| `{prefix}{key}` | {_type_name(tp)} | {_bounds(tp, info)} "
            f"| {_default(info)} | {desc} |"
        )
    return rows


def markdown() -> str:
    """The key reference as Markdown tables (one for the top level, controllers, disturbances).

    What each controller and disturbance is, is in the README's generated list of built-ins
    (:mod:`quad_ctrl.readme_lists`); here are their keys, one row each.
    """
    head = "| key | type | range | default | meaning [unit] |\n|---|---|---|---|---|"
    out = ["### Top level and tables", "", head, *_rows(ScenarioFile, "")]
    out += [
        "",
        "### `[controllers.<label>]`",
        "",
        "`controller` names the registered controller (default: the label); the other keys are "
        "its parameters.",
        "",
        "| controller | key | type | range | default | meaning [unit] |",
        "|---|---|---|---|---|---|",
    ]
    for name in CONTROLLERS.names():
        if CONTROLLERS.origin(name) != "quad_ctrl":
            continue
        out += [f"| `{name}` {row}" for row in _rows(CONTROLLERS.get(name).Params, "")]
    first = DISTURBANCES.get(DISTURBANCES.names()[0])
    base = first.Params.__mro__[1]
    common = _COMMON_DIST | set(base.model_fields)
    out += ["", "### `[[disturbances]]`", "", "Keys of every entry:", "", head, *_rows(base, "")]
    out += [
        "",
        "Keys of each type:",
        "",
        "| type | key | type | range | default | meaning [unit] |",
        "|---|---|---|---|---|---|",
    ]
    for name in DISTURBANCES.names():
        if DISTURBANCES.origin(name) != "quad_ctrl":
            continue
        out += [f"| `{name}` {row}" for row in _rows(DISTURBANCES.get(name).Params, "", common)]
    return "\n".join(out) + "\n"


def replace_block(text: str, block: str) -> str:
    """``text`` with the marked block replaced by ``block``."""
    if BEGIN not in text or END not in text:
        raise ValueError(f"markers {BEGIN} / {END} not found")
    pre, rest = text.split(BEGIN, 1)
    _, post = rest.split(END, 1)
    return f"{pre}{BEGIN}\n{block}{END}{post}"


def main(argv: list[str] | None = None) -> int:
    """Print the reference, or write it into a README."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--write", metavar="README", help="replace the marked block in this file")
    args = p.parse_args(argv)
    block = markdown()
    if args.write:
        path = Path(args.write)
        path.write_text(replace_block(path.read_text(), block))
    else:
        sys.stdout.write(block)
    return 0


if __name__ == "__main__":
    sys.exit(main())
