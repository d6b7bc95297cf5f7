"""The loop's windows of disturbance and reference tracks (evaluated in numpy, between windows).

Runs with the same disturbance models, parameters and seed share one track slot, runs with the
same reference and start one reference slot (:func:`quad_ctrl.sim.configure.assign_slots`). A
reference slot whose reference has stopped changing is kept as one row (``VI_REF_STEP`` = 0),
and track columns no disturbance produces are never written (the buffers start zero).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quad_ctrl.references import constant_from, reference_tracks
from quad_ctrl.sim import layout as L

__all__ = ["fill_window"]

#: reference track columns: (offset in ``ref``, key of quad_ctrl.references.reference_tracks, width)
_REF_COLUMNS = (
    (L.RF_QUAT, "quat_ref_wxyz", 4),
    (L.RF_OMEGA, "omega_ref_body", 3),
    (L.RF_ALPHA, "alpha_ref_body", 3),
    (L.RF_POS, "pos_ref_world", 3),
    (L.RF_VEL, "vel_ref_world", 3),
    (L.RF_ACC, "acc_ref_world", 3),
    (L.RF_JERK, "jerk_ref_world", 3),
    (L.RF_SNAP, "snap_ref_world", 3),
    (L.RF_YAW, "yaw_ref", 1),
    (L.RF_YAW_RATE, "yaw_rate_ref", 1),
    (L.RF_YAW_ACC, "yaw_acc_ref", 1),
)


#: disturbance track columns: (offset in ``track``, field of quad_ctrl.disturbances.WrenchTracks)
_WRENCH_COLUMNS = (
    (L.TR_TORQUE_BODY, "torque_body"),
    (L.TR_TORQUE_WORLD, "torque_world"),
    (L.TR_FORCE_BODY, "force_body"),
    (L.TR_FORCE_WORLD, "force_world"),
    (L.TR_WIND, "wind_world"),
)


def fill_window(g: Any, i0: int, i_end: int) -> None:
    """Disturbance wrench of steps i0 .. i_end - 1 and reference of their control rows."""
    t = np.arange(i0, i_end) * g.h
    row0 = i0 // g.nsub
    rows = (i_end - 1) // g.nsub - row0 + 1
    t_rows = (row0 + np.arange(rows)) * g.period
    n = len(t)
    for slot, k in enumerate(g.track_owner):  # runs with the same disturbances share one
        sc = g.members[k].scenario
        # the same draws as at set-up: a fresh generator from the seed, in file order
        w = sc.wrench_tracks(t, np.random.default_rng(sc.file.seed))
        tk = g.track[slot]
        for col, name in _WRENCH_COLUMNS:
            v = getattr(w, name)
            if v.any():
                tk[:n, col : col + 3] = v
                g.track_written.add((slot, col))
            elif (slot, col) in g.track_written:  # the buffer starts zero: write zeros once
                tk[:n, col : col + 3] = 0.0
                g.track_written.discard((slot, col))
    for slot, k in enumerate(g.ref_owner):  # and the same reference and start
        sc = g.members[k].scenario
        since = constant_from(sc.file.reference)
        if since is not None and slot in g.ref_constant:
            continue  # a window wholly after the reference stopped changing is kept
        constant = since is not None and t_rows[0] >= since - 1e-12
        t_eval = t_rows[:1] if constant else t_rows  # a constant window: its one row
        tr = reference_tracks(sc, t_eval, pos0_world=g.pos0[k], g=float(g.vf[k, L.VF_G]))
        block = g.ref[slot]
        for col, name, width in _REF_COLUMNS:
            block[: len(t_eval), col : col + width] = np.asarray(tr[name]).reshape(-1, width)
        if constant:
            g.ref_constant.add(slot)
            g.vi[g.vi[:, L.VI_REF] == slot, L.VI_REF_STEP] = 0
