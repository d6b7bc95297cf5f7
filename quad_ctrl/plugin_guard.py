"""Calls into plugin code, checked or isolated: classes, stdout, compiled laws, state budgets.

A plugin (a controller or disturbance from an entry point) is foreign code. quad_ctrl calls it
at a few points only (import, ``Params``, construction, ``reset``, ``compute``, ``compiled()``
and the compiled law itself), and every one of them goes through this module:

* :func:`check_plugin_class` refuses an entry point that names a non-class, or a class that is
  not a subclass of the registry's base with a matching ``Params`` schema; the registry then
  reports it under ``plugin_errors`` and refuses the name, naming the entry point;
* :func:`quiet_stdout` sends whatever plugin code writes to standard output to standard error
  instead (Python's ``sys.stdout`` and the process's file descriptor 1 both), so a plugin that
  prints cannot corrupt a command's JSON on stdout (``list --json``, ``bench --json``);
* :func:`check_compiled_law` checks a compiled law against the contract of
  :mod:`quad_ctrl.controllers.kernel_api` (a numba dispatcher that compiles for
  ``(obs, params, state, out)``, four ``float64[::1]`` arrays, returning None) before the loop
  compiles its drivers around it, so a wrong signature is a named refusal, not a numba traceback;
* :func:`law_budget_bytes` is the cap on a compiled law's per-batch parameter and state memory.

A failure of any of these ends only the run concerned, as ``controller_error`` with the reason
(:mod:`quad_ctrl.sim.loop`), or refuses the scenario naming the plugin.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from collections.abc import Iterator
from typing import Any

from quad_ctrl.errors import escape_text

__all__ = [
    "LAW_CONTRACT",
    "PluginCallError",
    "check_compiled_law",
    "check_plugin_class",
    "error_text",
    "law_budget_bytes",
    "quiet_stdout",
]

#: the compiled law's contract, as messages state it
LAW_CONTRACT = "law(obs, params, state, out) -> None, four float64[::1] arrays"
#: longest plugin error text kept in a message [characters]
_MAX_TEXT = 400


class PluginCallError(Exception):
    """A controller's code raised inside the loop (the message says where and what)."""


def error_text(exc: BaseException) -> str:
    """``Type: message`` of a plugin's exception, escaped, on one line, at most 400 characters.

    numba's compile errors are reduced to their lines that say something (its pipeline
    headers and ``During:`` trailers dropped).
    """
    lines = [ln.strip() for ln in str(exc).splitlines()]
    keep = [
        ln
        for ln in lines
        if ln and not ln.startswith(("Failed in ", "During:", "File ", "^", "- ", "["))
    ]
    text = escape_text(f"{type(exc).__name__}: {' '.join(keep[:3]) or type(exc).__name__}")
    return text if len(text) <= _MAX_TEXT else text[: _MAX_TEXT - 3] + "..."


def check_plugin_class(obj: Any, base: type, params_base: type, kind: str) -> None:
    """Refuse (TypeError) an entry point's object that cannot be a ``kind`` plugin.

    Args:
        obj: what the entry point names.
        base: the class plugins subclass (:class:`~quad_ctrl.controllers.Controller`, ...).
        params_base: the base of their ``Params`` schema.
        kind: "controller" or "disturbance", for the message.
    """
    if not isinstance(obj, type):
        raise TypeError(
            f"names a {type(obj).__name__} ({escape_text(repr(obj))[:60]}), not a {kind} class"
        )
    if not issubclass(obj, base):
        raise TypeError(
            f"class {escape_text(obj.__qualname__)} is not a subclass of "
            f"{base.__module__}.{base.__qualname__}"
        )
    params = getattr(obj, "Params", None)
    if not (isinstance(params, type) and issubclass(params, params_base)):
        raise TypeError(
            f"class {escape_text(obj.__qualname__)}: Params must be a subclass of "
            f"{params_base.__qualname__}, got {escape_text(repr(params))[:60]}"
        )
    missing = sorted(getattr(obj, "__abstractmethods__", ()))
    if missing:
        raise TypeError(
            f"class {escape_text(obj.__qualname__)} does not implement {', '.join(missing)}"
        )


# --------------------------------------------------------------------------------------------
# stdout


_lock = threading.Lock()
_depth = 0
_saved: tuple[Any, int | None] | None = None


def _enter() -> None:
    global _depth, _saved
    with _lock:
        _depth += 1
        if _depth > 1:
            return
        fd: int | None = None
        with contextlib.suppress(Exception):
            sys.stdout.flush()
        try:
            fd = os.dup(1)
            os.dup2(2, 1)
        except OSError:  # no fd 1 or 2 (a daemon): Python's stream is swapped only
            if fd is not None:
                os.close(fd)
            fd = None
        _saved = (sys.stdout, fd)
        sys.stdout = sys.stderr


def _exit() -> None:
    global _depth, _saved
    with _lock:
        _depth -= 1
        if _depth > 0 or _saved is None:
            return
        stream, fd = _saved
        _saved = None
        with contextlib.suppress(Exception):
            sys.stderr.flush()
        sys.stdout = stream
        if fd is not None:
            os.dup2(fd, 1)
            os.close(fd)


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Within: writes to stdout (``print``, ``os.write(1, ...)``) go to stderr.

    Re-entrant and thread-safe (a count: the first entry swaps, the last exit restores), so
    the shards' threads of a batch may each hold it around their controller's ``compute``.
    """
    _enter()
    try:
        yield
    finally:
        _exit()


# --------------------------------------------------------------------------------------------
# compiled laws


def check_compiled_law(law: Any) -> None:
    """Refuse (TypeError) a CompiledLaw whose ``update`` breaks the compiled contract.

    The law is compiled (numba caches it: the loop's driver reuses this compilation) for four
    C-contiguous float64 vectors, and must return None.
    """
    from numba import types
    from numba.core.dispatcher import Dispatcher

    fn = law.update
    if not isinstance(fn, Dispatcher):
        raise TypeError(
            f"compiled law {escape_text(repr(fn))[:60]} is not a numba @njit function "
            f"({LAW_CONTRACT})"
        )
    vec = types.float64[::1]
    sig = (vec, vec, vec, vec)
    name = escape_text(getattr(fn, "__name__", "?"))
    try:
        with quiet_stdout():
            fn.compile(sig)
    except Exception as exc:  # numba's TypingError and friends
        raise TypeError(
            f"compiled law {name} does not compile for {LAW_CONTRACT}: {error_text(exc)}"
        ) from None
    ret = fn.overloads[sig].signature.return_type
    if ret != types.none:
        raise TypeError(f"compiled law {name} returns {ret}; the contract is {LAW_CONTRACT}")


def law_budget_bytes(max_memory: int | None) -> int:
    """Bytes a batch's compiled-law parameters and state may take: a quarter of the cap.

    ``max_memory`` is ``--max-memory`` (None: the default cap, 4 GiB, so 1 GiB).
    """
    from quad_ctrl.resources import DEFAULT_MAX_MEMORY

    return (max_memory if max_memory is not None else DEFAULT_MAX_MEMORY) // 4
