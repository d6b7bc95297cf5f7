"""One ``mj_step`` from compiled code with MuJoCo's engine errors trapped, never ``exit(1)``.

MuJoCo's default handler of ``mju_error`` prints and calls ``exit(1)``; a handler
must not return (the engine would continue past the error). The Python binding traps
errors around its own calls only (a thread-local handler, then ``mujoco.FatalError``), not
around a ctypes call from compiled code; the batch API traps
each simulation's error with ``setjmp``/``longjmp`` inside ``libmujoco`` and reports it per
simulation (``mjb_status``/``mjb_error``). For the single run's ``mj_step`` from numba,
:func:`trapped_step` does what the batch does, in a 40-line LLVM IR function compiled once per
process with llvmlite (numba's own compiler): it installs a thread-local log handler, calls
``setjmp``, then ``mj_step`` and ``mj_getState(mjSTATE_TIME)``. On an error the handler copies
MuJoCo's message into the caller's buffer and ``longjmp``s back to that frame: the jump crosses
only MuJoCo's C frames, never numba's or Python's, and the mjData (its stack frames left open)
is reset by the caller before any further use. Warnings pass to the previous handler.

The trap adds two thread-key and two handler calls and a ``setjmp`` per physics step, and
replaces the driver's two ctypes calls (``mj_step``, ``mj_getState``) by one. Measured on the
paper scenario's plant (20000 steps, 7 alternating repeats, this 2-core VM under load): 47.3 us
per step trapped against 48.6 us for the two plain calls (medians; the difference is noise), and
the states bit-identical. Compiling the IR takes about 40 ms once per process.
"""

from __future__ import annotations

import ctypes
import sys
from typing import Any

import mujoco
import numpy as np

from quad_ctrl.errors import MuJoCoBindingError
from quad_ctrl.sim.mjbinding import LogMessage, library, library_path

__all__ = ["ERRBUF_LEN", "message", "trapped_step"]

#: bytes of a message buffer of :func:`trapped_step` (MuJoCo's subject is 1024, plus the function)
ERRBUF_LEN = 1280
_MJLOG_ERROR = 3  # mjtLogLevel.mjLOG_ERROR
_JMPBUF_LEN = 1024  # >= sizeof(jmp_buf) on every 64-bit libc (glibc x86_64: 200, aarch64: 312)


def message(buf: np.ndarray) -> str:
    """The NUL-terminated message :func:`trapped_step` wrote into ``buf`` (uint8)."""
    return bytes(buf).split(b"\0", 1)[0].decode(errors="replace")


_IR = r"""
@fmt_func = private unnamed_addr constant [7 x i8] c"%s: %s\00"
@fmt_subj = private unnamed_addr constant [3 x i8] c"%s\00"
declare i32 @_setjmp(ptr) returns_twice
declare void @longjmp(ptr, i32) noreturn
declare i32 @snprintf(ptr, i64, ptr, ...)
declare ptr @pthread_getspecific(KEYT)
declare i32 @pthread_setspecific(KEYT, ptr)
declare ptr @_mjPRIVATE_setTlsLogHandler(ptr)
declare ptr @_mjPRIVATE_getGlobalLogHandler()
declare void @mj_step(ptr, ptr)
declare void @mj_getState(ptr, ptr, ptr, i32)

; ctx (this thread's, on qc_step's stack): jmp_buf [JMP], message buffer, previous handler
define void @qc_handler(ptr %msg) {
entry:
  %c = call ptr @pthread_getspecific(KEYT KEY)
  %lvl = load i32, ptr %msg
  %is_err = icmp eq i32 %lvl, LVL
  %has = icmp ne ptr %c, null
  %trap = and i1 %is_err, %has
  br i1 %trap, label %jump, label %pass
jump:
  %dstp = getelementptr i8, ptr %c, i64 JMP
  %dst = load ptr, ptr %dstp
  %subj = getelementptr i8, ptr %msg, i64 SUBJ
  %fp = getelementptr i8, ptr %msg, i64 FUNC
  %func = load ptr, ptr %fp
  %hasf = icmp ne ptr %func, null
  br i1 %hasf, label %withf, label %nof
withf:
  call i32 (ptr, i64, ptr, ...) @snprintf(ptr %dst, i64 ERRLEN, ptr @fmt_func, ptr %func, ptr %subj)
  br label %go
nof:
  call i32 (ptr, i64, ptr, ...) @snprintf(ptr %dst, i64 ERRLEN, ptr @fmt_subj, ptr %subj)
  br label %go
go:
  call void @longjmp(ptr %c, i32 1)
  unreachable
pass:
  br i1 %has, label %prev, label %global
prev:
  %pp = getelementptr i8, ptr %c, i64 JMP8
  %p = load ptr, ptr %pp
  %hasp = icmp ne ptr %p, null
  br i1 %hasp, label %callp, label %global
callp:
  call void %p(ptr %msg)
  ret void
global:
  %g = call ptr @_mjPRIVATE_getGlobalLogHandler()
  call void %g(ptr %msg)
  ret void
}

; mj_step(m, d), then mj_getState(m, d, time_out, mjSTATE_TIME); 0, or 1 on an engine error
define i32 @qc_step(i64 %m, i64 %d, i64 %err, i64 %time_out) {
entry:
  %ctx = alloca [CTX x i8], align 16
  %outer = call ptr @pthread_getspecific(KEYT KEY)
  %prev = call ptr @_mjPRIVATE_setTlsLogHandler(ptr @qc_handler)
  %dstp = getelementptr i8, ptr %ctx, i64 JMP
  %errp = inttoptr i64 %err to ptr
  store volatile ptr %errp, ptr %dstp
  %pp = getelementptr i8, ptr %ctx, i64 JMP8
  store volatile ptr %prev, ptr %pp
  %op = getelementptr i8, ptr %ctx, i64 JMP16
  store volatile ptr %outer, ptr %op
  call i32 @pthread_setspecific(KEYT KEY, ptr %ctx)
  %r = call i32 @_setjmp(ptr %ctx) returns_twice
  %ok = icmp eq i32 %r, 0
  br i1 %ok, label %run, label %done
run:
  %mp = inttoptr i64 %m to ptr
  %dp = inttoptr i64 %d to ptr
  %tp = inttoptr i64 %time_out to ptr
  call void @mj_step(ptr %mp, ptr %dp)
  call void @mj_getState(ptr %mp, ptr %dp, ptr %tp, i32 STIME)
  br label %done
done:
  %res = phi i32 [0, %run], [1, %entry]
  %p2 = load volatile ptr, ptr %pp
  call ptr @_mjPRIVATE_setTlsLogHandler(ptr %p2)
  %o2 = load volatile ptr, ptr %op
  call i32 @pthread_setspecific(KEYT KEY, ptr %o2)
  ret i32 %res
}
"""

_ENGINE: Any = None
_STEP: Any = None


def _compile_trap() -> Any:
    """The JIT-compiled ``qc_step`` as a ctypes function (numba calls it directly)."""
    import llvmlite.binding as llvm

    library()  # checked, and its symbols resolvable by the JIT (it is loaded globally below)
    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    llvm.load_library_permanently(str(library_path(mujoco.__version__)))
    libc = ctypes.CDLL(None)
    key_t = ctypes.c_uint if sys.platform.startswith("linux") else ctypes.c_ulong
    key = key_t(0)
    if libc.pthread_key_create(ctypes.byref(key), None) != 0:
        raise MuJoCoBindingError("pthread_key_create failed: no thread key for the error trap")
    sub = {
        "KEYT": "i32" if key_t is ctypes.c_uint else "i64",
        "KEY": str(key.value),
        "LVL": str(_MJLOG_ERROR),
        "SUBJ": str(LogMessage.subject.offset),
        "FUNC": str(LogMessage.func.offset),
        "ERRLEN": str(ERRBUF_LEN),
        "JMP16": str(_JMPBUF_LEN + 16),
        "JMP8": str(_JMPBUF_LEN + 8),
        "JMP": str(_JMPBUF_LEN),
        "CTX": str(_JMPBUF_LEN + 24),
        "STIME": str(int(mujoco.mjtState.mjSTATE_TIME)),
    }
    ir = _IR
    for k, v in sub.items():  # longest names first (JMP16 before JMP)
        ir = ir.replace(k, v)
    mod = llvm.parse_assembly(ir)
    mod.verify()
    tm = llvm.Target.from_default_triple().create_target_machine(opt=2)
    global _ENGINE
    _ENGINE = llvm.create_mcjit_compiler(mod, tm)  # kept for the process: the code lives in it
    _ENGINE.finalize_object()
    addr = _ENGINE.get_function_address("qc_step")
    proto = ctypes.CFUNCTYPE(
        ctypes.c_int, ctypes.c_uint64, ctypes.c_uint64, ctypes.c_uint64, ctypes.c_uint64
    )
    return proto(addr)


def trapped_step() -> Any:
    """``qc_step(m, d, errbuf, time_out) -> int``: one ``mj_step`` with engine errors trapped.

    Returns 0, or 1 after an engine error, with MuJoCo's message (``"func: subject"``) in
    ``errbuf`` (:data:`ERRBUF_LEN` bytes); the mjData's stack frames are then left open, so
    reset it (``mj_resetData``) before using it again. ``time_out`` receives ``d.time``.
    """
    global _STEP
    if _STEP is None:
        _STEP = _compile_trap()
    return _STEP
