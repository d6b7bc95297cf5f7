"""B vehicles of the closed loop stepped by an outside agent, one control period at a time.

The batched counterpart of :class:`quad_ctrl.sim.session.Session`, behind the vector
environment (:mod:`quad_ctrl.vector_env`): the agent's actions take the place of the
controller's commands, and everything else a run has is the one loop's (the vehicles' work is
:func:`quad_ctrl.sim.drivers.advance`, stepped by :func:`quad_ctrl.sim.drivers.drive_batch` on
the shards' mjBatch, :mod:`quad_ctrl.sim.shards`). No Python runs per vehicle and step.

Each vehicle has its own episodes: :meth:`AgentBatch.begin` starts new ones for some vehicles at
the control step the batch waits at (an autoreset), while the others go on. A vehicle's episode
runs on its own clock (``VI_I0``, the loop step it began at: :func:`~quad_ctrl.sim.drivers.
advance`), so its disturbances, reference, faults, sensors and estimator start at its time 0
exactly as in a single run or a :class:`~quad_ctrl.sim.session.Session` of that episode; each
vehicle has its own disturbance and reference slot, filled on its clock
(:func:`quad_ctrl.sim.tracks.fill_window`).
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from quad_ctrl import rotations
from quad_ctrl.controllers import kernel_api as KA
from quad_ctrl.scenario import Scenario
from quad_ctrl.sim import drivers
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.configure import _ROWS, clear_vehicle, configure_vehicle, site_position
from quad_ctrl.sim.flags import check_flags
from quad_ctrl.sim.loop import _Group
from quad_ctrl.sim.outcome import TERMINATIONS
from quad_ctrl.sim.seeded import configure_seeded
from quad_ctrl.sim.setup import Member, fast_inertia
from quad_ctrl.sim.shards import _STATE, Shard, mark_engine_errors
from quad_ctrl.sim.tracks import fill_window
from quad_ctrl.sim.untimed import untimed

__all__ = ["AgentBatch", "Episode"]

F64 = NDArray[np.float64]
#: a vehicle's step budget: its episodes end by the caller's time limit, not the loop's
_NO_END = 2**62


@dataclass(frozen=True)
class Episode:
    """What a vehicle's new episode starts from.

    Attributes:
        scenario: the episode's scenario (its seed: disturbances, sensor noise and bias).
        inertia_scale: factor on the scenario's plant inertia [-].
        quat0_wxyz: initial attitude (normalised here); omega0_body: initial body rate [rad/s].
    """

    scenario: Scenario
    inertia_scale: float
    quat0_wxyz: F64
    omega0_body: F64


class AgentBatch:
    """``n`` vehicles of ``scenario``'s loop, commanded from outside every control period.

    The batch waits at a control step: the readings of that step are in :attr:`meas`; give the
    commands with :meth:`command`, then :meth:`step` runs every vehicle in an episode to the
    next control step. A vehicle whose episode the loop ended (:attr:`codes`) is skipped until
    :meth:`begin` gives it a new one. No vehicle is in an episode before its first :meth:`begin`.

    Args:
        scenario: the scenario (sensors, rotors, disturbances, limits, outer loop).
        n: number of vehicles (>= 1).
        nthread: threads (0: the usable cores).
    """

    def __init__(self, scenario: Scenario, n: int, *, nthread: int = 0) -> None:
        members = [Member(scenario, "agent", None, None) for _ in range(n)]
        self.g = g = _Group(members, False, nthread, None, agents=True)
        assert g.shards is not None
        self.shards: list[Shard] = g.shards
        # each shard's state views, read once: a view costs ctypes calls, each of which lets
        # another thread take the GIL (a shard's thread waited milliseconds for it per step)
        self._views: list[dict[Any, np.ndarray]] = [{} for _ in self.shards]
        self._bstat = [sh.batch.status() for sh in self.shards]
        # vehicle 0's configuration as the group made it (every vehicle's: one scenario) and
        # its configured state: a new episode of the scenario with another seed starts from
        # it and configures again only what the seed draws (configure_seeded), instead of all
        # of configure_vehicle (~0.5 ms a vehicle, most of an autoreset)
        self._template = {name: getattr(g, name)[0].copy() for name in _ROWS}
        self._template.update({name: self._view(0, bit)[0].copy() for name, bit in _STATE})
        self._template_settling = g.settling[0]
        self.scenario = scenario
        self.n = n
        self.nsub = g.nsub
        self.h = g.h
        self.expanded = fast_inertia(scenario) is not None  # per-vehicle inertia (expanded)
        self._inertia_view = (
            [sh.batch.expand("body_inertia").reshape(sh.batch.nsim, -1, 3) for sh in self.shards]
            if self.expanded
            else None
        )
        self._base_inertia = [p.copy() for p in g.principal]
        # every vehicle its own disturbance and reference slot (each runs on its own clock;
        # the group made them, with a window of L.WINDOW_VEHICLE_STEPS_AGENTS vehicle-steps):
        # the batch returns to Python every control step, so a window bounds only the tracks'
        # memory (n x window x (TR_LEN + RF_LEN) floats) and its fill's fixed cost per slot
        # (~0.1 ms, a few times the per-step work of a vehicle at the runs' 128-step windows)
        g.vi[:, L.VI_TRACK] = g.vi[:, L.VI_REF] = np.arange(n)
        g.vi[:, L.VI_REF_STEP] = 1
        g.status[:, L.ST_CODE] = L.COMPLETED  # no episode yet
        self._shard_of = np.concatenate(
            [np.full(sh.k1 - sh.k0, s, dtype=np.int64) for s, sh in enumerate(self.shards)]
        )
        self._law = drivers.law_pointer(drivers.no_law).address  # drive_batch_at's arguments
        self._mjb_step = drivers.mjb_step_fn().address
        self._pool = (
            ThreadPoolExecutor(max_workers=len(self.shards) - 1, thread_name_prefix="agents")
            if len(self.shards) > 1
            else None
        )
        self.i = 0  # the control step the batch waits at
        self._window(0)

    # -- state ------------------------------------------------------------------------------------
    @property
    def meas(self) -> F64:
        """What each vehicle's flight computer saw at its last control step (B, MS_LEN)."""
        return self.g.meas

    @property
    def codes(self) -> NDArray[np.int64]:
        """Each vehicle's loop status (B,): ``layout.OK`` while in an episode."""
        return self.g.status[:, L.ST_CODE]

    def termination(self, k: int) -> str:
        """Vehicle k's termination name (``running`` while in an episode)."""
        code = int(self.g.status[k, L.ST_CODE])
        return "running" if code == L.OK else TERMINATIONS.get(code, "unknown")

    def steps(self) -> NDArray[np.int64]:
        """Physics steps of each vehicle's episode so far (B,)."""
        return self.i - self.g.vi[:, L.VI_I0]

    def component(self, bit: mujoco.mjtState) -> F64:
        """A state component of every vehicle (B, size), a copy (e.g. mjSTATE_QPOS)."""
        return np.concatenate([self._view(s, bit) for s in range(len(self.shards))])

    def _view(self, s: int, bit: mujoco.mjtState) -> np.ndarray:
        """Shard s's view of a state component (its batch's state rows do not move)."""
        v = self._views[s].get(bit)
        if v is None:
            v = self._views[s][bit] = self.shards[s].batch.component(bit)
        return v

    # -- commands ---------------------------------------------------------------------------------
    def command(self, *, torque_body: Any = None, rotor_thrust: Any = None) -> None:
        """Every vehicle's command of the waiting control step: (B, 3) [N m] or (B, 4) [N].

        Rotor thrusts go to the loop as the wrench they make (as in ``Session.command``).
        """
        out = self.g.out
        out[:] = 0.0
        if rotor_thrust is not None:
            f = np.asarray(rotor_thrust, dtype=float).reshape(self.n, 4)
            w = np.einsum("kij,kj->ki", self.g.alloc, f)
            out[:, KA.OUT_THRUST] = w[:, 0]
            out[:, KA.OUT_HAS_THRUST] = 1.0
            out[:, KA.OUT_TORQUE : KA.OUT_TORQUE + 3] = w[:, 1:]
        else:
            tau = np.asarray(torque_body, dtype=float).reshape(self.n, 3)
            out[:, KA.OUT_TORQUE : KA.OUT_TORQUE + 3] = tau

    def step(self) -> None:
        """Apply the commands and run every vehicle in an episode to the next control step."""
        target = self.i + self.nsub
        with untimed(blas=False):  # MuJoCo's timer callback off (quad_ctrl.sim.untimed)
            ends = self._map(lambda s: self._drive(s, self.i, True))
            if any(code == L.OK for code in ends):  # the window ended at the next control step
                assert target == self.i_end
                self._window(target)
                self._map(lambda s: self._drive(s, target, False) if ends[s] == L.OK else ends[s])
        self.i = target

    def _drive(self, s: int, i: int, resume: bool) -> int:
        """Shard s from step i to its next control step, the window's end, or its last vehicle.

        Returns NEED_COMMAND, OK (the window ended) or COMPLETED (no vehicle left).
        """
        sh, g = self.shards[s], self.g
        address = sh.batch.address
        tbuf, bstat = self._view(s, mujoco.mjtState.mjSTATE_TIME), self._bstat[s]
        while True:
            code, i, failed = drivers.drive_batch_at(
                self._law, self._mjb_step, address, i, self.i_end, resume, tbuf, bstat,
                self._args[s],
            )  # fmt: skip
            if failed:  # MuJoCo raised in step i of some vehicles: they end, the rest go on
                mark_engine_errors(g, sh, i)
                i, resume = i + 1, False
                continue
            return int(code)

    def _map(self, fn: Any) -> list[int]:
        """``fn(s)`` of every shard, side by side.

        Shard 0 runs on the calling thread (one thread fewer to wake per control period), the
        others on the pool.
        """
        if self._pool is None:
            return [fn(s) for s in range(len(self.shards))]
        rest = [self._pool.submit(fn, s) for s in range(1, len(self.shards))]
        first = fn(0)
        return [first, *(f.result() for f in rest)]

    def _window(self, i0: int) -> None:
        """The window of disturbance and reference tracks from loop step i0 (every slot)."""
        g = self.g
        self.i0, self.i_end = i0, i0 + g.window
        g._fill_window(self.i0, self.i_end)
        self._args = [sh.args(g, i0) for sh in self.shards]

    # -- episodes ---------------------------------------------------------------------------------
    def begin(self, ks: Sequence[int], episodes: Sequence[Episode]) -> None:
        """New episodes of vehicles ``ks`` from the waiting control step (their time 0).

        As a Session's set-up: the plant inertia (then MuJoCo's derived constants), the model's
        ``hover`` keyframe, the vehicle's configuration from the episode's scenario, the initial
        attitude and rate, and the first control step's readings.

        Raises:
            ValueError: a new inertia for a vehicle whose plant is not set per vehicle.
        """
        g = self.g
        ks = [int(k) for k in ks]
        if not ks:
            return
        by_shard: dict[int, list[int]] = {}
        for k in ks:
            by_shard.setdefault(int(self._shard_of[k]), []).append(k)
        key = g.model.key("hover").id
        episode_of = dict(zip(ks, episodes, strict=True))
        for s, kk in by_shard.items():
            sh = self.shards[s]
            rows = [k - sh.k0 for k in kk]
            for k, r in zip(kk, rows, strict=True):
                scale = episode_of[k].inertia_scale
                if self._inertia_view is not None:
                    self._inertia_view[s][r, g.quad.body_id] = self._base_inertia[k] * scale
                elif scale != 1.0:
                    raise ValueError(
                        "inertia_scale_range: this vehicle's principal axes are not its body "
                        "axes, so its plant inertia cannot be drawn per vehicle: use (1, 1)"
                    )
            if self._inertia_view is not None:
                sh.batch.set_const(rows)
            sh.batch.reset(key, rows)
            sh.batch.warning_number()[rows] = 0
        # the loop's rows, configured from the staged state (as at a group's set-up)
        g.stage([self.component(bit) for _, bit in _STATE])
        q = g.quad
        for k, ep in zip(ks, episodes, strict=True):
            g.members[k] = mem = Member(ep.scenario, "agent", None, None)
            if self._reseeds(ep.scenario):  # the batch's configuration but what the seed draws
                for name, row in self._template.items():
                    getattr(g, name)[k] = row
                g.settling[k] = self._template_settling  # frozen
                configure_seeded(g, k, ep.scenario)
            else:
                clear_vehicle(g, k)
                configure_vehicle(g, k, mem)
                check_flags(g.flags, g.vi, g.adr, [k])  # the batch's compiled variant's set
            q0 = np.asarray(ep.quat0_wxyz, dtype=float)
            g.qpos[k, q.qpos_quat_adr : q.qpos_quat_adr + 4] = q0 / np.linalg.norm(q0)
            g.qvel[k, q.qvel_rot_adr : q.qvel_rot_adr + 3] = np.asarray(ep.omega0_body, float)
            qn = g.qpos[k, q.qpos_quat_adr : q.qpos_quat_adr + 4]
            g.pos0[k] = site_position(g, k, rotations.quat_to_matrix(qn))
            g.vi[k, L.VI_NSTEPS] = _NO_END
            g.vi[k, L.VI_I0] = self.i
            g.vi[k, L.VI_TRACK] = g.vi[k, L.VI_REF] = k
            g.vi[k, L.VI_REF_STEP] = 1
            g.ref_constant.discard(k)
        for s, kk in by_shard.items():
            sh = self.shards[s]
            rows = [k - sh.k0 for k in kk]
            for name, bit in _STATE:
                self._view(s, bit)[rows] = getattr(g, name)[kk]
            sh.batch.forward(rows)
        g.stage(None)
        fill_window(g, self.i0, self.i_end, start=self.i, vehicles=ks)
        for s, kk in by_shard.items():
            sh = self.shards[s]
            rows = np.array([k - sh.k0 for k in kk], dtype=np.int64)
            tbuf = self._view(s, mujoco.mjtState.mjSTATE_TIME)
            drivers.begin_at(self._law, rows, self.i, tbuf, self._args[s])

    def _reseeds(self, scenario: Scenario) -> bool:
        """Whether ``scenario`` is the batch's but (at most) for its seed (~5 us to check)."""
        sf = self.scenario.file
        return scenario is self.scenario or scenario.file.model_copy(update={"seed": sf.seed}) == sf

    def close(self) -> None:
        """Free the batches and the threads (safe twice)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        for sh in self.shards:
            sh.batch.close()
