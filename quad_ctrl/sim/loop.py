"""The closed loop of B >= 1 vehicles: set-up, windows of physics steps, and outcomes.

:func:`run_loop` is the only way a scenario is simulated (``run``, ``sweep``, ``analyze``,
``bench`` and the environments' reference runs go through it). Runs that can share one
``mujoco.batch.Batch`` (same model structure, control period and law) form a group; a group of
one steps a plain ``MjData``. Per-vehicle differences a group carries: plant inertia, initial
state, disturbances, reference, sensor noise/bias/delay, rotor lag/delay/faults, mixer,
altitude hold, limits, controller parameters (compiled laws) and the run's duration.

Disturbances and references are evaluated a few windows of physics steps at a time, so memory
does not grow with the duration except for the optional per-control-step log.
"""

from __future__ import annotations

import gc
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from quad_ctrl.controllers import Command, Controller, Observation
from quad_ctrl.controllers import kernel_api as KA
from quad_ctrl.plugin_guard import PluginCallError, error_text, law_budget_bytes, quiet_stdout
from quad_ctrl.scenario import Scenario
from quad_ctrl.sim import drivers, mjtrap
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.cbatch import EngineError, is_engine_error
from quad_ctrl.sim.group import Group
from quad_ctrl.sim.outcome import (
    TERMINATIONS,
    Outcome,
    command_into,
    ended_before_start,
    group_outcome,
    warn_unlogged_dhat,
)
from quad_ctrl.sim.prestart import failed_before_start
from quad_ctrl.sim.setup import Member, initial_state, law_bytes, member, structure
from quad_ctrl.sim.shards import run_window
from quad_ctrl.sim.untimed import untimed
from quad_ctrl.slots import fields

__all__ = ["TERMINATIONS", "Outcome", "initial_state", "run_loop"]

F64 = NDArray[np.float64]
#: the Observation's array fields: (field, offset in ``obs``, width), from kernel_api.OBS
_OBS_FIELDS = tuple(fields(KA.OBS))


def run_loop(
    runs: Sequence[tuple[Scenario, str]],
    *,
    record: bool = False,
    nthread: int = 0,
    force_python: bool = False,
    batch: bool = True,
    poll: Callable[[], None] | None = None,
    max_memory: int | None = None,
) -> list[Outcome]:
    """Simulate each (scenario, controller label) run; outcomes in the order given.

    Args:
        runs: the runs.
        record: keep the per-control-step log (single runs, outputs); sweeps stream metrics only.
        nthread: threads of ``mujoco.batch`` (0: all cores).
        force_python: run every law through its numpy ``compute`` (tests, benchmarks).
        batch: group runs into batches (False: every run alone, B = 1).
        poll: called between windows of physics steps; default
            :func:`quad_ctrl.signals.raise_if_requested` (a pending SIGINT/SIGTERM ends the
            run there, as :class:`~quad_ctrl.signals.Interrupted`).
        max_memory: ``--max-memory`` [bytes] (None: the default cap); a quarter of it is the
            budget of a batch's compiled-law parameters and state
            (:func:`quad_ctrl.plugin_guard.law_budget_bytes`): a law over it for one vehicle
            ends that run as ``controller_error``, and larger batches are split.

    A controller's code runs with stdout sent to stderr (:func:`~quad_ctrl.plugin_guard.
    quiet_stdout`), and whatever it raises (construction, ``reset``, ``compute``, its
    compiled law) ends only the run concerned, as ``controller_error`` with the reason: a
    batch in which it raised is run again run by run, so the failing runs alone fail.
    """
    if poll is None:
        from quad_ctrl import signals

        poll = signals.raise_if_requested
    budget = law_budget_bytes(max_memory)
    out: list[Outcome | None] = [None] * len(runs)
    with quiet_stdout():
        members = [member(sc, lab, force_python, budget) for sc, lab in runs]
        for idx, m in enumerate(members):
            if m.error is not None:
                out[idx] = failed_before_start(m)
        for part in batches(members, batch, budget):
            res = _run_group([members[j] for j in part], record, nthread, poll)
            for j, r in zip(part, res, strict=True):
                out[j] = r
    return [r for r in out if r is not None]


def batches(members: Sequence[Member], batch: bool, budget: int) -> list[list[int]]:
    """The runs of each batch :func:`run_loop` steps, as indices into ``members``.

    Members that failed before their run are left out; the others are grouped by
    :func:`~quad_ctrl.sim.setup.structure` (``batch`` False: one run per batch), and a
    group is split so that a batch's compiled-law state stays within ``budget`` [bytes].
    """
    groups: dict[Any, list[int]] = {}
    for idx, m in enumerate(members):
        if m.error is None:
            groups.setdefault(structure(m) if batch else ("alone", idx), []).append(idx)
    out = []
    for idxs in groups.values():
        law = members[idxs[0]].law
        size = len(idxs) if law is None else max(1, budget // law_bytes(law))
        out += [idxs[c0 : c0 + size] for c0 in range(0, len(idxs), size)]
    return out


def _run_group(
    ms: list[Member], record: bool, nthread: int, poll: Callable[[], None] | None
) -> list[Outcome]:
    """The outcomes of one group; if its controller raised, the same runs one at a time."""
    try:
        return _Group(ms, record, nthread, poll).run()
    except PluginCallError as exc:
        if len(ms) == 1:  # raised while the run was set up (reset): it failed before starting
            return [failed_before_start(ms[0], str(exc))]
    except (mujoco.FatalError, EngineError, ValueError) as exc:  # set-up: model, reset, forward
        if not is_engine_error(exc):
            raise
        if len(ms) == 1:
            return [ended_before_start(ms[0], "mujoco_error", f"MuJoCo raised at set-up: {exc}")]
    # attribute the error (a controller's, or MuJoCo's at set-up of the batch): the same runs
    # one at a time (MuJoCo's through the Python binding's mujoco.FatalError)
    return [_run_group([m], record, nthread, poll)[0] for m in ms]


# --------------------------------------------------------------------------------------------
# one group


class _Group(Group):
    """A group (:class:`quad_ctrl.sim.group.Group`, its fields and builder) and its loop."""

    __slots__ = ()

    # -- Python laws ----------------------------------------------------------------------------
    def _python_command(
        self, i: int, k0: int = 0, k1: int | None = None, ctrl: Controller | None = None
    ) -> None:
        """One ``compute`` for vehicles k0 .. k1 - 1 (a shard, or the run) into ``out``.

        Raises PluginCallError if the controller fails.
        """
        k1 = self.B if k1 is None else k1
        ctrl = self.pyctrl if ctrl is None else ctrl
        assert ctrl is not None
        o = self.obs[k0:k1].copy()  # the controller's own copy: views of it below
        n = k1 - k0
        obs = Observation(
            **{name: o[:, at : at + width] for name, at, width in _OBS_FIELDS},
            dt=self.period,
            t=i * self.h,
        )
        try:
            cmd = ctrl.compute(obs)
            if not isinstance(cmd, Command):
                raise TypeError(f"compute returned {type(cmd).__name__}, not a Command")
            command_into(cmd, self.out[k0:k1], n, self.extra)
            if cmd.dhat_body is not None and not self.has_observer:
                warn_unlogged_dhat(type(ctrl))  # dropped: no observer columns (once a class)
        except (Exception, SystemExit) as exc:  # a plugin's bug ends its run, named
            raise PluginCallError(f"in compute(): {error_text(exc)}") from exc

    # -- the loop -------------------------------------------------------------------------------
    def run(self) -> list[Outcome]:
        """Simulate to the end (or every vehicle's failure) and return the outcomes.

        Python's cyclic garbage collector is paused meanwhile: the window fills allocate, and a
        collection of the large heap (numba, numpy, pydantic) while the loop ran measured ~7 %
        of a run (``perf``); reference counting still frees everything the loop drops.
        """
        enabled = gc.isenabled()
        gc.disable()
        try:
            with untimed():  # MuJoCo's timer callback off, one BLAS thread (quad_ctrl.sim.untimed)
                return self._run()
        finally:
            if enabled:
                gc.enable()

    def _run(self) -> list[Outcome]:
        import time

        t0 = time.perf_counter()
        law = self.law_update
        error = ""
        i = 0
        done = False
        pool = None
        if self.shards is not None and len(self.shards) > 1:
            pool = ThreadPoolExecutor(max_workers=len(self.shards), thread_name_prefix="shard")
        try:
            while not done and i <= self.n_max:
                i, done, error = self._window(law, i, pool)
        finally:
            if pool is not None:
                pool.shutdown(wait=True)
        wall = time.perf_counter() - t0
        return [group_outcome(self, k, wall, error) for k in range(self.B)]

    def _window(self, law: Any, i: int, pool: ThreadPoolExecutor | None) -> tuple[int, bool, str]:
        """One window of steps from i: (next step, every vehicle ended, controller error)."""
        error = ""
        i0 = i
        i_end = min(i0 + self.window, self.n_max + 1)
        if i0 % self.fill_steps == 0:  # a fill spans whole windows (configure.fill_steps)
            self._fill_window(i0, min(i0 + self.fill_steps, self.n_max + 1))
        if self.shards is None:
            a = self.loop_arrays(i0 - i0 % self.fill_steps)  # the tracks from the fill's first step
            d = self.data
            resume = False
            while True:
                try:
                    code, i = drivers.drive_single(
                        law, drivers.step_fn(), self.model._address, d._address, i, i_end,
                        resume, self.time, self.errbuf, a,
                    )  # fmt: skip
                except Exception as exc:
                    if self.external:
                        raise  # no controller code ran in the driver
                    # the compiled law raised (or cannot be compiled into the driver)
                    error = f"in its compiled law: {error_text(exc)}"
                    step = round(float(self.time[0]) / self.h)
                    self.status[0] = (L.CONTROLLER_ERROR, step, 0)
                    code = L.CONTROLLER_ERROR
                    break
                if code == L.MUJOCO_ERROR:
                    self.engine_failed()
                if code != L.NEED_COMMAND:
                    break
                try:
                    self._python_command(i)
                except PluginCallError as exc:
                    error = str(exc)
                    self.status[0] = (L.CONTROLLER_ERROR, i, 0)
                    code = L.CONTROLLER_ERROR
                    break
                resume = True
            done = code != L.OK
        else:
            done = run_window(self, self.shards, pool, i0, i_end, i0 - i0 % self.fill_steps)
            i = i_end
        if self.poll is not None:
            self.poll()
        return i, done, error

    def engine_failed(self) -> None:
        """After a trapped MuJoCo error in the single run's step: keep the message, reset.

        The trap left the MjData's stack frames open; ``mj_resetData`` closes them.
        """
        self.engine_errors[0] = mjtrap.message(self.errbuf)
        mujoco.mj_resetData(self.model, self.data)
