"""The one closed loop: :func:`advance` steps one vehicle through one physics step's control work.

Two drivers call it and nothing else steps a closed loop:

* :func:`drive_single` (B = 1) runs a window of physics steps entirely in compiled code, calling
  MuJoCo's C ``mj_step`` on a plain ``MjData`` directly (no Python per step) through
  :func:`quad_ctrl.sim.mjtrap.trapped_step`, which turns an engine error into the run's
  ``MUJOCO_ERROR`` with MuJoCo's message instead of MuJoCo's ``exit(1)``;
* :func:`drive_batch` (B > 1) runs a window of steps of one shard of a batch
  (:mod:`quad_ctrl.sim.shards`): every live vehicle's work, then ``mjb_step`` of the shard's
  mjBatch (MuJoCo's batch C API, :mod:`quad_ctrl.sim.cbatch`), without the GIL; the batch API
  traps an engine error per simulation, and the driver returns the step of a vehicle's first
  one (the caller marks it ``MUJOCO_ERROR``; the others go on).

A compiled law (:mod:`quad_ctrl.controllers.kernel_api`) is called inside :func:`advance`. A
Python law (``external``) makes the driver return :data:`~quad_ctrl.sim.layout.NEED_COMMAND`
at a control step; Python fills ``out`` with one ``compute`` for the run or shard and calls the
driver again with ``resume`` set, which finishes that step after the law.

The law and MuJoCo's step functions reach the drivers as C function pointers
(:class:`CFunction`, numba's first-class function type), never as globals or dispatcher
arguments: the drivers' types are then the same for every law and process, so they are cached
on disk like every other kernel, and a process only looks them up (a fresh ``quad-ctrl run``
compiled them for seconds per law before). :func:`law_pointer` gives a compiled law's pointer;
the indirect call costs about as much as the direct one (measured in the note of 0.4.0).

The group's flags (:mod:`quad_ctrl.sim.flags`) are compiled in: the entries run the
:func:`variant` of ``a.flags``, whose kernels see the set as an integer literal (each variant
cached on disk, compiled only when a process first uses it).
"""

from __future__ import annotations

import ctypes
import functools
from typing import Any, NamedTuple

import numpy as np
from numba import types

from quad_ctrl.controllers.jit import function_at, kernel
from quad_ctrl.sim.actuation import _fail
from quad_ctrl.sim.arrays import LoopArrays
from quad_ctrl.sim.cbatch import mjb_step as _mjb_step_ctypes
from quad_ctrl.sim.flags import div_sub, mod_sub
from quad_ctrl.sim.kernel import post_step, pre_step
from quad_ctrl.sim.layout import (
    COMPLETED,
    MUJOCO_ERROR,
    NEED_COMMAND,
    OK,
    ST_CODE,
    VI_EXTERNAL,
    VI_I0,
    VI_NSUB,
)
from quad_ctrl.sim.mjtrap import trapped_step

__all__ = ["LAW_SIG", "CFunction", "Drivers", "advance", "bare_batch", "begin_at", "drive_batch",
           "drive_batch_at", "drive_single", "drive_single_at", "law_at", "law_pointer",
           "mjb_step_fn", "no_law", "step_fn", "variant"]  # fmt: skip

_ROW = types.Array(types.float64, 1, "C")
#: a compiled law's type: law(obs, params, state, out), each a C-contiguous float64 row
LAW_SIG = types.void(_ROW, _ROW, _ROW, _ROW)
#: the trapped single-run step: (m, d, errbuf, time_out) -> 0, or 1 after an engine error
_STEP_SIG = types.int32(types.int64, types.int64, types.uint64, types.uint64)
#: mjb_step(batch, ids, nid, nstep, stage) -> failed simulations
_MJB_STEP_SIG = types.int32(types.int64, types.int64, types.int32, types.int32, types.int32)
_ZERO, _ONE = np.int32(0), np.int32(1)  # the C ints of mjb_step(b, 0, 0, 1, 0)


class CFunction(types.WrapperAddressProtocol):
    """A C function pointer with its numba signature (a first-class function argument).

    Attributes:
        address: the function's address; owner: the object that keeps the code alive.
    """

    def __init__(self, address: int, sig: Any, owner: Any) -> None:
        self.address, self._sig, self.owner = int(address), sig, owner

    def __wrapper_address__(self) -> int:
        return self.address

    def signature(self) -> Any:
        """The numba signature of the function."""
        return self._sig


_LAWS: dict[int, CFunction] = {}


def law_pointer(law: Any) -> Any:
    """What the drivers take as a compiled law (a numba dispatcher).

    A law of the package: its C pointer, compiled for :data:`LAW_SIG` once, so the drivers are
    the cached ones. A plugin's law: the dispatcher itself, for which numba compiles the drivers
    in each process (seconds, not cached) but carries an exception the law raises out of the
    driver with its message (through a C pointer it would be lost): the run then ends as
    ``controller_error`` naming it. The package's laws raise nothing.

    Raises:
        numba.core.errors.TypingError: the law cannot take the four float64 rows.
    """
    module = getattr(getattr(law, "py_func", None), "__module__", "") or ""
    if not module.startswith("quad_ctrl."):
        return law
    ptr = _LAWS.get(id(law))
    if ptr is None or ptr.owner is not law:
        law.compile(LAW_SIG.args)
        cres = law.get_compile_result(LAW_SIG)
        address = cres.library.get_pointer_to_function(cres.fndesc.llvm_cfunc_wrapper_name)
        ptr = _LAWS[id(law)] = CFunction(address, LAW_SIG, law)
    return ptr


def _ctypes_pointer(fn: Any, sig: Any) -> CFunction:
    return CFunction(ctypes.cast(fn, ctypes.c_void_p).value or 0, sig, fn)


@functools.cache
def step_fn() -> CFunction:
    """mj_step + mj_getState(mjSTATE_TIME) with MuJoCo's errors trapped (:mod:`~.mjtrap`)."""
    return _ctypes_pointer(trapped_step(), _STEP_SIG)


@functools.cache
def mjb_step_fn() -> CFunction:
    """MuJoCo's batch ``mjb_step`` (:mod:`quad_ctrl.sim.cbatch`)."""
    return _ctypes_pointer(_mjb_step_ctypes, _MJB_STEP_SIG)


@kernel
def no_law(obs: np.ndarray, params: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """Placeholder law of Python controllers (the driver returns before calling it)."""


@kernel
def advance(law: Any, fl: int, k: int, i: int, resume: bool, t_now: float, a: LoopArrays) -> int:
    """Vehicle k's control work for physics step i (before ``mj_step``): the one loop body.

    ``a`` is the loop's arrays by name (:class:`quad_ctrl.sim.arrays.LoopArrays`), ``fl`` the
    group's flags (a literal in a :func:`variant`). Returns OK, NEED_COMMAND (a Python law
    must fill ``out[k]``) or a termination code.

    The vehicle's own step is ``i - vi[k, VI_I0]`` (its episode began at loop step
    ``VI_I0``, a control step: 0 for a run, later for an agent's autoreset); the windows' origins
    ``i0``/``row0`` are shifted alike, so the windows are still indexed by the loop's step.
    """
    vi = a.vi
    off = vi[k, VI_I0]
    nsub = vi[k, VI_NSUB]
    ik, i0k, row0k = i - off, a.i0 - off, a.row0 - div_sub(fl, off, nsub)
    if not resume:
        code = pre_step(
            fl, k, ik, t_now, a.qpos, a.qvel, a.warn, a.adr, vi, a.vf, a.vs, a.meas, a.sring, a.rng,
            a.falloc, a.xfrc, a.ref, row0k, a.obs, a.out, a.status,
        )  # fmt: skip
        if code != OK:
            return code
        if mod_sub(fl, ik, nsub) == 0:
            if vi[k, VI_EXTERNAL] != 0:
                return NEED_COMMAND
            law(a.obs[k], a.cparams[k], a.cstate[k], a.out[k])
    return post_step(
        fl, k, ik, a.qpos, a.qvel, a.ctrl, a.qfrc, a.xfrc, a.adr, vi, a.vf, a.vs, a.meas, a.track,
        i0k, a.ref, row0k, a.out, a.obs, a.alloc, a.alloc_inv, a.rring, a.faults, a.acc, a.log,
        a.status, a.observer,
    )  # fmt: skip


@kernel
def _drive_single(
    law: Any,
    step: Any,
    fl: int,
    m_ptr: int,
    d_ptr: int,
    i_start: int,
    i_stop: int,
    resume: bool,
    tbuf: np.ndarray,
    errbuf: np.ndarray,
    a: LoopArrays,
) -> tuple[int, int]:
    """Steps i_start .. i_stop - 1 of vehicle 0 with ``mj_step``; returns (code, next step).

    ``law`` is :func:`law_pointer` of the compiled law, ``step`` :func:`step_fn`, ``fl`` the
    group's flags (:func:`drive_single` passes the literal of ``a.flags``).

    Stops early with NEED_COMMAND (a Python law's turn, step not taken) or a termination code;
    MUJOCO_ERROR when MuJoCo raised an error in step i (its message in ``errbuf``, uint8
    (:data:`~quad_ctrl.sim.mjtrap.ERRBUF_LEN`,); the MjData must be reset before reuse).
    ``tbuf`` (1,) holds ``MjData.time``, refreshed after every step for the health check.
    """
    i = i_start
    while i < i_stop:
        code = advance(law, fl, 0, i, resume, tbuf[0], a)
        resume = False
        if code != OK:
            return code, i
        if step(m_ptr, d_ptr, errbuf.ctypes.data, tbuf.ctypes.data) != 0:
            return _fail(a.status, 0, MUJOCO_ERROR, i, 0), i
        i += 1
    return OK, i


# --------------------------------------------------------------------------------------------
# B > 1: a shard's vehicles one after another, then mjb_step of its mjBatch


@kernel(nogil=True)
def _drive_batch(
    law: Any,
    mjb_step: Any,
    fl: int,
    b_ptr: int,
    i_start: int,
    i_stop: int,
    resume: bool,
    tbuf: np.ndarray,
    bstat: np.ndarray,
    a: LoopArrays,
) -> tuple[int, int, int]:
    """Steps i_start .. i_stop - 1 of a shard's vehicles; returns (code, step, failed).

    Each step runs :func:`advance` for every live vehicle (``law``: :func:`law_pointer`),
    then ``mjb_step`` (:func:`mjb_step_fn`) of the shard's mjBatch (``b_ptr``). Returns early
    with NEED_COMMAND (a Python law's turn; call again with ``resume`` to finish that step),
    COMPLETED when no vehicle is left, or, after step i (taken by every simulation but the
    failed ones), with ``failed`` > 0 live vehicles in which MuJoCo raised an error (``bstat``
    (nsim,), the batch's ``mjb_status``, nonzero); the caller marks them and goes on from step
    i + 1. A failure of a vehicle already ended does not stop the window. ``tbuf`` (nsim, 1)
    is the time component of the batch's state rows. Releases the GIL: shards run side by side.
    """
    status = a.status
    i = i_start
    while i < i_stop:
        alive = 0
        need = False
        for k in range(status.shape[0]):
            if status[k, ST_CODE] != OK:
                continue
            code = advance(law, fl, k, i, resume, tbuf[k, 0], a)
            if code == NEED_COMMAND:
                need = True
                alive += 1
            elif code == OK:
                alive += 1
        if need and not resume:
            return NEED_COMMAND, i, 0
        resume = False
        if alive == 0:
            return COMPLETED, i, 0
        failed = mjb_step(b_ptr, 0, _ZERO, _ONE, _ZERO)
        if failed != 0:
            live = 0
            for k in range(status.shape[0]):
                if bstat[k] != 0 and status[k, ST_CODE] == OK:
                    live += 1
            if live != 0:
                return OK, i, live
        i += 1
    return OK, i, 0


@kernel(nogil=True)
def bare_batch(mjb_step: Any, b_ptr: int, n: int) -> None:
    """``n`` bare ``mjb_step`` calls (the benchmark's baseline of :func:`drive_batch`)."""
    for _ in range(n):
        mjb_step(b_ptr, 0, _ZERO, _ONE, _ZERO)


# --------------------------------------------------------------------------------------------
# The environments' entries: the same drivers, the pointers passed as plain addresses


#: a package law's first-class function from its address (``CFunction.address``)
law_at = function_at(LAW_SIG)
_step_at = function_at(_STEP_SIG)
_mjb_step_at = function_at(_MJB_STEP_SIG)


# --------------------------------------------------------------------------------------------
# The variants: the drivers of one flag set, a literal in every kernel they call


class Drivers(NamedTuple):
    """The drivers of one flag set (:func:`variant`), each a cached numba dispatcher."""

    single: Any
    batch: Any
    single_at: Any
    batch_at: Any
    begin_at: Any


@functools.cache
def variant(bits: int) -> Drivers:
    """The drivers of the flag set ``bits`` (:attr:`quad_ctrl.sim.flags.LoopFlags.bits`).

    ``FL`` is a closure constant: numba types it as an integer literal, and every kernel the
    drivers call is compiled for it (cached on disk under its value): no test of the set left.
    """
    FL = int(bits)  # a compile-time constant of the kernels below

    @kernel
    def single(law, step, m_ptr, d_ptr, i_start, i_stop, resume, tbuf, errbuf, a):
        return _drive_single(law, step, FL, m_ptr, d_ptr, i_start, i_stop, resume, tbuf,
                             errbuf, a)  # fmt: skip

    @kernel(nogil=True)
    def batch(law, mjb_step, b_ptr, i_start, i_stop, resume, tbuf, bstat, a):
        return _drive_batch(law, mjb_step, FL, b_ptr, i_start, i_stop, resume, tbuf, bstat, a)

    @kernel
    def single_at(law, step, m_ptr, d_ptr, i_start, i_stop, resume, tbuf, errbuf, a):
        return _drive_single(law_at(law), _step_at(step), FL, m_ptr, d_ptr, i_start, i_stop,
                             resume, tbuf, errbuf, a)  # fmt: skip

    @kernel(nogil=True)
    def batch_at(law, mjb_step, b_ptr, i_start, i_stop, resume, tbuf, bstat, a):
        return _drive_batch(law_at(law), _mjb_step_at(mjb_step), FL, b_ptr, i_start, i_stop,
                            resume, tbuf, bstat, a)  # fmt: skip

    @kernel(nogil=True)
    def begin(law, rows, i, tbuf, a):
        f = law_at(law)
        for j in range(rows.shape[0]):
            advance(f, FL, rows[j], i, False, tbuf[rows[j], 0], a)

    return Drivers(single, batch, single_at, batch_at, begin)


def drive_single(*args: Any) -> tuple[int, int]:
    """:func:`_drive_single` by the :func:`variant` of ``a.flags``, ``fl`` left out.

    Arguments: law, step, m_ptr, d_ptr, i_start, i_stop, resume, tbuf, errbuf, a.
    """
    return variant(args[-1].flags).single(*args)


def drive_batch(*args: Any) -> tuple[int, int, int]:
    """:func:`_drive_batch` by the :func:`variant` of ``a.flags``, ``fl`` left out.

    Arguments: law, mjb_step, b_ptr, i_start, i_stop, resume, tbuf, bstat, a.
    """
    return variant(args[-1].flags).batch(*args)


def drive_single_at(*args: Any) -> tuple[int, int]:
    """:func:`drive_single` with the law and step as addresses (a package law's)."""
    return variant(args[-1].flags).single_at(*args)


def drive_batch_at(*args: Any) -> tuple[int, int, int]:
    """:func:`drive_batch` with the law and ``mjb_step`` given as addresses (a package law)."""
    return variant(args[-1].flags).batch_at(*args)


def begin_at(law: int, rows: np.ndarray, i: int, tbuf: np.ndarray, a: LoopArrays) -> None:
    """Step i's work, up to the command, of vehicles ``rows`` (``law``: an address)."""
    variant(a.flags).begin_at(law, rows, i, tbuf, a)
