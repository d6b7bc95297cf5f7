"""Compiled text of a CSV's numbers: Python's ``"%.12g" % x`` (and ``"%.17g"``), byte for byte.

The CSV's numbers are, by contract, what ``"%.12g" % x`` prints: CPython's correctly rounded
``PyOS_double_to_string`` (David Gay's dtoa). Called from Python that is about 0.4 us a number,
0.2 s for the paper run's two CSVs (370,000 distinct numbers), the largest single cost of a
warm ``quad-ctrl run paper`` after the imports.

:func:`write_rows` makes the same bytes in compiled code. The 12 significant digits of ``|x|``
come from ``|x| * 10^k`` in double-double arithmetic: ``10^k`` held as the sum of two doubles
(:func:`power_table`, exact to about 2^-107), the product's rounding error recovered exactly with
a fused multiply-add. The scaled value's error is below 1e-19 against a rounding decided only
when its fraction is farther than 1e-9 from one half, so the fast digits are the correctly
rounded ones. Every other number goes to CPython's own routine through its C address: a fraction
that close to one half (a tie, about 2 numbers in 10^9), zero, not finite, ``|x|`` outside
1e-260 .. 1e260, or a precision other than 12. ``tests/test_csvformat.py`` compares millions of
numbers, ties and edge values with Python's ``%``.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Iterator
from fractions import Fraction
from functools import cache
from typing import Any

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from quad_ctrl.controllers.jit import function_at, kernel, stack_empty

__all__ = ["CONSTANT", "EMPTY", "FORMAT", "SAME_AS", "format_rows", "power_table"]

#: a column's kind for :func:`write_rows`: formatted at its precision, the same text as an
#: earlier column of the row (``src``), one constant text (``pool``) or nothing at all
FORMAT, SAME_AS, CONSTANT, EMPTY = 0, 1, 2, 3
#: 10^k for k in K_MIN .. K_MAX (both parts normal doubles)
K_MIN, K_MAX = -270, 295
#: the fast path's range of |x| (12 - 1 - e within the table for e = floor(log10 |x|))
_X_MIN, _X_MAX = 1e-260, 1e260
#: a fraction this close to one half goes to CPython's routine
_TIE = 1e-9
#: the longest text of one number: "-1.2345678901234567e-308", and a separator
CELL_MAX = 25
#: at most this many bytes of text buffer per chunk (a table of many extra signals: fewer rows)
_CHUNK_BYTES = 16 << 20

#: char *PyOS_double_to_string(double, char, int, int, int *), pointers as 64-bit integers
_DTOA_SIG = types.int64(types.float64, types.int32, types.int32, types.int32, types.int64)
_dtoa_at = function_at(_DTOA_SIG)
_free_at = function_at(types.void(types.int64))


@cache
def power_table() -> tuple[np.ndarray, np.ndarray]:
    """(hi, lo): 10^k = hi + lo to about 2^-107, for k = K_MIN .. K_MAX (exact rationals)."""
    hi = np.empty(K_MAX - K_MIN + 1)
    lo = np.empty(K_MAX - K_MIN + 1)
    for i, k in enumerate(range(K_MIN, K_MAX + 1)):
        exact = Fraction(10) ** k
        hi[i] = float(exact)  # correctly rounded (int / int)
        lo[i] = float(exact - Fraction(hi[i]))
    return hi, lo


@cache
def _cpython() -> tuple[int, int]:
    """Addresses of ``PyOS_double_to_string`` and ``PyMem_Free`` in this interpreter."""
    api = ctypes.pythonapi
    return (
        ctypes.cast(api.PyOS_double_to_string, ctypes.c_void_p).value or 0,
        ctypes.cast(api.PyMem_Free, ctypes.c_void_p).value or 0,
    )


@intrinsic
def _byte_at(typingctx: Any, address: Any, offset: Any) -> Any:
    """The byte at ``address + offset`` (C memory given as an integer address)."""
    if not (isinstance(address, types.Integer) and isinstance(offset, types.Integer)):
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        base = builder.inttoptr(args[0], ir.IntType(8).as_pointer())
        return builder.load(builder.gep(base, [args[1]]))

    return types.uint8(address, offset), codegen


@intrinsic
def _fma(typingctx: Any, a: Any, b: Any, c: Any) -> Any:
    """The fused multiply-add a * b + c, rounded once (LLVM's ``llvm.fma.f64``)."""
    if not all(isinstance(t, types.Float) for t in (a, b, c)):
        return None
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


@kernel
def _digits12(ax: float, e: int, phi: np.ndarray, plo: np.ndarray) -> int:
    """round(|x| 10^(11 - e)) to the nearest integer, or -1 when the rounding is not certain."""
    k = 11 - e - K_MIN
    ph, pl = phi[k], plo[k]
    hi = ax * ph
    lo = _fma(ax, ph, -hi) + ax * pl  # hi + lo = ax (ph + pl), error < 1e-19 here
    f = math.floor(hi)
    frac = (hi - f) + lo  # hi - f exact (hi < 2^41)
    if abs(frac - 0.5) < _TIE:
        return -1
    return int(f) + (1 if frac > 0.5 else 0)


_LOG10_2 = math.log10(2.0)
_MAGIC10 = np.uint64(3435973837)  # n // 10 == (n * _MAGIC10) >> 35 for n < 2^32
_SHIFT10 = np.uint64(35)


@kernel
def _twelve_digits(m: int, dg: np.ndarray) -> None:
    """The 12 decimal digits of 10^11 <= m < 10^12 into ``dg`` (most significant first).

    Division by 10 as a multiply and shift: the integer divisions were most of a number's cost.
    """
    hi = int(m * 1e-6)  # m and the result are exact doubles; corrected below
    lo = m - hi * 1_000_000
    if lo < 0:
        hi -= 1
        lo += 1_000_000
    elif lo >= 1_000_000:
        hi += 1
        lo -= 1_000_000
    a, b = np.uint64(hi), np.uint64(lo)
    ten = np.uint64(10)
    for k in range(6):
        q = (a * _MAGIC10) >> _SHIFT10
        dg[5 - k] = a - q * ten
        a = q
        q = (b * _MAGIC10) >> _SHIFT10
        dg[11 - k] = b - q * ten
        b = q


@kernel
def _put_g12(x: float, out: np.ndarray, pos: int, phi: np.ndarray, plo: np.ndarray) -> int:
    """Write ``"%.12g" % x`` at ``out[pos]``; the new end, or -1 (left to CPython's routine)."""
    ax = abs(x)
    if not (_X_MIN <= ax < _X_MAX):
        return -1
    # floor(log10 ax) from the binary exponent (ax = f 2^b, 0.5 <= f < 1), then one compare
    # against 10^(e + 1); off by one only within an ulp of a power of ten, mended below
    e = math.floor((math.frexp(ax)[1] - 1) * _LOG10_2)
    if ax >= phi[e + 1 - K_MIN]:
        e += 1
    m = _digits12(ax, e, phi, plo)
    if m < 0:
        return -1
    if m < 100_000_000_000:  # log10 one too high
        e -= 1
        m = _digits12(ax, e, phi, plo)
    elif m > 1_000_000_000_000:  # one too low
        e += 1
        m = _digits12(ax, e, phi, plo)
    if m == 1_000_000_000_000:  # rounded up to the next power of ten
        m = 100_000_000_000
        e += 1
    if m < 100_000_000_000 or m >= 1_000_000_000_000:
        return -1
    dg = stack_empty(12)
    _twelve_digits(m, dg)
    nd = 12
    while dg[nd - 1] == 0:  # trailing zeros dropped (m >= 10^11: dg[0] > 0)
        nd -= 1
    if x < 0:
        out[pos] = 45  # -
        pos += 1
    if e < -4 or e >= 12:  # d.ddde+XX
        out[pos] = 48 + int(dg[0])
        pos += 1
        if nd > 1:
            out[pos] = 46
            pos += 1
            for i in range(1, nd):
                out[pos] = 48 + int(dg[i])
                pos += 1
        out[pos] = 101
        out[pos + 1] = 45 if e < 0 else 43
        pos += 2
        ee = abs(e)
        if ee >= 100:
            out[pos] = 48 + ee // 100
            pos += 1
        out[pos] = 48 + (ee // 10) % 10
        out[pos + 1] = 48 + ee % 10
        pos += 2
    elif e >= 0:  # ddd.ddd
        for i in range(e + 1):
            out[pos] = 48 + (int(dg[i]) if i < nd else 0)
            pos += 1
        if nd > e + 1:
            out[pos] = 46
            pos += 1
            for i in range(e + 1, nd):
                out[pos] = 48 + int(dg[i])
                pos += 1
    else:  # 0.000ddd
        out[pos] = 48
        out[pos + 1] = 46
        pos += 2
        for _ in range(-e - 1):
            out[pos] = 48
            pos += 1
        for i in range(nd):
            out[pos] = 48 + int(dg[i])
            pos += 1
    return pos


@kernel
def write_rows(
    mat: np.ndarray,
    r0: int,
    r1: int,
    kind: np.ndarray,
    src: np.ndarray,
    prec: np.ndarray,
    pool: np.ndarray,
    pool_at: np.ndarray,
    phi: np.ndarray,
    plo: np.ndarray,
    dtoa_address: int,
    free_address: int,
    out: np.ndarray,
    cell: np.ndarray,
) -> int:
    """Rows r0 .. r1 of ``mat`` as CSV lines into ``out`` (uint8): bytes written (-1: no memory).

    Column j is ``kind[j]``: FORMAT (``"%.<prec[j]>g"``), SAME_AS (the text of column ``src[j]``
    of the row, an earlier column), CONSTANT (``pool[pool_at[j, 0] : pool_at[j, 1]]``) or EMPTY.
    ``cell`` (columns x 2, int64) is scratch. ``out`` holds ``(r1 - r0) * (CELL_MAX * columns +
    1)`` bytes at least.
    """
    dtoa = _dtoa_at(dtoa_address)
    free = _free_at(free_address)
    pos = 0
    for i in range(r0, r1):
        for j in range(mat.shape[1]):
            if j > 0:
                out[pos] = 44  # ,
                pos += 1
            start = pos
            kd = kind[j]
            if kd == SAME_AS:
                s = src[j]
                for b in range(cell[s, 0], cell[s, 1]):
                    out[pos] = out[b]
                    pos += 1
            elif kd == CONSTANT:
                for b in range(pool_at[j, 0], pool_at[j, 1]):
                    out[pos] = pool[b]
                    pos += 1
            elif kd == FORMAT:
                x = mat[i, j]
                end = _put_g12(x, out, pos, phi, plo) if prec[j] == 12 else -1
                if end >= 0:
                    pos = end
                else:  # CPython's routine: "%.<prec>g" % x exactly
                    p = dtoa(x, np.int32(103), np.int32(prec[j]), np.int32(0), 0)
                    if p == 0:
                        return -1
                    b = 0
                    while _byte_at(p, b) != 0:  # a NUL-terminated string
                        out[pos] = _byte_at(p, b)
                        pos += 1
                        b += 1
                    free(p)
            cell[j, 0] = start
            cell[j, 1] = pos
        out[pos] = 10  # \n
        pos += 1
    return pos


def format_rows(
    mat: np.ndarray,
    kind: np.ndarray,
    src: np.ndarray,
    prec: np.ndarray,
    constants: dict[int, str],
    rows_per_chunk: int = 4096,
) -> Iterator[bytes]:
    """The CSV lines of ``mat`` (C-contiguous float64, rows x columns), in chunks of bytes.

    ``constants`` maps a CONSTANT column to its text. Memory: one chunk's buffer, about
    ``rows_per_chunk * 25 * columns`` bytes and at most 16 MiB (fewer rows per chunk for a wide
    table), whatever the number of rows.
    """
    n, m = mat.shape
    texts = [constants.get(j, "").encode() for j in range(m)]
    pool = np.frombuffer(b"".join(texts) or b"\0", dtype=np.uint8)
    ends = np.cumsum([len(t) for t in texts], dtype=np.int64)
    pool_at = np.stack([ends - [len(t) for t in texts], ends], axis=1).astype(np.int64)
    phi, plo = power_table()
    dtoa, free = _cpython()
    rows = max(1, min(rows_per_chunk, n, _CHUNK_BYTES // (CELL_MAX * m + 1)))
    out = np.empty(rows * (CELL_MAX * m + 1), dtype=np.uint8)
    cell = np.zeros((m, 2), dtype=np.int64)
    for r0 in range(0, n, rows):
        r1 = min(n, r0 + rows)
        size = write_rows(mat, r0, r1, kind, src, prec, pool, pool_at, phi, plo, dtoa, free,
                          out, cell)  # fmt: skip
        if size < 0:
            raise MemoryError("no memory to format a number of the CSV")
        yield out[:size].tobytes()
