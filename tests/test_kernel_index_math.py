"""The loop's index helpers equal Python's ``%`` and ``//`` (quad_ctrl.sim.actuation)."""

from __future__ import annotations

from quad_ctrl.sim.actuation import div_n, mod_n


def test_mod_div_equal_python_floor_semantics() -> None:
    # negative dividends occur (a ring slot i - delay before the delay has passed)
    for n in (1, 2, 3, 5, 7, 1000):
        for i in range(-25, 26):
            assert mod_n(i, n) == i % n, (i, n)
            assert div_n(i, n) == i // n, (i, n)
    for i in (2**40 + 3, -(2**40) - 3):
        assert mod_n(i, 1) == 0 and div_n(i, 1) == i
        assert mod_n(i, 3) == i % 3 and div_n(i, 3) == i // 3
