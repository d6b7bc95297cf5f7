"""A line on stderr whenever numba compiles a kernel, so a first run is never silent.

The CLI installs :func:`install` once; numba's ``"numba:compile"`` event fires only for a real
compilation (not for a kernel loaded from the disk cache), and only the outermost compilation
of a nest prints (its callees compile inside it). ``--quiet`` silences it.
"""

from __future__ import annotations

import sys
import threading
from typing import Any

__all__ = ["install"]

_installed = False
_depth = threading.local()


def _describe(data: dict[str, Any]) -> str:
    from numba.core import types

    disp = data.get("dispatcher")
    fn = getattr(disp, "py_func", None)
    name = f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', '?')}"
    if any(isinstance(t, types.Dispatcher) for t in data.get("args") or ()):
        return f"compiling {name} for a plugin's compiled law (numba; once per process)"
    return f"compiling {name} (numba; the first run after an install or a change, cached after)"


def install() -> None:
    """Print ``quad-ctrl: compiling ...`` on stderr at each outermost numba compilation."""
    global _installed
    if _installed:
        return
    from numba.core import event

    from quad_ctrl.progress import is_quiet

    class _Notice(event.Listener):
        def on_start(self, ev: Any) -> None:
            depth = getattr(_depth, "n", 0)
            _depth.n = depth + 1
            if depth == 0 and not is_quiet():
                print(f"quad-ctrl: {_describe(ev.data or {})}", file=sys.stderr, flush=True)

        def on_end(self, ev: Any) -> None:
            _depth.n = max(0, getattr(_depth, "n", 1) - 1)

    event.register("numba:compile", _Notice())
    _installed = True
