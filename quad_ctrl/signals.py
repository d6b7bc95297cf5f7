"""SIGINT / SIGTERM as a flag that long loops poll at safe points.

The handlers never raise on the first signal: they record it, and the code polls
:func:`raise_if_requested` between units of work (chunks of physics steps, sweep chunks,
figures, before a commit). A signal that lands anywhere (a weakref callback, a ``__del__``,
C code) is therefore never swallowed: the flag stays set until a safe point sees it, and the
command ends with 130 (SIGINT) or 143 (SIGTERM) after rolling back its staged outputs.

A second signal while the first is pending raises :class:`Interrupted` at once (the user
insists); even if that raise is swallowed, the flag still holds.

This module imports only the standard library so that ``quad-ctrl`` can install the handlers
before its heavy imports (mujoco, numpy).
"""

from __future__ import annotations

import signal
import threading
from types import FrameType

__all__ = ["Interrupted", "exit_code", "install", "raise_if_requested", "requested", "restore"]

_pending: int | None = None
_count = 0
_previous: dict[int, object] = {}
_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(BaseException):
    """A SIGINT or SIGTERM seen at a safe point; ``signum`` says which.

    A BaseException, like KeyboardInterrupt, so that ``except Exception`` in plugin code or
    library code does not catch it.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def exit_code(signum: int) -> int:
    """The shell convention 128 + signal number: 130 for SIGINT, 143 for SIGTERM."""
    return 128 + int(signum)


def _handler(signum: int, frame: FrameType | None) -> None:
    global _pending, _count
    if _pending is None:
        _pending = signum
    _count += 1
    if _count > 1:
        raise Interrupted(_pending)


def install() -> bool:
    """Install the flag-setting handlers for SIGINT and SIGTERM (main thread only).

    Clears any pending signal. Returns False (and does nothing) outside the main thread.
    """
    global _pending, _count
    if threading.current_thread() is not threading.main_thread():
        return False
    _pending, _count = None, 0
    for s in _SIGNALS:
        prev = signal.signal(s, _handler)
        _previous.setdefault(s, prev)
    return True


def restore() -> None:
    """Put back the handlers that were there before :func:`install`; clears the flag."""
    global _pending, _count
    if threading.current_thread() is not threading.main_thread():
        return
    for s, prev in list(_previous.items()):
        signal.signal(s, prev)  # type: ignore[arg-type]
    _previous.clear()
    _pending, _count = None, 0


def requested() -> int | None:
    """The pending signal number (SIGINT or SIGTERM), or None."""
    return _pending


def raise_if_requested() -> None:
    """Raise :class:`Interrupted` if a signal is pending (call this at safe points)."""
    if _pending is not None:
        raise Interrupted(_pending)
