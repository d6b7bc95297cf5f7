"""The loop's windows of disturbance and reference tracks (evaluated in numpy, between windows).

Runs with the same disturbance models, parameters and seed share one track slot, runs with the
same reference and start one reference slot (:func:`quad_ctrl.sim.configure.assign_slots`). A
reference slot whose reference has stopped changing is kept as one row (``VI_REF_STEP`` = 0),
and track columns no disturbance produces are never written (the buffers start zero).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from quad_ctrl.references import constant_from, reference_tracks
from quad_ctrl.sim import layout as L
from quad_ctrl.slots import fields

if TYPE_CHECKING:
    from quad_ctrl.sim.group import Group

__all__ = ["fill_window"]

#: reference track columns: (key of quad_ctrl.references.reference_tracks, offset in ``ref``,
#: width), from the layout's table (``layout.RF``)
_REF_COLUMNS = tuple(fields(L.RF))
#: disturbance track columns: (field of quad_ctrl.disturbances.WrenchTracks, offset in
#: ``track``, width), from the layout's table (``layout.TR``)
_WRENCH_COLUMNS = tuple(fields(L.TR))


def fill_window(
    g: Group, i0: int, i_end: int, *, start: int | None = None, vehicles: Any = None
) -> None:
    """Disturbance wrench of steps i0 .. i_end - 1 and reference of their control rows.

    Each slot is evaluated on its owner's own clock: step i is time ``(i - vi[VI_I0]) h`` of
    the owner's episode (0 for a run). ``start`` (a control step in the window) and
    ``vehicles`` (their slots must be their own) fill only steps ``start`` .. i_end - 1 of
    those vehicles' slots: an agent's autoreset within a window.
    """
    start = i0 if start is None else start
    c0 = start - i0  # first column (track) written
    r0 = start // g.nsub - i0 // g.nsub  # first row (ref) written
    steps = np.arange(start, i_end)
    row0 = start // g.nsub
    rows = (i_end - 1) // g.nsub - row0 + 1
    keep = None if vehicles is None else {int(k) for k in vehicles}
    n = len(steps)
    for slot, k in enumerate(g.track_owner):  # runs with the same disturbances share one
        if keep is not None and k not in keep:
            continue
        sc = g.members[k].scenario
        off = int(g.vi[k, L.VI_I0])
        t = (steps - off) * g.h
        built = g.track_models.get(slot)
        if built is None or built[0] is not sc:  # built once per slot and owner's scenario:
            # the same draws as at set-up, a fresh generator from the seed, in file order
            models = sc.disturbance_models(np.random.default_rng(sc.file.seed))
            built = g.track_models[slot] = (sc, models)
        w = sc.evaluate_tracks(built[1], t)
        tk = g.track[slot]
        for name, col, width in _WRENCH_COLUMNS:
            v = getattr(w, name)
            if v.any():
                tk[c0 : c0 + n, col : col + width] = v
                g.track_written.add((slot, col))
            elif (slot, col) in g.track_written:  # the buffer starts zero: write zeros once
                tk[c0 : c0 + n, col : col + width] = 0.0
                if c0 == 0:
                    g.track_written.discard((slot, col))
    for slot, k in enumerate(g.ref_owner):  # and the same reference and start
        if keep is not None and k not in keep:
            continue
        sc = g.members[k].scenario
        off_rows = int(g.vi[k, L.VI_I0]) // g.nsub
        t_rows = (row0 - off_rows + np.arange(rows)) * g.period
        since = constant_from(sc.file.reference)
        if since is not None and slot in g.ref_constant:
            continue  # a window wholly after the reference stopped changing is kept
        constant = since is not None and t_rows[0] >= since - 1e-12
        t_eval = t_rows[:1] if constant else t_rows  # a constant window: its one row
        tr = reference_tracks(sc, t_eval, pos0_world=g.pos0[k], g=float(g.vf[k, L.VF_G]))
        block = g.ref[slot]
        at = 0 if constant else r0  # a constant slot is read at its row 0
        for name, col, width in _REF_COLUMNS:
            v = np.asarray(tr[name]).reshape(-1, width)
            block[at : at + len(t_eval), col : col + width] = v
        if constant:
            g.ref_constant.add(slot)
            g.vi[g.vi[:, L.VI_REF] == slot, L.VI_REF_STEP] = 0
