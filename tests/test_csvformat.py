"""The compiled CSV number text (quad_ctrl.outputs.csvformat) against Python's own ``%`` operator.

The contract is the bytes of ``"%.12g" % x`` (``"%.17g"`` for extra signals): every test here
compares with Python formatting the same doubles, the independent reference.
"""

from __future__ import annotations

import numpy as np
import pytest

from quad_ctrl.outputs import csvformat as F


def _python(x: np.ndarray, prec: int) -> bytes:
    return ((f"%.{prec}g\n") * len(x) % tuple(x.tolist())).encode()


def _compiled(x: np.ndarray, prec: int, rows: int = 4096) -> bytes:
    col = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 1)
    one = np.array([0], dtype=np.int64)
    return b"".join(
        F.format_rows(col, one * F.FORMAT, one - 1, one + prec, {}, rows_per_chunk=rows)
    )


def _same(x: np.ndarray, prec: int = 12) -> None:
    got, want = _compiled(x, prec), _python(x, prec)
    if got != want:
        bad = [
            (float(v), g, w)
            for v, g, w in zip(x, got.split(b"\n"), want.split(b"\n"), strict=False)
            if g != w
        ]
        raise AssertionError(f"{len(bad)} numbers differ, e.g. {bad[:3]}")


RNG = np.random.default_rng(20261222)
EDGES = np.array(
    [0.0, -0.0, np.nan, -np.nan, np.inf, -np.inf, 5e-324, -5e-324, 2.2250738585072014e-308,
     1.7976931348623157e308, 1e-260, 1e260, np.nextafter(1e-260, 0), np.nextafter(1e260, 0),
     1e-5, 1e-4, 0.0001, 9.99999999999e-5, 99999.9999999, 1e11, 1e12, 999999999999.5,
     999999999999.4, 99999999999.95, 0.5, 0.25, 1.5, 2.5, 123456789012.5, 123456789013.5,
     0.1, 0.2, 0.30000000000000004, 1 / 3, 2 / 3, np.pi, np.e, 1e22, 1e23, 2.0**53, 2.0**-1074]
)  # fmt: skip


@pytest.mark.parametrize("prec", [12, 17])
def test_edge_values_print_as_python_prints_them(prec: int) -> None:
    _same(EDGES, prec)
    _same(-EDGES, prec)


def test_random_bit_patterns_print_as_python_prints_them() -> None:
    """Every double is equally likely as bits: subnormals, huge values, nan payloads."""
    _same(RNG.integers(0, 2**64, 400_000, dtype=np.uint64).view(np.float64))


def test_values_of_every_magnitude_print_as_python_prints_them() -> None:
    _same(RNG.normal(size=400_000) * 10.0 ** RNG.uniform(-300, 300, 400_000))


def test_numbers_beside_powers_of_ten_print_as_python_prints_them() -> None:
    """The exponent estimate's off-by-one cases and the round-up to the next power of ten."""
    p = 10.0 ** np.arange(-300, 301)
    _same(np.concatenate([p, np.nextafter(p, 0), np.nextafter(p, np.inf), p * (1 - 5e-13),
                          p * (1 - 4e-13), p * (1 + 5e-13)]))  # fmt: skip


def test_halfway_digits_print_as_python_prints_them() -> None:
    """Twelve digits and a 5: exact ties (dyadic) and near ties, rounded half to even."""
    m = RNG.integers(10**12, 10**13, 200_000)
    m = m - m % 10 + 5  # a 13th digit of 5
    scale = 10.0 ** RNG.integers(-20, 20, 200_000)
    _same(np.concatenate([m / 10.0, m * scale, m / 2.0 ** RNG.integers(0, 30, 200_000)]))


def test_control_values_print_as_python_prints_them() -> None:
    """What a run writes: times on a 1 ms grid, angles, rates, unit quaternions."""
    t = np.arange(200_000) * 1e-3
    q = RNG.normal(size=(50_000, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    _same(np.concatenate([t, np.sin(t), q.ravel(), RNG.uniform(-1, 1, 100_000)]))


def test_chunks_join_to_the_same_text_and_column_kinds_keep_it() -> None:
    """Small chunks, repeated and constant columns, an empty column: the same bytes."""
    n = 1001
    a = RNG.normal(size=n)
    mat = np.ascontiguousarray(np.stack([a, a, np.full(n, 0.1), np.zeros(n), a * 3], axis=1))
    kind = np.array([F.FORMAT, F.SAME_AS, F.CONSTANT, F.EMPTY, F.FORMAT], dtype=np.int64)
    src = np.array([-1, 0, -1, -1, -1], dtype=np.int64)
    prec = np.array([12, 12, 12, 12, 17], dtype=np.int64)
    want = "".join(f"{x:.12g},{x:.12g},0.1,,{3 * x:.17g}\n" for x in a).encode()
    for rows in (1, 7, 1000, 4096):
        got = b"".join(F.format_rows(mat, kind, src, prec, {2: "0.1"}, rows_per_chunk=rows))
        assert got == want


def test_no_rows_is_no_text() -> None:
    assert _compiled(np.zeros(0), 12) == b""


def test_the_power_table_is_exact_to_about_2_to_the_minus_106() -> None:
    from fractions import Fraction

    hi, lo = F.power_table()
    for k in (F.K_MIN, -100, -1, 0, 1, 22, 23, 100, F.K_MAX):
        i = k - F.K_MIN
        err = abs(Fraction(hi[i]) + Fraction(lo[i]) - Fraction(10) ** k) / Fraction(10) ** k
        assert err < Fraction(1, 2**105), k


def test_a_wide_table_is_written_in_chunks_of_at_most_16_mib() -> None:
    """2,000 columns: 335 rows a chunk (16 MiB of buffer at 25 bytes a cell), the same text."""
    n, m = 1000, 2000
    mat = RNG.normal(size=(n, m))
    kind = np.full(m, F.FORMAT, dtype=np.int64)
    chunks = list(F.format_rows(mat, kind, kind * 0 - 1, kind * 0 + 12, {}))
    per = (16 << 20) // (F.CELL_MAX * m + 1)
    assert per == 335 and len(chunks) == -(-n // per)
    want = "".join(",".join(f"{x:.12g}" for x in row) + "\n" for row in mat.tolist())
    assert b"".join(chunks) == want.encode()
