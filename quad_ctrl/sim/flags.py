"""The loop's group flags: switches one for a whole group, compiled in rather than tested.

A group (:class:`quad_ctrl.sim.group.Group`) is B runs of one structure
(:func:`quad_ctrl.sim.setup.structure`: mount, actuation, the model's keywords, the control
period's physics steps and the law). Four of the loop's switches follow from the vehicle's
part of that key alone, so they are the same for every vehicle of the group by construction
(and for every controller of a scenario):

========== ======================================================== ===========================
flag       meaning                                                  from the structure key
========== ======================================================== ===========================
rotors     the mixer path and the rotors' physics step              ``vehicle.actuation``
free       free flight (a free joint; else the stand's pivot)       ``vehicle.mount``
one_sub    control at the physics rate (``nsub == 1``)              ``n_sub``
ground     a floor: ground effect and touchdown                     ``vehicle.ground`` (model)
========== ======================================================== ===========================

The drivers (:mod:`quad_ctrl.sim.drivers`) are compiled once per flag set that a process
uses, with the set's bits as a compile-time constant (:data:`LoopFlags.bits`, a numba
integer literal in every kernel below the driver): each ``if rotors_on(fl, ...)`` of the
per-vehicle, per-step code is then a constant and LLVM removes the dead branch. Every
variant is cached on disk like the other kernels.

The law's own switches (a Python law, a disturbance observer) are per group too, but differ
between the controllers of one scenario: compiled in, the paper scenario's ``hinf`` and
``composite`` would compile two variants in one process (measured: a cold ``quad-ctrl run
paper`` took a third longer, 26.0 s against 19.5 s); they stay run-time reads at a control
step (``vi[k, VI_EXTERNAL]``, the arrays' ``observer``).
The other switches (position or altitude reference, drag, estimator, noise, IMU model,
battery, faults, the mixer kind) are per run: a group may mix them, they stay per-vehicle
reads of ``vi``. The general variant (:data:`GENERAL`) reads every flag per vehicle as
well (``vi``, ``adr``): the reference the specialised variants are tested against bit for
bit.

:func:`group_flags` gives a group's set, from its structure; :func:`check_flags` refuses
(at set-up) a group whose vehicles' own rows disagree with it, instead of running a
variant that would ignore them.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from quad_ctrl.controllers.jit import kernel
from quad_ctrl.sim import layout as L

if TYPE_CHECKING:
    from quad_ctrl.sim.group import Group

__all__ = [
    "FL_FREE",
    "FL_GENERAL",
    "FL_GROUND",
    "FL_ONE_SUB",
    "FL_ROTORS",
    "GENERAL",
    "LoopFlags",
    "check_flags",
    "div_n",
    "div_sub",
    "free_on",
    "ground_on",
    "group_flags",
    "mod_n",
    "mod_sub",
    "rotors_on",
]

#: the bits of :attr:`LoopFlags.bits` (FL_GENERAL: read every flag per vehicle instead)
FL_GENERAL, FL_ROTORS, FL_FREE, FL_ONE_SUB, FL_GROUND = 1, 2, 4, 8, 16


@dataclass(frozen=True, slots=True)
class LoopFlags:
    """A group's flags (see the module's table); ``general``: none of them compiled in.

    Attributes:
        rotors, free, one_sub, ground: the group's switches (ignored when ``general``).
        general: the variant that reads each flag per vehicle (the reference path).
    """

    rotors: bool = False
    free: bool = False
    one_sub: bool = False
    ground: bool = False
    general: bool = False

    @property
    def bits(self) -> int:
        """The set as the drivers' integer (FL_* bits); the general variant's is FL_GENERAL."""
        if self.general:
            return FL_GENERAL
        on = (self.rotors, self.free, self.one_sub, self.ground)
        bits = (FL_ROTORS, FL_FREE, FL_ONE_SUB, FL_GROUND)
        return sum(b for b, x in zip(bits, on, strict=True) if x)

    def describe(self) -> str:
        """The set in words, e.g. ``rotors free one_sub`` (``general``; ``none``)."""
        if self.general:
            return "general"
        on = [f.name for f in fields(self) if f.name != "general" and getattr(self, f.name)]
        return " ".join(on) or "none"


#: the variant reading every flag per vehicle (the specialised ones' reference)
GENERAL = LoopFlags(general=True)


def group_flags(g: Group) -> LoopFlags:
    """The flag set of group ``g``, from what its structure fixes (the module's table)."""
    sf = g.members[0].scenario.file
    return LoopFlags(
        rotors=bool(g.rotors),
        free=g.quad.mount == "free",
        one_sub=g.nsub == 1,
        ground=bool(getattr(sf.vehicle, "ground", False)),
    )


def check_flags(flags: LoopFlags, vi: np.ndarray, adr: np.ndarray, rows: Iterable[int]) -> None:
    """Refuse (ValueError) vehicles of ``rows`` whose ``vi``/``adr`` disagree with ``flags``.

    The specialised drivers do not read these entries: a vehicle configured otherwise than
    its group's flags say would run as the group's, silently. The message names the vehicle,
    the flag, its value in the vehicle's row and in the group's set.
    """
    if flags.general:
        return
    if (adr[L.AD_FREE] != 0) != flags.free:
        raise ValueError(
            f"loop flags: the model's mount (adr free = {int(adr[L.AD_FREE])}) disagrees with "
            f"the group's flags ({flags.describe()})"
        )
    checks = (
        ("rotors", vi[:, L.VI_ROTORS] != 0, flags.rotors),
        ("one_sub", vi[:, L.VI_NSUB] == 1, flags.one_sub),
        ("ground", vi[:, L.VI_GROUND] != 0, flags.ground),
    )
    for name, per_vehicle, want in checks:
        for k in rows:
            if bool(per_vehicle[k]) != want:
                raise ValueError(
                    f"loop flags: vehicle {k} has {name} = {bool(per_vehicle[k])} in its "
                    f"configuration, the group {want} ({flags.describe()}); a group's vehicles "
                    "share one structure (quad_ctrl.sim.setup.structure)"
                )


# --------------------------------------------------------------------------------------------
# the kernels' reads: a constant for a specialised ``fl`` (a literal), per vehicle for GENERAL


@kernel
def rotors_on(fl: int, k: int, vi: np.ndarray) -> bool:
    """Rotor actuation (``vi[k, VI_ROTORS]`` in the general variant)."""
    if fl & FL_GENERAL:
        return vi[k, L.VI_ROTORS] != 0
    return (fl & FL_ROTORS) != 0


@kernel
def free_on(fl: int, adr: np.ndarray) -> bool:
    """Free flight (``adr[AD_FREE]`` in the general variant)."""
    if fl & FL_GENERAL:
        return adr[L.AD_FREE] != 0
    return (fl & FL_FREE) != 0


@kernel
def ground_on(fl: int, k: int, vi: np.ndarray) -> bool:
    """A floor (``vi[k, VI_GROUND]`` in the general variant)."""
    if fl & FL_GENERAL:
        return vi[k, L.VI_GROUND] != 0
    return (fl & FL_GROUND) != 0


@kernel
def mod_n(i: int, n: int) -> int:
    """``i % n`` (Python's, n > 0) without the integer division when n = 1 (most groups)."""
    return 0 if n == 1 else i % n


@kernel
def div_n(i: int, n: int) -> int:
    """``i // n`` (Python's, n > 0) without the integer division when n = 1 (most groups)."""
    return i if n == 1 else i // n


@kernel
def mod_sub(fl: int, i: int, nsub: int) -> int:
    """``i % nsub`` (Python's) for the group's ``nsub``: 0 when ``one_sub``, compiled in."""
    if fl & FL_ONE_SUB and not fl & FL_GENERAL:
        return 0
    return mod_n(i, nsub)


@kernel
def div_sub(fl: int, i: int, nsub: int) -> int:
    """``i // nsub`` (Python's) for the group's ``nsub``: i when ``one_sub``, compiled in."""
    if fl & FL_ONE_SUB and not fl & FL_GENERAL:
        return i
    return div_n(i, nsub)
