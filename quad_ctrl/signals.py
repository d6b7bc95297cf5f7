"""SIGINT / SIGTERM: act at once in the ``quad-ctrl`` process, a polled flag in-process.

Two modes, chosen by :func:`install`:

* **At once** (the console script, ``act_at_once=True``): the handler ends the process within
  the signal's arrival, whatever Python code runs (a plugin's ``compute`` sleeping or spinning,
  an import that hangs, figure drawing, rendering, ``.rrd`` writing): it kills this process's
  child processes (ffmpeg, Dask workers), runs the registered clean-ups (every open output
  folder rolls back: temporaries removed, lock released, folders it created removed), prints
  one line and leaves with ``os._exit(128 + signum)``; the interrupted code never resumes, so
  no half-updated state is ever used again. Inside a :func:`critical` section (a rename and the
  manifest write of a commit, the lock's journal) the signal is held and acted on as the
  section ends. The only delay is C code that does not return to Python: the compiled loop's
  window of physics steps (bounded, see :mod:`quad_ctrl.sim.layout`), one MuJoCo step or render.
* **Flag** (in-process callers of :func:`quad_ctrl.cli.main`, such as tests): the handler
  records the signal and long loops poll :func:`raise_if_requested` between units of work
  (windows of physics steps, frames, entities, repeats, figures, sweep chunks). A signal that
  lands anywhere (a weakref callback, a ``__del__``, C code) is never swallowed: the flag stays
  set until a safe point sees it. A second signal while the first is pending raises
  :class:`Interrupted` at once.

Before :func:`install` runs, the console script keeps the operating system's default action
for SIGINT (see ``quad_ctrl/__init__.py``): the process ends at once, with no traceback and
nothing created. This module imports only the standard library so that ``quad-ctrl`` can
install the handlers before its heavy imports (mujoco, numpy).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from types import FrameType

__all__ = [
    "Interrupted",
    "cleanup",
    "critical",
    "exit_code",
    "install",
    "message",
    "raise_if_requested",
    "register_cleanup",
    "requested",
    "restore",
    "unregister_cleanup",
]

_pending: int | None = None
_count = 0
_previous: dict[int, object] = {}
_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_HANDLED = frozenset((signal.SIGINT, signal.SIGTERM, signal.SIGHUP))
_act_at_once = False
_forwarding = False
_critical_depth = 0
_cleanups: list[Callable[[], None]] = []
#: seconds given to killed child processes to be reaped before the clean-ups run
_REAP_S = 0.5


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


def message(signum: int) -> str:
    """The one line printed on stderr when a signal ends a command."""
    what = {signal.SIGINT: "interrupted", signal.SIGHUP: "hung up"}.get(signum, "terminated")
    return f"quad-ctrl: {what}"


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _handler(signum: int, frame: FrameType | None) -> None:
    global _pending, _count
    if _pending is None:
        _pending = signum
    _count += 1
    if _act_at_once:
        if _critical_depth == 0:
            _act(_pending)
        return  # held until the critical section ends
    if _count > 1:
        raise Interrupted(_pending)


def _children() -> list[int]:
    """Pids of this process's child processes (Linux ``/proc``; else multiprocessing's)."""
    pids: set[int] = set()
    try:
        for tid in os.listdir(f"/proc/{os.getpid()}/task"):
            with open(f"/proc/{os.getpid()}/task/{tid}/children", encoding="ascii") as fh:
                pids |= {int(p) for p in fh.read().split()}
    except (OSError, ValueError):
        mp = sys.modules.get("multiprocessing")
        if mp is not None:
            pids |= {p.pid for p in mp.active_children() if p.pid}
    return sorted(pids)


def _kill_children() -> None:
    """SIGKILL every child (ffmpeg, Dask workers) and reap them, so none writes afterwards."""
    import time

    kids = _children()
    for pid in kids:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    deadline = time.monotonic() + _REAP_S
    for pid in kids:
        while time.monotonic() < deadline:
            try:
                done, _ = os.waitpid(pid, os.WNOHANG)
            except ChildProcessError:
                break
            if done:
                break
            time.sleep(0.005)


def _act(signum: int) -> None:
    """End the process now: children killed, clean-ups run, one line, exit 128 + signum."""
    global _critical_depth
    _critical_depth += 1  # a further signal during the clean-ups is held (never re-entered)
    try:
        _kill_children()
        for fn in reversed(list(_cleanups)):
            with contextlib.suppress(BaseException):
                fn()
        with contextlib.suppress(BaseException):
            sys.stdout.flush()
        text = message(signum) + "\n"
        with contextlib.suppress(OSError):
            if sys.stderr is not None and sys.stderr.isatty():
                text = "\n" + text  # after a progress line
        with contextlib.suppress(OSError):
            os.write(2, text.encode())
    finally:
        os._exit(exit_code(signum))


def install(*, act_at_once: bool = False) -> bool:
    """Install the handlers for SIGINT and SIGTERM (main thread only).

    Args:
        act_at_once: end the process from the handler (the console script); otherwise set a
            flag that :func:`raise_if_requested` turns into :class:`Interrupted`.

    Clears any pending signal. Returns False (and does nothing) outside the main thread.
    """
    global _pending, _count, _act_at_once
    if not _in_main_thread():
        return False
    _pending, _count = None, 0
    _act_at_once = act_at_once
    # the console script also ends cleanly when its terminal hangs up (SIGHUP: exit 129)
    for s in (*_SIGNALS, signal.SIGHUP) if act_at_once else _SIGNALS:
        prev = signal.signal(s, _handler)
        _previous.setdefault(s, prev)
    if act_at_once:
        _start_forwarder()
    return True


def _start_forwarder() -> None:
    """Re-deliver to the main thread a signal that the kernel gave to another thread.

    A process-directed signal may land in any thread (a progress ticker, OpenBLAS, numba,
    rerun). Python then only notes it, and a main thread blocked in a system call (a plugin's
    ``time.sleep``, a read) would not see it until that call returns. Python writes every
    signal's number to the wakeup fd whichever thread received it; this thread reads it and
    sends the signal to the main thread (once per signal number), whose call is interrupted
    and whose handler then acts.
    """
    global _forwarding
    if _forwarding:
        return
    r, w = os.pipe()
    os.set_blocking(w, False)
    try:
        signal.set_wakeup_fd(w, warn_on_full_buffer=False)
    except ValueError:  # not the main thread
        os.close(r)
        os.close(w)
        return
    _forwarding = True
    main = threading.main_thread().ident
    assert main is not None

    def forward() -> None:
        sent: set[int] = set()
        while True:
            try:
                data = os.read(r, 64)
            except OSError:
                return
            if not data:
                return
            for signum in data:
                if signum in _HANDLED and signum not in sent:
                    sent.add(signum)
                    with contextlib.suppress(OSError, ProcessLookupError):
                        signal.pthread_kill(main, signum)

    threading.Thread(target=forward, name="quad-ctrl-signals", daemon=True).start()


def restore() -> None:
    """Put back the handlers that were there before :func:`install`; clears the flag."""
    global _pending, _count, _act_at_once
    if not _in_main_thread():
        return
    for s, prev in list(_previous.items()):
        signal.signal(s, prev)  # type: ignore[arg-type]
    _previous.clear()
    _pending, _count, _act_at_once = None, 0, False


def requested() -> int | None:
    """The pending signal number (SIGINT or SIGTERM), or None."""
    return _pending


def raise_if_requested() -> None:
    """Raise :class:`Interrupted` if a signal is pending (call this at safe points)."""
    if _pending is not None:
        raise Interrupted(_pending)


@contextlib.contextmanager
def critical() -> Iterator[None]:
    """Hold a signal while the block runs (a rename plus its manifest entry, a lock write).

    In the at-once mode a signal that arrived meanwhile ends the process as the block ends;
    in the flag mode it changes nothing (the flag is polled later as usual).
    Nested blocks are one block. Other threads are not affected.
    """
    global _critical_depth
    if not _in_main_thread():
        yield
        return
    _critical_depth += 1
    try:
        yield
    finally:
        _critical_depth -= 1
        if _critical_depth == 0 and _act_at_once and _pending is not None:
            _act(_pending)


def register_cleanup(fn: Callable[[], None]) -> None:
    """Run ``fn`` (idempotent, quick) when a signal ends the process at once."""
    if fn not in _cleanups:
        _cleanups.append(fn)


def unregister_cleanup(fn: Callable[[], None]) -> None:
    """Forget a clean-up registered with :func:`register_cleanup`."""
    with contextlib.suppress(ValueError):
        _cleanups.remove(fn)


@contextlib.contextmanager
def cleanup(fn: Callable[[], None]) -> Iterator[None]:
    """Register ``fn`` for the block (e.g. removing a temporary directory), then forget it."""
    register_cleanup(fn)
    try:
        yield
    finally:
        unregister_cleanup(fn)
