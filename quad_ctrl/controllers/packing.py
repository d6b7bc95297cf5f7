"""A compiled law's flat rows (``params``, ``state``) declared slot by slot, in one place.

A compiled law (:mod:`quad_ctrl.controllers.kernel_api`) reads its parameters from a flat
float64 row and keeps its memory in another. Both layouts are declared once, as named
:class:`Slot` s (an offset and a width), and everything else is generated from that one table:

* a ``Params`` field that goes into the parameter row carries its slot as metadata, next to its
  type and description: ``a: Annotated[Positive, Slot(0)] = Field(...)``; values that are not
  fields (the control period, a flag, a gain computed from the fields) are named slots of the
  row itself (:func:`param_row`);
* :meth:`Row.pack` builds the row a controller hands to :class:`CompiledLaw` (and to its numpy
  form, if that runs the same kernel);
* :meth:`Row.offsets` gives the kernel's offsets as module-level ints, which numba freezes into
  the compiled code as compile-time constants;
* :attr:`Row.size` is the row's length (a law's ``state_size`` is its state row's ``size``).

A row refuses (ValueError at import) slots that overlap or leave a gap, so a mistyped offset
cannot silently alias two values.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel

__all__ = ["Row", "Slot", "param_row"]


@dataclass(frozen=True, slots=True)
class Slot:
    """``width`` consecutive float64 values of a row, the first at offset ``at``.

    Attributes:
        at: offset of the first value in the row (>= 0).
        width: number of values (1 for a scalar, 3 for an (x, y, z) triple, ...).
    """

    at: int
    width: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.at, int) or self.at < 0:
            raise ValueError(f"Slot.at must be an int >= 0, got {self.at!r}")
        if not isinstance(self.width, int) or self.width < 1:
            raise ValueError(f"Slot.width must be an int >= 1, got {self.width!r}")


class Row:
    """Named slots that tile a flat float64 row ``[0, size)`` exactly (no gap, no overlap).

    Args:
        what: what the row is, for messages (e.g. ``"pid params"``).
        slots: name -> slot.
    """

    def __init__(self, what: str, slots: Mapping[str, Slot]) -> None:
        self.what = what
        self.slots: dict[str, Slot] = dict(sorted(slots.items(), key=lambda kv: kv[1].at))
        end = 0
        for name, s in self.slots.items():
            if s.at != end:
                kind = "overlaps the slot before it" if s.at < end else "leaves a gap before it"
                raise ValueError(f"{what}: slot {name!r} at {s.at} {kind} (expected at {end})")
            end = s.at + s.width
        #: the row's length [values]
        self.size = end

    def offsets(self, *names: str) -> tuple[int, ...]:
        """The offsets of the named slots, in the order asked (KeyError names a missing one)."""
        missing = [n for n in names if n not in self.slots]
        if missing:
            raise KeyError(f"{self.what}: no slot {missing[0]!r} (slots: {list(self.slots)})")
        return tuple(self.slots[n].at for n in names)

    def pack(self, source: BaseModel | None = None, **values: Any) -> NDArray[np.float64]:
        """The row, each slot filled from ``values`` or else from ``source``'s field of its name.

        A slot must be filled exactly once: ValueError for a slot neither gives, one both give,
        a value of the wrong width, or a name that is no slot of the row.

        Args:
            source: a validated ``Params`` object (its fields fill the slots of their names).
            **values: the values of the other slots (scalars or array-likes of the slot width).

        Returns:
            (size,) float64 row.
        """
        unknown = [n for n in values if n not in self.slots]
        if unknown:
            raise ValueError(f"{self.what}: no slot {unknown[0]!r} (slots: {list(self.slots)})")
        fields = type(source).model_fields if source is not None else {}
        row = np.zeros(self.size)
        for name, s in self.slots.items():
            if name in values and name in fields:
                raise ValueError(f"{self.what}: slot {name!r} is given and also a field")
            if name in values:
                v = values[name]
            elif name in fields:
                v = getattr(source, name)
            else:
                raise ValueError(f"{self.what}: nothing fills slot {name!r}")
            a = np.asarray(v, dtype=np.float64).reshape(-1)
            if a.size != s.width:
                raise ValueError(f"{self.what}: slot {name!r} takes {s.width} values, got {a.size}")
            row[s.at : s.at + s.width] = a
        return row


def param_row(params_cls: type[BaseModel], what: str, **extra: Slot) -> Row:
    """A law's parameter row: each field of ``params_cls`` with a :class:`Slot`, plus ``extra``.

    Args:
        params_cls: the ``Params`` class whose fields carry ``Slot`` metadata (a subclass may
            pack its own fields into the same row: declare the row on the widest class).
        what: what the row is, for messages.
        **extra: slots that are not fields (values computed from them, or from the controller).

    Returns:
        The row (ValueError if a name is both a field slot and an extra slot).
    """
    slots: dict[str, Slot] = {}
    for name, info in params_cls.model_fields.items():
        found = [m for m in info.metadata if isinstance(m, Slot)]
        if len(found) > 1:
            raise ValueError(f"{what}: field {name!r} declares {len(found)} slots")
        if found:
            slots[name] = found[0]
    for name, s in extra.items():
        if name in slots:
            raise ValueError(f"{what}: {name!r} is a field slot and an extra slot")
        slots[name] = s
    return Row(what, slots)
