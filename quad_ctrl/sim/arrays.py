"""What the window drivers are given: the loop's arrays, by name (:class:`LoopArrays`).

The drivers (:mod:`quad_ctrl.sim.drivers`) read the arrays of a group or shard of vehicles by
attribute (``a.status``), never by position. The class is a module-level ``NamedTuple``: numba
types it as a named tuple of these fields' types (the same for every law and process), so the
drivers compiled for it are cached on disk, and each field access compiles to the same read of
the tuple as a positional one did.

Every per-vehicle array has the leading vehicle axis ``B`` of the group or shard (a view of
the group's rows); the layouts of their last axes are :mod:`quad_ctrl.sim.layout`'s.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["LoopArrays"]


class LoopArrays(NamedTuple):
    """The arrays of one window of the loop for B vehicles (a run's, or a shard's rows).

    Attributes:
        qpos, qvel, ctrl, qfrc, xfrc: MuJoCo state of each vehicle (B, nq), (B, nv), (B, nu),
            (B, nv) and (B, 6 nbody) (the single run's MjData views, or the shard's mjBatch
            state rows); xfrc holds force then torque per body, world frame [N], [N m].
        warn: MuJoCo's warning counters (B, mjNWARNING), int32.
        adr: model addresses (AD_LEN,), int64, shared by every vehicle.
        vi, vf: per-vehicle configuration (B, VI_LEN) int64 and (B, VF_LEN) float64.
        vs: per-vehicle loop state (B, VS_LEN).
        meas: what the controller saw at the last control step (B, MS_LEN).
        sring: raw sensor readings of recent physics steps (B, NS, SR_LEN).
        rring: rotor commands in transport delay (B, ND, 4) [N].
        rng: the sensor-noise generators' states (B,), uint64.
        falloc: body-z force per rotor thrust (B, 3, 4); alloc, alloc_inv: the mixer's
            allocation matrix and its inverse (B, 4, 4).
        faults: scheduled rotor faults (B, NF, 3): (physics step, rotor index, effectiveness).
        track: disturbance wrench of the window's physics steps (slots, window, TR_LEN).
        i0: the window's first physics step (the origin of ``track``).
        ref: reference of the window's control steps (slots, rows, RF_LEN).
        row0: the window's first control step (the origin of ``ref``).
        obs, out: the compiled law's observation (B, OBS_LEN) and output (B, OUT_LEN + n)
            (:mod:`quad_ctrl.controllers.kernel_api`).
        cparams, cstate: the compiled law's parameters and state rows.
        acc: streamed metrics (B, AC_LEN).
        log: one row per control step (B, rows, LG_LEN + n) ((B, 0, ...) when not recorded).
        status: termination code, step and detail (B, ST_LEN), int64.
        observer: the law estimates a disturbance (its estimate is streamed and logged).
        flags: the group's flag set (:attr:`quad_ctrl.sim.flags.LoopFlags.bits`): the drivers
            run the variant compiled for it (:func:`quad_ctrl.sim.drivers.variant`).
    """

    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray
    qfrc: np.ndarray
    xfrc: np.ndarray
    warn: np.ndarray
    adr: np.ndarray
    vi: np.ndarray
    vf: np.ndarray
    vs: np.ndarray
    meas: np.ndarray
    sring: np.ndarray
    rring: np.ndarray
    rng: np.ndarray
    falloc: np.ndarray
    alloc: np.ndarray
    alloc_inv: np.ndarray
    faults: np.ndarray
    track: np.ndarray
    i0: int
    ref: np.ndarray
    row0: int
    obs: np.ndarray
    out: np.ndarray
    cparams: np.ndarray
    cstate: np.ndarray
    acc: np.ndarray
    log: np.ndarray
    status: np.ndarray
    observer: bool
    flags: int
