"""MuJoCo without its timer callback, and one BLAS thread, while the loop steps.

Importing ``mujoco`` installs a C ``mjcb_time`` callback (``mujoco.get_mjcb_time()`` returns None
and ``set_mjcb_time(None)`` does not clear it), so every ``mj_step`` and ``mjb_step`` calls
``clock_gettime`` for ``mjData.timer``, which quad_ctrl never reports. :func:`untimed` sets the
library's ``mjcb_time`` pointer to NULL for the duration of a loop and restores it afterwards;
the timer only feeds ``mjData.timer``, so the trajectory is bit-identical (tested). It also
limits the BLAS and OpenMP thread pools to one thread meanwhile (threadpoolctl), so that no idle
pool spins on the cores the shards step on. Nested and concurrent uses (threads) share one
count: the pointer is restored when the last one ends (and the BLAS limit when the last use
that asked for it ends).

The environments step one control period per call (:mod:`quad_ctrl.sim.session`,
:mod:`quad_ctrl.sim.agents`) and take the timer off around each call with ``blas=False``
(a few microseconds): setting the limit costs tens of microseconds, and between their calls
the caller's own code (a policy) runs with the caller's threads.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import threading
from collections.abc import Iterator
from typing import Any

from quad_ctrl.sim.mjbinding import library

__all__ = ["timer_callback", "untimed"]

_LOCK = threading.Lock()
_DEPTH = 0
_SAVED: int | None = None
_BLAS_DEPTH = 0
_LIMITS: Any = None


@functools.cache
def _pointer() -> ctypes.c_void_p:
    """The library's ``mjcb_time`` variable (a view of it: reads and writes go to the library)."""
    return ctypes.c_void_p.in_dll(library(), "mjcb_time")


def timer_callback() -> int | None:
    """The address MuJoCo's ``mjcb_time`` holds now (None: no timer)."""
    return _pointer().value


_POOLS: tuple[int, Any] | None = None


def _pools() -> Any:
    """The controller (threadpoolctl) of the process's thread pools, found once per module set.

    Finding them scans every loaded library (1-2 ms, about 5 % of a 5 s paper run); a pool's
    library comes with the extension module that loads it, so the scan is repeated only when
    ``sys.modules`` has grown or shrunk since.
    """
    global _POOLS
    import sys

    n = len(sys.modules)
    if _POOLS is None or _POOLS[0] != n:
        from threadpoolctl import ThreadpoolController

        _POOLS = (n, ThreadpoolController())
    return _POOLS[1]


@contextlib.contextmanager
def untimed(*, blas: bool = True) -> Iterator[None]:
    """``mjcb_time`` = NULL inside the block, and single-threaded BLAS if ``blas`` (restored)."""
    global _DEPTH, _SAVED, _BLAS_DEPTH, _LIMITS
    with _LOCK:
        if _DEPTH == 0:
            ptr = _pointer()
            _SAVED = ptr.value
            ptr.value = None
        _DEPTH += 1
        if blas:
            if _BLAS_DEPTH == 0:
                _LIMITS = _pools().limit(limits=1)
            _BLAS_DEPTH += 1
    try:
        yield
    finally:
        with _LOCK:
            _DEPTH -= 1
            if _DEPTH == 0:
                _pointer().value = _SAVED
            if blas:
                _BLAS_DEPTH -= 1
                if _BLAS_DEPTH == 0:
                    if _LIMITS is not None:
                        _LIMITS.restore_original_limits()
                    _LIMITS = None
