"""Strict JSON for every JSON output: a non-finite number is ``null`` with a ``<key>_reason``.

JSON has no NaN or infinity (RFC 8259); Python's ``json`` would write ``NaN``, which strict
parsers refuse. Every JSON quad_ctrl writes or prints (``summary.json``, ``analysis.json``,
the manifest, ``list --json``, ``bench --json``) goes through :func:`dumps`, which

* turns numpy scalars and arrays into Python numbers and lists;
* replaces a non-finite float under a key ``k`` by ``null`` and adds ``k_reason`` (e.g.
  ``"not a finite number (nan)"``) unless the writer gave a reason of its own;
* replaces non-finite elements of a list under ``k`` by ``null`` and adds ``k_reason`` naming
  the elements;
* then writes with ``allow_nan=False``, so nothing non-finite can slip through.
"""

from __future__ import annotations

import json
import math
from pathlib import PurePath
from typing import Any

import numpy as np

__all__ = ["dumps", "loads_strict", "strict"]


def _why(x: float) -> str:
    return f"not a finite number ({'nan' if math.isnan(x) else '+inf' if x > 0 else '-inf'})"


def _plain(x: Any) -> Any:
    """Numpy and path values as plain JSON types (recursion happens in :func:`strict`)."""
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    if isinstance(x, PurePath):
        return str(x)
    return x


def _clean(x: Any) -> tuple[Any, str | None]:
    """(JSON-safe copy, reason if ``x`` itself or elements of it were non-finite)."""
    x = _plain(x)
    if isinstance(x, float) and not math.isfinite(x):
        return None, _why(x)
    if isinstance(x, dict):
        return strict(x), None
    if isinstance(x, list | tuple):
        out, bad = [], []
        for i, v in enumerate(x):
            c, why = _clean(v)
            out.append(c)
            if why is not None:
                bad.append((i, why))
        if not bad:
            return out, None
        shown = ", ".join(f"[{i}] {w}" for i, w in bad[:8])
        more = f" and {len(bad) - 8} more" if len(bad) > 8 else ""
        return out, f"element(s) {shown}{more} replaced by null"
    return x, None


def strict(data: dict[Any, Any]) -> dict[str, Any]:
    """A copy of ``data`` with every non-finite number ``null`` and its ``<key>_reason`` added."""
    out: dict[str, Any] = {}
    reasons: dict[str, str] = {}
    for key, value in data.items():
        k = str(key)
        out[k], why = _clean(value)
        if why is not None:
            reasons[f"{k}_reason"] = why
    for rk, why in reasons.items():
        if out.get(rk) is None:  # a writer's own reason wins
            out[rk] = why
    return out


def dumps(data: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`strict` data, refusing anything non-finite that remains."""
    clean, why = _clean(data)
    if why is not None:  # a bare list or number at the top: no key to carry the reason
        clean = {"value": clean, "value_reason": why}
    return json.dumps(clean, allow_nan=False, **kwargs)


def _refuse_constant(name: str) -> None:
    raise ValueError(f"non-standard JSON constant {name}")


def loads_strict(text: str | bytes) -> Any:
    """Parse JSON refusing ``NaN`` / ``Infinity`` (what a strict parser does)."""
    return json.loads(text, parse_constant=_refuse_constant)
