"""A batch's vehicles in shards: one mjBatch per shard, stepped by its own thread.

A group of B > 1 vehicles is split into S contiguous shards: one per core for a compiled law,
and for a Python law one per core with at least ``SHARD_MIN`` vehicles each (so S = 1 below
``2 * SHARD_MIN``). With S > 1 each shard's mjBatch runs on the one thread that drives it, and
the S threads run their windows side by side: the compiled window driver releases the GIL, so a
thread never waits for another, and no thread sleeps between the control work and the physics
step (waking a pool's idle threads cost about 10-25 % of a step on this machine's VM). With
S = 1 (a Python law's small batch, or one core) the mjBatch steps on a pool of all cores and the
control work runs on the calling thread.

Each shard reads and writes its own rows of the group's per-vehicle arrays (views) and its own
mjBatch state rows; the disturbance and reference windows are shared and read-only. A Python law
has one controller instance per shard, and its ``compute`` is called once per control step for
the shard's vehicles (its batch).
"""

from __future__ import annotations

import itertools
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from quad_ctrl import signals
from quad_ctrl.plugin_guard import PluginCallError, error_text
from quad_ctrl.sim import drivers
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.arrays import LoopArrays
from quad_ctrl.sim.cbatch import CBatch

if TYPE_CHECKING:
    from quad_ctrl.controllers import Controller
    from quad_ctrl.sim.group import Group
    from quad_ctrl.sim.loop import _Group

__all__ = [
    "SHARD_MIN",
    "Shard",
    "bare_rate",
    "make_shards",
    "mark_engine_errors",
    "shard_count",
    "usable_cores",
]

#: the fewest vehicles a shard of a split batch holds
SHARD_MIN = 64

_STATE = (
    ("qpos", mujoco.mjtState.mjSTATE_QPOS),
    ("qvel", mujoco.mjtState.mjSTATE_QVEL),
    ("ctrl", mujoco.mjtState.mjSTATE_CTRL),
    ("qfrc", mujoco.mjtState.mjSTATE_QFRC_APPLIED),
    ("xfrc", mujoco.mjtState.mjSTATE_XFRC_APPLIED),
)


def usable_cores() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def shard_count(n: int, nthread: int, *, python_law: bool = False) -> int:
    """Shards of a batch of ``n`` vehicles on ``nthread`` threads (0: the usable cores).

    A compiled law: one per core (at most one per vehicle). A Python law: at least
    :data:`SHARD_MIN` vehicles per shard, so that each ``compute`` stays a batch.
    """
    cores = nthread if nthread > 0 else usable_cores()
    return max(1, min(cores, n // SHARD_MIN if python_law else n))


def _threads(nthread: int, s: int) -> int:
    """Threads of each of s shards' mjBatch: all (usable) cores for one shard, else one."""
    if s > 1:
        return 1
    return nthread if nthread > 0 else usable_cores()


def _bounds(n: int, s: int) -> list[tuple[int, int]]:
    """(k0, k1) of s nearly equal contiguous shards of n vehicles."""
    cuts = [round(j * n / s) for j in range(s + 1)]
    return list(itertools.pairwise(cuts))


@dataclass
class Shard:
    """Vehicles k0 .. k1 - 1 of a group: their mjBatch and controller (a Python law's)."""

    k0: int
    k1: int
    batch: CBatch
    pyctrl: Controller | None = None

    def args(self, g: Group, i0: int) -> LoopArrays:
        """The driver's arrays of the shard's rows and state views from step i0."""
        b = self.batch
        state = [b.component(bit) for _, bit in _STATE]
        if state[4].shape[1] != 6 * g.model.nbody:
            raise AssertionError("the batch's state rows do not match the model")
        return g.loop_arrays(i0, slice(self.k0, self.k1), (*state, b.warning_number()))


def make_shards(g: Group, nthread: int, same: bool, one_base: bool) -> list[Shard]:
    """The shards of group ``g`` (its model, models and principal inertias set), reset.

    ``same``: one plant for all (the batch's model as is); ``one_base``: one base model with
    per-run inertia (expanded, then mj_setConst per run); otherwise each run's own model.
    """
    n, m = g.B, g.model
    s = shard_count(n, nthread, python_law=g.external)
    out = []
    for k0, k1 in _bounds(n, s):
        b = CBatch(m, int(k1 - k0), _threads(nthread, s))
        if same:
            pass
        elif one_base:
            inert = b.expand("body_inertia").reshape(b.nsim, m.nbody, 3)
            for j, k in enumerate(range(k0, k1)):
                inert[j, g.quad.body_id] = g.principal[k]
            b.set_const()
        else:
            b.set_models(g.models[k0:k1])
        b.reset(m.key("hover").id)
        out.append(Shard(int(k0), int(k1), b))
    return out


def stage_state(shards: list[Shard]) -> list[np.ndarray]:
    """The (B, ...) state arrays to configure, from the shards' reset states (``_STATE``'s order).

    The group stages them (:meth:`quad_ctrl.sim.group.Group.stage`).
    """
    return [np.concatenate([sh.batch.component(bit) for sh in shards]) for _, bit in _STATE]


def commit_state(g: Group, shards: list[Shard]) -> None:
    """Write the group's staged state into the shards' rows and compute their forward stages.

    The group then drops its staging arrays: the shards' rows are the only state.
    """
    for sh in shards:
        for name, bit in _STATE:
            sh.batch.component(bit)[:] = getattr(g, name)[sh.k0 : sh.k1]
        sh.batch.forward()


def mark_engine_errors(g: Group, sh: Shard, i: int) -> None:
    """End the shard's live vehicles whose simulation failed in step i as ``MUJOCO_ERROR``.

    MuJoCo's message of each is kept in ``g.engine_errors`` (vehicle -> message).
    """
    for j, msg in sh.batch.errors().items():
        k = sh.k0 + j
        if g.status[k, L.ST_CODE] == L.OK:
            g.status[k] = (L.MUJOCO_ERROR, i, 0)
            g.engine_errors[k] = msg


def run_window(
    g: _Group,
    shards: list[Shard],
    pool: ThreadPoolExecutor | None,
    i0: int,
    i_end: int,
    origin: int | None = None,
) -> bool:
    """Steps i0 .. i_end - 1 of every shard (side by side); True when every vehicle ended.

    ``origin``: the first step of the filled tracks (``g.track``'s row 0; default ``i0``).
    """
    law, mjb = g.law_update, drivers.mjb_step_fn()

    def one(sh: Shard) -> int:
        b = sh.batch
        a = sh.args(g, i0 if origin is None else origin)
        tbuf, bstat = b.component(mujoco.mjtState.mjSTATE_TIME), b.status()
        i, resume = i0, False
        while True:
            try:
                code, i, failed = drivers.drive_batch(
                    law, mjb, b.address, i, i_end, resume, tbuf, bstat, a
                )
            except Exception as exc:
                if g.external:
                    raise  # no controller code ran in the driver
                # the compiled law raised: the loop runs this batch again run by run
                raise PluginCallError(f"in its compiled law: {error_text(exc)}") from exc
            if failed:  # MuJoCo raised in step i of some live vehicles: they end, the rest go on
                mark_engine_errors(g, sh, i)
                i, resume = i + 1, False
                continue
            if code != L.NEED_COMMAND:
                return int(code)
            g._python_command(i, sh.k0, sh.k1, sh.pyctrl)  # raises PluginCallError
            resume = True

    if pool is None:
        codes = [one(sh) for sh in shards]
    else:
        codes = list(pool.map(one, shards))
    return all(c == L.COMPLETED for c in codes)


def bare_rate(
    g: Group, n_runs: int, n_steps: int, nthread: int = 0, *, python_law: bool = False
) -> float:
    """Steps/s of bare ``mjb_step`` on the shards of a batch of ``n_runs`` runs of ``g``'s run.

    The same shard sizes and threads as the loop's, every simulation from ``g``'s initial state
    and controls (``g`` a single-run group).
    """
    import time

    s = shard_count(n_runs, nthread, python_law=python_law)
    batches = []
    for k0, k1 in _bounds(n_runs, s):
        b = CBatch(g.model, int(k1 - k0), _threads(nthread, s))
        b.reset(g.model.key("hover").id)
        for name, bit in _STATE:
            b.component(bit)[:] = getattr(g, name)[0]
        b.forward()
        drivers.bare_batch(drivers.mjb_step_fn(), b.address, 1)  # compiled before the clock starts
        batches.append(b)
    t0 = time.perf_counter()
    if len(batches) == 1:  # in windows (as the loop's), so that a signal is seen in between
        per = max(1, L.WINDOW_VEHICLE_STEPS // batches[0].nsim)
        for i in range(0, n_steps, per):
            drivers.bare_batch(drivers.mjb_step_fn(), batches[0].address, min(per, n_steps - i))
            signals.raise_if_requested()
    else:
        with ThreadPoolExecutor(max_workers=len(batches)) as pool:
            list(
                pool.map(
                    lambda b: drivers.bare_batch(drivers.mjb_step_fn(), b.address, n_steps), batches
                )
            )
    wall = time.perf_counter() - t0
    for b in batches:
        b.close()
    return n_steps * n_runs / wall
