"""MuJoCo without its timer callback, and one BLAS thread, while the loop steps.

Importing ``mujoco`` installs a C ``mjcb_time`` callback (``mujoco.get_mjcb_time()`` returns None
and ``set_mjcb_time(None)`` does not clear it), so every ``mj_step`` and ``mjb_step`` calls
``clock_gettime`` for ``mjData.timer``, which quad_ctrl never reports. :func:`untimed` sets the
library's ``mjcb_time`` pointer to NULL for the duration of a loop and restores it afterwards;
the timer only feeds ``mjData.timer``, so the trajectory is bit-identical (tested). It also
limits the BLAS and OpenMP thread pools to one thread meanwhile (threadpoolctl), so that no idle
pool spins on the cores the shards step on. Nested and concurrent uses (threads) share one
count: the pointer is restored when the last one ends.
"""

from __future__ import annotations

import contextlib
import ctypes
import threading
from collections.abc import Iterator
from typing import Any

from quad_ctrl.sim.mjbinding import library

__all__ = ["timer_callback", "untimed"]

_LOCK = threading.Lock()
_DEPTH = 0
_SAVED: int | None = None
_LIMITS: Any = None


def _pointer() -> ctypes.c_void_p:
    return ctypes.c_void_p.in_dll(library(), "mjcb_time")


def timer_callback() -> int | None:
    """The address MuJoCo's ``mjcb_time`` holds now (None: no timer)."""
    return _pointer().value


@contextlib.contextmanager
def untimed() -> Iterator[None]:
    """``mjcb_time`` = NULL and single-threaded BLAS inside the block (restored after)."""
    global _DEPTH, _SAVED, _LIMITS
    with _LOCK:
        if _DEPTH == 0:
            ptr = _pointer()
            _SAVED = ptr.value
            ptr.value = None
            from threadpoolctl import threadpool_limits

            _LIMITS = threadpool_limits(limits=1)
        _DEPTH += 1
    try:
        yield
    finally:
        with _LOCK:
            _DEPTH -= 1
            if _DEPTH == 0:
                _pointer().value = _SAVED
                if _LIMITS is not None:
                    _LIMITS.restore_original_limits()
                _LIMITS = None
