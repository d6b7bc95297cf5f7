"""The loop's index helpers equal Python's ``%`` and ``//`` (quad_ctrl.sim.flags)."""

from __future__ import annotations

from quad_ctrl.sim.flags import FL_GENERAL, FL_ONE_SUB, div_n, div_sub, mod_n, mod_sub


def test_mod_div_equal_python_floor_semantics() -> None:
    # negative dividends occur (a ring slot i - delay before the delay has passed)
    for n in (1, 2, 3, 5, 7, 1000):
        for i in range(-25, 26):
            assert mod_n(i, n) == i % n, (i, n)
            assert div_n(i, n) == i // n, (i, n)
    for i in (2**40 + 3, -(2**40) - 3):
        assert mod_n(i, 1) == 0 and div_n(i, 1) == i
        assert mod_n(i, 3) == i % 3 and div_n(i, 3) == i // 3


def test_the_group_forms_equal_python_for_every_flag_set() -> None:
    """mod_sub/div_sub: the general variant and a group of nsub > 1 compute; one_sub is 0 / i."""
    for i in range(-25, 26):
        for n in (1, 2, 3, 7):
            for fl in (FL_GENERAL, FL_GENERAL | FL_ONE_SUB, 0):  # read per vehicle / nsub > 1
                assert mod_sub(fl, i, n) == i % n and div_sub(fl, i, n) == i // n, (fl, i, n)
        assert mod_sub(FL_ONE_SUB, i, 1) == 0 and div_sub(FL_ONE_SUB, i, 1) == i
