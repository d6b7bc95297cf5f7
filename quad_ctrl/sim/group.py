"""The state of one loop group, every field declared and typed, and its one builder.

A group is B runs of one structure (:func:`quad_ctrl.sim.setup.structure`) stepped together:
the compiled model(s), a plain ``MjData`` (B = 1) or the shards' mjBatch (B > 1,
:mod:`quad_ctrl.sim.shards`), and the loop's per-vehicle arrays (layouts in
:mod:`quad_ctrl.sim.layout`). :class:`Group`'s constructor is the only place that sets its
fields; the configuration modules (:mod:`~quad_ctrl.sim.configure`, :mod:`~quad_ctrl.sim.seeded`,
:mod:`~quad_ctrl.sim.ground`, :mod:`~quad_ctrl.sim.battery`) write into its arrays' rows, the
window fills (:mod:`~quad_ctrl.sim.tracks`) into its tracks, and everything else reads it. Its
methods change the few fields that change after set-up: the staged MuJoCo state
(:meth:`Group.stage`) and the run's length (:meth:`Group.set_n_max`).

The loop itself (:class:`quad_ctrl.sim.loop._Group`: windows, Python laws, outcomes) extends it.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from quad_ctrl.controllers import Controller
from quad_ctrl.controllers import kernel_api as KA
from quad_ctrl.plugin_guard import PluginCallError, error_text
from quad_ctrl.scenario import Scenario
from quad_ctrl.sim import drivers, mjbinding, mjtrap
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.arrays import LoopArrays
from quad_ctrl.sim.configure import (
    _ACC_START,
    ModelFacts,
    assign_slots,
    configure_vehicle,
    sensor_age,
)
from quad_ctrl.sim.flags import LoopFlags, check_flags, group_flags
from quad_ctrl.sim.prestart import new_controller
from quad_ctrl.sim.setup import Member, plant_models
from quad_ctrl.sim.shards import Shard, commit_state, make_shards, stage_state
from quad_ctrl.sim.tracks import fill_window
from quad_ctrl.vehicle.quadmodel import QuadModel

if TYPE_CHECKING:
    from quad_ctrl.settling import SettlingRule

__all__ = ["Group"]

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


@dataclass(slots=True, init=False, eq=False, repr=False)
class Group:
    """B runs of one structure: the model, the batch (or MjData) and the loop's arrays.

    Attributes (set by the constructor only):
        members: the runs (a Session's and an AgentBatch's are replaced per episode).
        poll: called between windows (None: never).
        B: number of vehicles.
        models: each vehicle's compiled model (one shared object when the plant is the same).
        principal: each plant's principal moments of inertia (3,) [kg m^2].
        inertias: each plant's reported body-frame inertia diagonal (3,) [kg m^2].
        model: the group's model (the batch's); quad: its QuadModel.
        rotors: rotor actuation (the mixer path); wrench: a wrench-form vehicle.
        nsub: physics steps per control period; period: control period [s]; h: physics step [s].
        n_steps: each run's physics steps (B,); n_max: the most of them (the loop's last step).
        law: the compiled law (None: a Python law); law_update: what the drivers take for it
            (:func:`quad_ctrl.sim.drivers.law_pointer`); external: the law is Python.
        extra: the law's extra signals (Controller.extra_signals).
        has_observer: the law estimates a disturbance.
        pyctrl: the Python controller of a single run (a batch's are its shards').
        shards: the batch's shards (None: a single run on ``data``).
        data: the single run's MjData (None: a batch).
        qpos, qvel, ctrl, qfrc, xfrc: MuJoCo state (B, size): the MjData's views (single run),
            or while a batch is configured the staged rows (:meth:`stage`; None after).
        warn: the MjData's warning counters (1, mjNWARNING) (None: a batch).
        time: ``MjData.time`` of the single run (1,) [s] (the drivers' time buffer).
        errbuf: the trapped step's message buffer (uint8, ERRBUF_LEN).
        engine_errors: vehicle -> MuJoCo's message of its MUJOCO_ERROR.
        window: physics steps per window (a multiple of ``nsub``).
        adr, vi, vf, vs, meas, sring, rring, rng, falloc, alloc, alloc_inv, faults, obs, out,
            cparams, cstate, acc, log, status: the loop's arrays
            (:class:`quad_ctrl.sim.arrays.LoopArrays`).
        pos0: each vehicle's imu site position at the start, world (B, 3) [m].
        settling: each vehicle's settling rule (quad_ctrl.settling.SettlingRule).
        track_owner, ref_owner: the vehicle whose scenario fills each track / reference slot.
        track_models: track slot -> (its owner's scenario, the disturbance models built).
        track, ref: the disturbance and reference tracks of one fill (slots, fill_steps,
            TR_LEN) and (slots, fill_steps // nsub + 1, RF_LEN).
        fill_steps: physics steps of one track fill, whole windows
            (:func:`~quad_ctrl.sim.configure.fill_steps`; an AgentBatch's: one window).
        track_written: (track slot, column) holding nonzero values.
        ref_constant: reference slots that no longer change.
        facts_by_model: model id -> (model, :class:`~quad_ctrl.sim.configure.ModelFacts`).
        flags: the group's flag set (:func:`quad_ctrl.sim.flags.group_flags`), checked against
            every vehicle's configuration: the drivers' variant.
    """

    members: list[Member]
    poll: Callable[[], None] | None
    B: int
    models: list[mujoco.MjModel]
    principal: list[F64]
    inertias: list[F64]
    model: mujoco.MjModel
    quad: QuadModel
    rotors: bool
    wrench: bool
    nsub: int
    period: float
    h: float
    n_steps: I64
    n_max: int
    law: KA.CompiledLaw | None
    law_update: Any
    external: bool
    extra: tuple[str, ...]
    has_observer: bool
    pyctrl: Controller | None
    shards: list[Shard] | None
    data: mujoco.MjData | None
    qpos: F64 | None
    qvel: F64 | None
    ctrl: F64 | None
    qfrc: F64 | None
    xfrc: F64 | None
    warn: NDArray[np.int32] | None
    time: F64
    errbuf: NDArray[np.uint8]
    engine_errors: dict[int, str]
    window: int
    adr: I64
    vi: I64
    vf: F64
    vs: F64
    meas: F64
    sring: F64
    rring: F64
    rng: NDArray[np.uint64]
    falloc: F64
    alloc: F64
    alloc_inv: F64
    faults: F64
    obs: F64
    out: F64
    cparams: F64
    cstate: F64
    acc: F64
    log: F64
    status: I64
    pos0: F64
    settling: list[SettlingRule | None]
    track_owner: list[int]
    ref_owner: list[int]
    track_models: dict[int, tuple[Scenario, list[Any]]]
    track: F64
    ref: F64
    fill_steps: int
    track_written: set[tuple[int, int]]
    ref_constant: set[int]
    facts_by_model: dict[int, tuple[mujoco.MjModel, ModelFacts]]
    flags: LoopFlags

    def __init__(
        self,
        members: list[Member],
        record: bool,
        nthread: int,
        poll: Callable[[], None] | None,
        *,
        agent: tuple[mujoco.MjModel, mujoco.MjData] | None = None,
        agents: bool = False,
    ) -> None:
        """The group of ``members``; ``agent`` and ``agents`` are the environments' forms.

        ``agent``: a Session's B = 1 model and data. ``agents``: B vehicles commanded from
        outside (:class:`quad_ctrl.sim.agents.AgentBatch`), always an mjBatch whose plant
        inertia is per vehicle (expanded) when the vehicles share one base model, and each
        vehicle its own disturbance and reference slot.
        """
        mjbinding.probe()  # once per process: the C binding reads what the Python binding wrote
        self.members = members
        self.poll = poll
        self.engine_errors = {}
        self.errbuf = np.zeros(mjtrap.ERRBUF_LEN, np.uint8)
        self.facts_by_model = {}
        self.B = n = len(members)
        sc0 = members[0].scenario
        # each run's model made the same way alone or in a batch: bit-identical numbers
        if agent is not None:  # a Session: the caller's model and data, the caller's commands
            q_a = QuadModel.from_model(agent[0])
            self.models, one_base = [agent[0]], True
            self.principal = [np.array(agent[0].body_inertia[q_a.body_id])]
        else:
            self.models, self.principal, one_base = plant_models(
                [mem.scenario for mem in members], batched=n > 1 or agents
            )
        # the plant's body-frame diagonal (reported): the principal moments when the principal
        # axes are the body axes (every shared base), else the compiled model's own
        self.inertias = [
            pk.copy() if (one_base and n > 1) else QuadModel.from_model(mk).inertia.copy()
            for mk, pk in zip(self.models, self.principal, strict=True)
        ]
        self.model = self.models[0]
        self.quad = QuadModel.from_model(self.model)
        # the mixer path (rotors, or a wrench-form vehicle's thrust and moments: no lag, delay
        # or faults, each channel clipped to its range)
        self.rotors = sc0.file.vehicle.mixed
        self.wrench = sc0.file.vehicle.actuation == "wrench"
        self.nsub = sc0.n_sub
        self.period = sc0.file.control.period
        self.h = float(self.model.opt.timestep)
        self.n_steps = np.array([m.scenario.n_steps for m in members], dtype=np.int64)
        self.n_max = int(self.n_steps.max())
        law = members[0].law
        self.law = law
        self.external = law is None
        self.extra = members[0].extra  # the law's extra signals (one structure: the same for all)
        self.has_observer = False
        self.pyctrl = None
        spec0 = None
        if agent is None and not agents:
            spec0 = sc0.controller(members[0].label)
            self.has_observer = bool(spec0.cls.has_observer)
            if self.external and n == 1:  # a numpy controller (a batch: one per shard)
                self.pyctrl = new_controller(spec0, self.period, n)
        try:  # the law compiled for the drivers' row types (a plugin's may refuse them)
            self.law_update = drivers.law_pointer(drivers.no_law if law is None else law.update)
        except Exception as exc:
            raise PluginCallError(f"in its compiled law: {error_text(exc)}") from exc
        self.shards = None
        self.time = np.zeros(1)
        m = self.model
        if n == 1 and not agents:
            self.data = mujoco.MjData(m) if agent is None else agent[1]
            d = self.data
            if agent is None:
                mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
            self.stage((d.qpos, d.qvel, d.ctrl, d.qfrc_applied, d.xfrc_applied))
            self.warn = d.warning.number.reshape(1, -1)
        else:
            self.data = None
            self.warn = None
            same = not agents and one_base
            same = same and all(np.array_equal(p, self.principal[0]) for p in self.principal)
            if same:
                # one plant for all: the batch runs one model, made as a single run's is
                # (expanded fields are applied before every step and cost more)
                m = copy.copy(m)
                m.body_inertia[self.quad.body_id] = self.principal[0]
                mujoco.mj_setConst(m, mujoco.MjData(m))
                self.model, self.models = m, [m] * n
            self.shards = make_shards(self, nthread, same, one_base and not same)
            self.stage(stage_state(self.shards))
            if spec0 is not None and self.external:
                for sh in self.shards:
                    sh.pyctrl = new_controller(spec0, self.period, sh.k1 - sh.k0)
        self._allocate(record, agents)
        for k, mem in enumerate(members):
            configure_vehicle(self, k, mem)
        self.flags = group_flags(self)  # the drivers' variant: refused if a vehicle disagrees
        check_flags(self.flags, self.vi, self.adr, range(n))
        if agents:  # every vehicle its own slots (each runs on its own clock)
            self.track_owner, self.ref_owner = list(range(n)), list(range(n))
            self.track = np.zeros((n, self.window, L.TR_LEN))
            self.ref = np.zeros((n, self.window // self.nsub + 1, L.RF_LEN))
            self.fill_steps = self.window  # (an AgentBatch fills window by window itself)
        else:
            self.track_owner, self.ref_owner, self.track, self.ref, self.fill_steps = assign_slots(
                self
            )
        self.track_models = {}  # track slot -> (its owner's scenario, the built models)
        self.track_written = set()  # (track slot, column) holding values
        self.ref_constant = set()  # reference slots that no longer change
        if self.shards is not None:
            commit_state(self, self.shards)
            self.stage(None)  # from here on the shards' rows are the only state
        else:
            mujoco.mj_forward(m, self.data)

    def _allocate(self, record: bool, agents: bool) -> None:
        """The loop's per-vehicle arrays (layouts in :mod:`quad_ctrl.sim.layout`), all zero.

        The window: a single run's :data:`~quad_ctrl.sim.layout.WINDOW_STEPS_SINGLE`; a batch's
        largest shard's vehicles x steps bounded (a window stays well under a second); an
        AgentBatch's bounded by its tracks' memory (it returns to Python every control step).
        """
        n, q, mem = self.B, self.quad, self.members
        adr = np.zeros(L.AD_LEN, dtype=np.int64)
        adr[L.AD_QPOS_QUAT], adr[L.AD_QVEL_ROT] = q.qpos_quat_adr, q.qvel_rot_adr
        adr[L.AD_BODY], adr[L.AD_FREE] = q.body_id, 1 if q.mount == "free" else 0
        adr[L.AD_ROTOR : L.AD_ROTOR + 4] = q.rotor_ids
        adr[L.AD_TORQUE : L.AD_TORQUE + 3] = q.torque_ids
        self.adr = adr
        self.vi = np.zeros((n, L.VI_LEN), dtype=np.int64)
        self.vf = np.zeros((n, L.VF_LEN))
        self.vs = np.zeros((n, L.VS_LEN))
        self.meas = np.zeros((n, L.MS_LEN))
        sdelay = [sensor_age(m.scenario) for m in mem]
        rdelay = [round(m.scenario.file.rotors.delay / self.h) for m in mem]
        self.sring = np.zeros((n, max(sdelay) + 1, L.SR_LEN))
        self.rring = np.zeros((n, max(rdelay) + 1, 4))
        self.rng = np.zeros(n, dtype=np.uint64)
        self.falloc = np.zeros((n, 3, 4))
        self.alloc = np.zeros((n, 4, 4))
        self.alloc_inv = np.zeros((n, 4, 4))
        nf = max([len(m.scenario.file.faults) for m in mem] + [1])
        self.faults = np.zeros((n, nf, 3))
        if agents:
            steps = max(1, min(L.WINDOW_STEPS, L.WINDOW_VEHICLE_STEPS_AGENTS // n))
        elif n == 1:
            steps = L.WINDOW_STEPS_SINGLE
        else:
            per_shard = max((sh.k1 - sh.k0 for sh in self.shards or ()), default=n)
            steps = max(1, min(L.WINDOW_STEPS, L.WINDOW_VEHICLE_STEPS // per_shard))
        self.window = max(1, steps // self.nsub) * self.nsub
        self.obs = np.zeros((n, KA.OBS_LEN))
        nx = len(self.extra)  # the law's extra signals: after the command in out, after the row
        self.out = np.zeros((n, KA.OUT_LEN + nx))
        law = self.law
        np_ = 1 if law is None else law.params.shape[0]
        ns = 1 if law is None else max(law.state_size, 1)
        self.cparams = np.zeros((n, np_))
        self.cstate = np.zeros((n, ns))
        self.acc = np.zeros((n, L.AC_LEN))
        for col, value in _ACC_START:
            self.acc[:, col] = value
        rows = self.n_max // self.nsub if record else 0
        self.log = np.zeros((n, rows, L.LG_LEN + nx))
        self.status = np.zeros((n, L.ST_LEN), dtype=np.int64)
        self.pos0 = np.zeros((n, 3))
        self.settling = [None] * n

    # -- what changes after set-up -----------------------------------------------------------------
    def stage(self, state: Sequence[np.ndarray] | None) -> None:
        """Set (qpos, qvel, ctrl, qfrc, xfrc), each (B, size) or (size,) of one MjData; or None.

        A single run's are its MjData's views; a batch's the rows staged while its vehicles are
        configured (:func:`quad_ctrl.sim.shards.stage_state`), None once they are committed.
        """
        if state is None:
            self.qpos = self.qvel = self.ctrl = self.qfrc = self.xfrc = None
            return
        qpos, qvel, ctrl, qfrc, xfrc = (np.asarray(s).reshape(len(self.members), -1) for s in state)
        self.qpos, self.qvel, self.ctrl, self.qfrc, self.xfrc = qpos, qvel, ctrl, qfrc, xfrc

    def set_n_max(self, n_max: int) -> None:
        """The loop's last step (a Session's episode length) [physics steps]."""
        self.n_max = int(n_max)

    # -- windows -----------------------------------------------------------------------------------
    def _fill_window(self, i0: int, i_end: int) -> None:
        fill_window(self, i0, i_end)

    def loop_arrays(
        self, i0: int, rows: slice = slice(None), state: tuple[Any, ...] | None = None
    ) -> LoopArrays:
        """The drivers' arrays (:class:`~quad_ctrl.sim.arrays.LoopArrays`) of the window from i0.

        ``rows`` selects the vehicles (a shard's), ``state`` their (qpos, qvel, ctrl, qfrc,
        xfrc, warn) views (default: the single run's MjData views); the windows are shared.
        """
        if state is None:
            state = (self.qpos, self.qvel, self.ctrl, self.qfrc, self.xfrc, self.warn)
        r = rows
        return LoopArrays(
            *state, self.adr, self.vi[r], self.vf[r], self.vs[r], self.meas[r], self.sring[r],
            self.rring[r], self.rng[r], self.falloc[r], self.alloc[r], self.alloc_inv[r],
            self.faults[r], self.track, i0, self.ref, i0 // self.nsub, self.obs[r], self.out[r],
            self.cparams[r], self.cstate[r], self.acc[r], self.log[r], self.status[r],
            self.has_observer, self.flags.bits,
        )  # fmt: skip
