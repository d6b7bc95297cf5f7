"""A batch's vehicles in shards: one mjBatch per shard, stepped by its own thread.

A group of B > 1 vehicles is split into S contiguous shards (S = 1 below ``2 * SHARD_MIN``
vehicles or on one core). With S = 1 the shard's mjBatch runs on a thread pool of all cores.
With S > 1 each shard's mjBatch runs on the one thread that drives it, and the S threads run
their windows side by side: the compiled window driver releases the GIL, so a thread never waits
for another, and a shard's threads never sleep between its control work and its physics step
(waking a pool's idle threads costs about 10-25 % of a step on this machine's VM).

Each shard reads and writes its own rows of the group's per-vehicle arrays (views) and its own
mjBatch state rows; the disturbance and reference windows are shared and read-only. A Python law
has one controller instance per shard, and its ``compute`` is called once per control step for
the shard's vehicles (its batch).
"""

from __future__ import annotations

import itertools
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from quad_ctrl.sim import drivers
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.cbatch import CBatch

__all__ = ["SHARD_MIN", "Shard", "bare_rate", "make_shards", "shard_count", "usable_cores"]

#: the fewest vehicles a shard of a split batch holds
SHARD_MIN = 64

#: the per-vehicle arrays a shard sees as its rows (group attributes, leading axis B)
_ROWS = (
    "vi", "vf", "vs", "meas", "sring", "rring", "rng", "falloc", "alloc", "alloc_inv", "faults",
    "obs", "out", "cparams", "cstate", "acc", "log", "status",
)  # fmt: skip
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


def shard_count(n: int, nthread: int) -> int:
    """Shards of a batch of ``n`` vehicles on ``nthread`` threads (0: the usable cores)."""
    cores = nthread if nthread > 0 else usable_cores()
    return max(1, min(cores, n // SHARD_MIN))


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
    """Vehicles k0 .. k1 - 1 of a group: their mjBatch and the window driver's arguments."""

    k0: int
    k1: int
    batch: CBatch
    ctl: NDArray[np.int64] = field(default_factory=lambda: np.zeros(2, dtype=np.int64))
    codes: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    pyctrl: Any = None

    def descriptor(self, g: Any, i0: int) -> NDArray[np.int64]:
        """The window driver's descriptor of this shard's rows for the window from step i0."""
        D, b, m = drivers, self.batch, g.model
        S = mujoco.mjtState
        w = np.zeros(D.D_LEN, dtype=np.int64)
        w[D.D_STATE], w[D.D_NSIM], w[D.D_NSTATE] = b.state().ctypes.data, b.nsim, b.nstate
        w[D.D_TIME] = b.offset(S.mjSTATE_TIME)[0]
        w[D.D_QPOS], w[D.D_NQ] = b.offset(S.mjSTATE_QPOS)
        w[D.D_QVEL], w[D.D_NV] = b.offset(S.mjSTATE_QVEL)
        w[D.D_CTRL], w[D.D_NU] = b.offset(S.mjSTATE_CTRL)
        w[D.D_QFRC] = b.offset(S.mjSTATE_QFRC_APPLIED)[0]
        w[D.D_XFRC], w[D.D_NX] = b.offset(S.mjSTATE_XFRC_APPLIED)
        if (w[D.D_NX], w[D.D_NQ], w[D.D_NV]) != (6 * m.nbody, m.nq, m.nv):
            raise AssertionError("the batch's state rows do not match the model")
        w[D.D_WARN], w[D.D_NWARN] = b.warning_address(), int(mujoco.mjtWarning.mjNWARNING)
        w[D.D_I0], w[D.D_ROW0] = i0, i0 // g.nsub
        w[D.D_OBSERVER] = 1 if g.has_observer else 0
        rows = {name: getattr(g, name)[self.k0 : self.k1] for name in _ROWS}
        own = {"adr": g.adr, "track": g.track, "ref": g.ref, "ctl": self.ctl, "codes": self.codes}
        for j, name in enumerate(D.ARRAYS):
            arr = rows[name] if name in rows else own[name]
            if not arr.flags.c_contiguous or arr.ndim > 3:
                raise AssertionError(f"loop array {name} must be C-contiguous, at most 3-D")
            base = D.D_ARRAYS + 4 * j
            w[base] = arr.ctypes.data
            w[base + 1 : base + 1 + arr.ndim] = arr.shape
        return w


def make_shards(g: Any, nthread: int, same: bool, one_base: bool) -> list[Shard]:
    """The shards of group ``g`` (its model, models and principal inertias set), reset.

    ``same``: one plant for all (the batch's model as is); ``one_base``: one base model with
    per-run inertia (expanded, then mj_setConst per run); otherwise each run's own model.
    """
    n, m = g.B, g.model
    s = shard_count(n, nthread)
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
        out.append(Shard(int(k0), int(k1), b, codes=np.zeros(int(k1 - k0), dtype=np.int64)))
    return out


def stage_state(g: Any, shards: list[Shard]) -> None:
    """The group's (B, ...) state arrays to configure, from the shards' reset states."""
    for name, bit in _STATE:
        setattr(g, name, np.concatenate([sh.batch.component(bit) for sh in shards]))


def commit_state(g: Any, shards: list[Shard]) -> None:
    """Write the configured state into the shards' rows and compute their forward stages."""
    for sh in shards:
        for name, bit in _STATE:
            sh.batch.component(bit)[:] = getattr(g, name)[sh.k0 : sh.k1]
        sh.batch.forward()


def run_window(
    g: Any, shards: list[Shard], pool: ThreadPoolExecutor | None, i0: int, i_end: int
) -> bool:
    """Steps i0 .. i_end - 1 of every shard (side by side); True when every vehicle ended."""
    apply = drivers.apply_function(g.law_update)

    def one(sh: Shard) -> int:
        desc = sh.descriptor(g, i0)
        i, resume = i0, False
        while True:
            code, i, failed = drivers.drive_batch(
                sh.batch.address, apply, desc, sh.ctl, sh.codes, i, i_end, resume
            )
            if failed:
                sh.batch.check(failed, "mjb_step")  # MuJoCo raised an error: named, raised
            if code != L.NEED_COMMAND:
                return int(code)
            g._python_command(i, sh.k0, sh.k1, sh.pyctrl)  # raises _PythonLawError
            resume = True

    if pool is None:
        codes = [one(sh) for sh in shards]
    else:
        codes = list(pool.map(one, shards))
    return all(c == L.COMPLETED for c in codes)


def bare_rate(g: Any, n_runs: int, n_steps: int, nthread: int = 0) -> float:
    """Steps/s of bare ``mjb_step`` on the shards of a batch of ``n_runs`` runs of ``g``'s run.

    The same shard sizes and threads as the loop's, every simulation from ``g``'s initial state
    and controls (``g`` a single-run group).
    """
    import time

    s = shard_count(n_runs, nthread)
    batches = []
    for k0, k1 in _bounds(n_runs, s):
        b = CBatch(g.model, int(k1 - k0), _threads(nthread, s))
        b.reset(g.model.key("hover").id)
        for name, bit in _STATE:
            b.component(bit)[:] = getattr(g, name)[0]
        b.forward()
        drivers.bare_batch(b.address, 1)  # compiled before the clock starts
        batches.append(b)
    t0 = time.perf_counter()
    if len(batches) == 1:
        drivers.bare_batch(batches[0].address, n_steps)
    else:
        with ThreadPoolExecutor(max_workers=len(batches)) as pool:
            list(pool.map(lambda b: drivers.bare_batch(b.address, n_steps), batches))
    wall = time.perf_counter() - t0
    for b in batches:
        b.close()
    return n_steps * n_runs / wall
