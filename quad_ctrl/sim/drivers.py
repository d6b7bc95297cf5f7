"""The one closed loop: :func:`advance` steps one vehicle through one physics step's control work.

Two drivers call it and nothing else steps a closed loop:

* :func:`drive_single` (B = 1) runs a window of physics steps entirely in compiled code, calling
  MuJoCo's C ``mj_step`` on a plain ``MjData`` directly (through ctypes, no Python per step);
* :func:`drive_batch` does one physics step's work for every live vehicle of a
  ``mujoco.batch.Batch``; Python then calls ``Batch.step()``.

A compiled law (:mod:`quad_ctrl.controllers.kernel_api`) is called inside :func:`advance`. A
Python law (``external``) makes the driver return :data:`~quad_ctrl.sim.layout.NEED_COMMAND`
at a control step; Python fills ``out`` with one ``compute`` for the whole batch and calls the
driver again with ``resume`` set, which finishes that step after the law.

These functions take the law as an argument, so numba compiles them once per law and process
(they are small: the work is in the cached :mod:`quad_ctrl.sim.kernel`).
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

import mujoco
import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from quad_ctrl.controllers.jit import kernel
from quad_ctrl.sim.cbatch import mjb_apply as _mjb_apply
from quad_ctrl.sim.cbatch import mjb_step as _mjb_step
from quad_ctrl.sim.kernel import post_step, pre_step
from quad_ctrl.sim.layout import COMPLETED, NEED_COMMAND, OK, ST_CODE, VI_EXTERNAL, VI_NSUB

__all__ = ["advance", "apply_function", "bare_batch", "drive_batch", "drive_single", "no_law"]


def _load_mujoco_c() -> tuple[Any, Any]:
    """MuJoCo's ``mj_step`` and ``mj_getState`` from the library the Python bindings loaded."""
    pkg = Path(mujoco.__file__).parent
    libs = sorted(pkg.glob("libmujoco.so*")) + sorted(pkg.glob("libmujoco*.dylib"))
    libs += sorted(pkg.glob("mujoco*.dll"))
    if not libs:
        raise ImportError(f"MuJoCo's shared library was not found in {pkg}")
    lib = ctypes.CDLL(str(libs[0]))
    step = lib.mj_step
    step.argtypes = [ctypes.c_uint64, ctypes.c_uint64]
    step.restype = None
    get_state = lib.mj_getState
    get_state.argtypes = [ctypes.c_uint64, ctypes.c_uint64, ctypes.c_uint64, ctypes.c_int]
    get_state.restype = None
    return step, get_state


_mj_step, _mj_get_state = _load_mujoco_c()
_STATE_TIME = int(mujoco.mjtState.mjSTATE_TIME)


@kernel(cache=False)
def no_law(obs: np.ndarray, params: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """Placeholder law of Python controllers (the driver returns before calling it)."""


@kernel(cache=False)
def advance(law: Any, k: int, i: int, resume: bool, t_now: float, a: Any) -> int:
    """Vehicle k's control work for physics step i (before ``mj_step``): the one loop body.

    ``a`` is the loop's tuple of arrays (see :class:`quad_ctrl.sim.loop.Loop`). Returns OK,
    NEED_COMMAND (a Python law must fill ``out[k]``) or a termination code.
    """
    (qpos, qvel, ctrl, qfrc, xfrc, warn, adr, vi, vf, vs, meas, sring, rring, rng, falloc,
     alloc, alloc_inv, faults, track, i0, ref, row0, obs, out, cparams, cstate, acc, log,
     status, observer) = a  # fmt: skip
    if not resume:
        code = pre_step(
            k, i, t_now, qpos, qvel, warn, adr, vi, vf, vs, meas, sring, rng, falloc, xfrc,
            ref, row0, obs, out, status,
        )  # fmt: skip
        if code != OK:
            return code
        if i % vi[k, VI_NSUB] == 0:
            if vi[k, VI_EXTERNAL] != 0:
                return NEED_COMMAND
            law(obs[k], cparams[k], cstate[k], out[k])
    return post_step(
        k, i, qpos, qvel, ctrl, qfrc, xfrc, adr, vi, vf, vs, meas, track, i0, ref, row0, out,
        obs, alloc, alloc_inv, rring, faults, acc, log, status, observer,
    )  # fmt: skip


@kernel(cache=False)
def drive_single(
    law: Any,
    m_ptr: int,
    d_ptr: int,
    i_start: int,
    i_stop: int,
    resume: bool,
    tbuf: np.ndarray,
    a: Any,
) -> tuple[int, int]:
    """Steps i_start .. i_stop - 1 of vehicle 0 with ``mj_step``; returns (code, next step).

    Stops early with NEED_COMMAND (a Python law's turn, step not taken) or a termination code.
    ``tbuf`` (1,) holds ``MjData.time``, refreshed after every step for the health check.
    """
    i = i_start
    while i < i_stop:
        code = advance(law, 0, i, resume, tbuf[0], a)
        resume = False
        if code != OK:
            return code, i
        _mj_step(m_ptr, d_ptr)
        _mj_get_state(m_ptr, d_ptr, tbuf.ctypes.data, _STATE_TIME)
        i += 1
    return OK, i


# --------------------------------------------------------------------------------------------
# B > 1: the batch's threads run advance for every vehicle (mjb_apply), then mjb_step

#: the batch descriptor (int64 words): where the apply function finds the loop's arrays
D_STATE, D_NSIM, D_NSTATE, D_TIME, D_QPOS, D_NQ, D_QVEL, D_NV, D_CTRL, D_NU = range(10)
D_QFRC, D_XFRC, D_NX, D_WARN, D_NWARN, D_I0, D_ROW0, D_OBSERVER = range(10, 18)
D_ARRAYS = 18  # then 4 words per array of ARRAYS: address and up to three sizes
#: the loop's own arrays in the descriptor, in order (all C-contiguous)
ARRAYS = (
    "adr", "vi", "vf", "vs", "meas", "sring", "rring", "rng", "falloc", "alloc", "alloc_inv",
    "faults", "track", "ref", "obs", "out", "cparams", "cstate", "acc", "log", "status", "ctl",
    "codes",
)  # fmt: skip
(A_ADR, A_VI, A_VF, A_VS, A_MEAS, A_SRING, A_RRING, A_RNG, A_FALLOC, A_ALLOC, A_ALLOC_INV,
 A_FAULTS, A_TRACK, A_REF, A_OBS, A_OUT, A_CPARAMS, A_CSTATE, A_ACC, A_LOG, A_STATUS, A_CTL,
 A_CODES) = range(len(ARRAYS))  # fmt: skip
D_LEN = D_ARRAYS + 4 * len(ARRAYS)
#: ``codes`` entry of a vehicle that had already ended (the apply function skipped it)
SKIPPED = -2


@intrinsic
def _voidptr(typingctx: Any, address: Any) -> Any:
    """The int64 ``address`` as a void pointer."""

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return types.voidptr(types.int64), codegen


@numba.njit(inline="always")
def _a1(w: np.ndarray, j: int, dtype: Any) -> np.ndarray:
    b = D_ARRAYS + 4 * j
    return numba.carray(_voidptr(w[b]), (w[b + 1],), dtype)


@numba.njit(inline="always")
def _a2(w: np.ndarray, j: int, dtype: Any) -> np.ndarray:
    b = D_ARRAYS + 4 * j
    return numba.carray(_voidptr(w[b]), (w[b + 1], w[b + 2]), dtype)


@numba.njit(inline="always")
def _a3(w: np.ndarray, j: int) -> np.ndarray:
    b = D_ARRAYS + 4 * j
    return numba.carray(_voidptr(w[b]), (w[b + 1], w[b + 2], w[b + 3]), np.float64)


_APPLY: dict[int, Any] = {}


def apply_function(law: Any) -> Any:
    """The ``mjb_apply`` function of ``law`` (a numba cfunc, compiled once per law and process).

    For simulation ``sim`` it runs :func:`advance` of vehicle ``sim`` at the step and resume
    flag in ``ctl`` and writes its code into ``codes`` (SKIPPED if the vehicle had ended); the
    arrays come from the descriptor ``arg`` points to. The vehicle's MjData is not used: the
    loop reads and writes the batch's state rows directly (no state is saved back).
    """
    key = id(law)
    if key in _APPLY:
        return _APPLY[key][1]

    def apply(m: Any, d: Any, sim: Any, arg: Any) -> None:
        w = numba.carray(arg, (D_LEN,), np.int64)
        k = np.int64(sim)
        status = _a2(w, A_STATUS, np.int64)
        codes = _a1(w, A_CODES, np.int64)
        if status[k, ST_CODE] != OK:
            codes[k] = SKIPPED
            return
        ctl = _a1(w, A_CTL, np.int64)
        st = numba.carray(_voidptr(w[D_STATE]), (w[D_NSIM], w[D_NSTATE]), np.float64)
        wn = numba.carray(_voidptr(w[D_WARN]), (w[D_NSIM], w[D_NWARN], 2), np.int32)
        a = (
            st[:, w[D_QPOS] : w[D_QPOS] + w[D_NQ]],
            st[:, w[D_QVEL] : w[D_QVEL] + w[D_NV]],
            st[:, w[D_CTRL] : w[D_CTRL] + w[D_NU]],
            st[:, w[D_QFRC] : w[D_QFRC] + w[D_NV]],
            st[:, w[D_XFRC] : w[D_XFRC] + w[D_NX]],
            wn[:, :, 1],
            _a1(w, A_ADR, np.int64),
            _a2(w, A_VI, np.int64),
            _a2(w, A_VF, np.float64),
            _a2(w, A_VS, np.float64),
            _a2(w, A_MEAS, np.float64),
            _a3(w, A_SRING),
            _a3(w, A_RRING),
            _a1(w, A_RNG, np.uint64),
            _a3(w, A_FALLOC),
            _a3(w, A_ALLOC),
            _a3(w, A_ALLOC_INV),
            _a3(w, A_FAULTS),
            _a3(w, A_TRACK),
            w[D_I0],
            _a3(w, A_REF),
            w[D_ROW0],
            _a2(w, A_OBS, np.float64),
            _a2(w, A_OUT, np.float64),
            _a2(w, A_CPARAMS, np.float64),
            _a2(w, A_CSTATE, np.float64),
            _a2(w, A_ACC, np.float64),
            _a3(w, A_LOG),
            status,
            w[D_OBSERVER] != 0,
        )
        codes[k] = advance(law, k, ctl[0], ctl[1] != 0, st[k, w[D_TIME]], a)

    cf = numba.cfunc(types.void(types.voidptr, types.voidptr, types.int32, types.voidptr))(apply)
    _APPLY[key] = (law, cf.address)  # the law is kept alive with its function
    return cf.address


@kernel(cache=False, nogil=True)
def drive_batch(
    b_ptr: int,
    func: int,
    desc: np.ndarray,
    ctl: np.ndarray,
    codes: np.ndarray,
    i_start: int,
    i_stop: int,
    resume: bool,
) -> tuple[int, int, int]:
    """Steps i_start .. i_stop - 1 of every vehicle of the batch; returns (code, step, failed).

    Each step runs the apply function ``func`` on the batch's threads, then ``mjb_step``.
    Returns early with NEED_COMMAND (a Python law's turn; call again with ``resume`` to finish
    that step), COMPLETED when no vehicle is left, or with ``failed`` > 0 simulations in which
    MuJoCo raised an error (OK otherwise).
    """
    i = i_start
    while i < i_stop:
        ctl[0] = i
        ctl[1] = 1 if resume else 0
        _mjb_apply(b_ptr, 0, 0, func, desc.ctypes.data, 0)
        alive = 0
        need = False
        for k in range(codes.shape[0]):
            c = codes[k]
            if c == NEED_COMMAND:
                need = True
                alive += 1
            elif c == OK:
                alive += 1
        if need and not resume:
            return NEED_COMMAND, i, 0
        resume = False
        if alive == 0:
            return COMPLETED, i, 0
        failed = _mjb_step(b_ptr, 0, 0, 1, 0)
        if failed != 0:
            return OK, i, failed
        i += 1
    return OK, i, 0


@kernel(cache=False, nogil=True)
def bare_batch(b_ptr: int, n: int) -> None:
    """``n`` bare ``mjb_step`` calls (the benchmark's baseline of :func:`drive_batch`)."""
    for _ in range(n):
        _mjb_step(b_ptr, 0, 0, 1, 0)
