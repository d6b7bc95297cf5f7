"""A numba compilation is announced on stderr (once per outermost compile), unless quiet."""

from __future__ import annotations

import numba

from quad_ctrl import compile_notice, progress


def test_a_compilation_prints_one_line_naming_it_and_quiet_silences_it(capsys) -> None:
    compile_notice.install()
    compile_notice.install()  # idempotent: one listener

    @numba.njit
    def inner(x):
        return x + 1.0

    @numba.njit
    def outer(x):
        return inner(x) * 2.0

    assert outer(1.0) == 4.0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "compiling" in ln]
    assert len(lines) == 1  # inner compiles inside outer's compilation: one line
    assert "outer" in lines[0] and lines[0].startswith("quad-ctrl: compiling ")
    assert outer(2.0) == 6.0  # compiled already: nothing
    assert "compiling" not in capsys.readouterr().err

    @numba.njit
    def other(x):
        return x - 1.0

    progress.set_quiet(True)
    try:
        assert other(1.0) == 0.0
    finally:
        progress.set_quiet(False)
    assert "compiling" not in capsys.readouterr().err
