"""Slot tables: the one spec of a flat float64 (or int64) buffer's layout, and what is made from it.

The loop keeps its per-vehicle state in flat buffers (numba record dtypes were measured 2.3-2.7x
slower per field access), indexed by integer offsets that its kernels see as compile-time
constants. Each buffer's layout is written once, as a literal table of :class:`Slot` rows
(name, width, what it holds with frame and unit, and the name of the same quantity elsewhere);
:func:`offsets` makes the flat offsets and the ``*_LEN`` from it, which the defining module
binds as its constants (``layout.VS_F_CMD``), and :func:`view` and :func:`fields` give the named
numpy views and the column maps (the ``Observation`` fields, reference and disturbance tracks,
the recorded log's columns) from the same rows.

Imports nothing of quad_ctrl: the layouts of :mod:`quad_ctrl.sim.layout` and the compiled-law
contract of :mod:`quad_ctrl.controllers.kernel_api` are both made with it.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import NamedTuple

import numpy as np

__all__ = ["Slot", "fields", "offsets", "view"]


class Slot(NamedTuple):
    """One named slot of a buffer's last axis.

    Attributes:
        name: the module constant of its offset, ``PREFIX_WHAT`` (e.g. ``VS_F_CMD``).
        width: number of values (1: a scalar).
        doc: what it holds, with frame and unit.
        field: the name of the same quantity outside the buffer (an ``Observation`` field, a
            ``reference_tracks`` key, a ``WrenchTracks`` or ``RunResult`` field), or None.
    """

    name: str
    width: int
    doc: str
    field: str | None = None


def offsets(prefix: str, table: Sequence[Slot]) -> dict[str, int]:
    """Each slot's offset (in table order, each after the previous one) and ``PREFIX_LEN``.

    Raises:
        ValueError: a name without the ``PREFIX_`` prefix, a repeated name, or a width < 1.
    """
    out: dict[str, int] = {}
    at = 0
    for s in table:
        if not s.name.startswith(prefix + "_") or s.name == f"{prefix}_LEN":
            raise ValueError(f"slot {s.name!r} of table {prefix!r}: not named {prefix}_...")
        if s.name in out:
            raise ValueError(f"slot {s.name!r} of table {prefix!r}: named twice")
        if s.width < 1:
            raise ValueError(f"slot {s.name!r} of table {prefix!r}: width {s.width} < 1")
        out[s.name] = at
        at += s.width
    out[f"{prefix}_LEN"] = at
    return out


def _find(table: Sequence[Slot], name: str) -> tuple[int, Slot]:
    at = 0
    for s in table:
        if s.name == name:
            return at, s
        at += s.width
    raise KeyError(f"no slot {name!r}; slots: {', '.join(s.name for s in table)}")


def view(array: np.ndarray, table: Sequence[Slot], name: str) -> np.ndarray:
    """The named slot of ``array``'s last axis, a view: (..., width), or (...) for width 1.

    E.g. ``view(vs, VS, "VS_F_CMD")`` is the (B, 4) held rotor command of every vehicle.
    """
    at, s = _find(table, name)
    return array[..., at] if s.width == 1 else array[..., at : at + s.width]


def fields(table: Sequence[Slot]) -> Iterator[tuple[str, int, int]]:
    """(field, offset, width) of every slot of ``table`` that has a field name, in table order."""
    at = 0
    for s in table:
        if s.field is not None:
            yield s.field, at, s.width
        at += s.width
