"""MuJoCo's warnings routed into quad-ctrl's messages (never ``MUJOCO_LOG.TXT`` in the cwd).

MuJoCo's default warning handler prints to stdout and appends to ``MUJOCO_LOG.TXT`` in the
working directory. :func:`install` replaces it (``mujoco.set_mju_user_warning``): each warning
is kept in :data:`WARNINGS` (a run's summary.json lists them under ``mujoco_warnings``) and
printed once on stderr as ``quad-ctrl: mujoco warning: ...``, control characters escaped.
"""

from __future__ import annotations

import sys

from quad_ctrl.errors import escape_text

__all__ = ["WARNINGS", "install", "take"]

#: warnings seen since the last :func:`take`
WARNINGS: list[str] = []
_installed = False


def _on_warning(message: str) -> None:
    text = escape_text(str(message).strip())
    WARNINGS.append(text)
    print(f"quad-ctrl: mujoco warning: {text}", file=sys.stderr)


def install() -> None:
    """Route MuJoCo's warnings to :data:`WARNINGS` and stderr (process-wide).

    Installs again on every call: another library (dm_control, on import) may have put its own
    handler in between.
    """
    global _installed
    import mujoco

    mujoco.set_mju_user_warning(_on_warning)
    _installed = True


def take() -> list[str]:
    """The warnings seen so far, clearing the list."""
    out = list(WARNINGS)
    WARNINGS.clear()
    return out
