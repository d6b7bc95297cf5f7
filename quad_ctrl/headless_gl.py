"""The OpenGL backend of offscreen rendering: EGL, chosen only when something renders.

Importing quad_ctrl leaves ``MUJOCO_GL`` alone: loading EGL in a process that later imports
CUDA torch's ``triton`` (``pip install stable-baselines3`` brings both) ends it with a segfault
(``MUJOCO_GL=egl python -c "import dm_control._render; import triton"``, upstream; issue 24).
Everything that renders (``--video``, the Gymnasium environment's
``render()``, the bench's render figure) calls :func:`use_headless_gl` right before it makes
its first renderer: without a ``MUJOCO_GL`` of the user's, it selects EGL then (headless, on
Mesa's CPU renderer too). A user's own ``MUJOCO_GL`` always wins.

MuJoCo picks its GL context class when it is first imported (``mujoco.rendering.classic.
gl_context``); a process that imported it without ``MUJOCO_GL`` got the GLFW one, which needs
a display, so :func:`use_headless_gl` gives the renderer MuJoCo's EGL context class instead.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

__all__ = ["dm_control_without_renderer", "use_headless_gl"]

#: whether this process selected EGL itself (it did not find a MUJOCO_GL of the user's)
_selected = False


def use_headless_gl() -> str:
    """Make offscreen rendering work headless; returns the backend in use (``MUJOCO_GL``).

    With a ``MUJOCO_GL`` set by the user (before quad_ctrl was imported, or since), nothing
    changes. Otherwise ``MUJOCO_GL`` (and PyOpenGL's ``PYOPENGL_PLATFORM``) become ``egl`` and
    MuJoCo's renderer is given the EGL context class. Safe to call again.
    """
    global _selected
    current = os.environ.get("MUJOCO_GL")
    if _selected or (current is not None and current != ""):
        return current or "egl"
    os.environ["MUJOCO_GL"] = "egl"
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import mujoco  # noqa: F401  (its GL context class was chosen at its import)
    from mujoco.rendering.classic import gl_context

    try:
        from mujoco.egl import GLContext
    except ImportError:  # no EGL here: the renderer reports its own error when it is made
        GLContext = None
    if GLContext is not None:
        gl_context.GLContext = GLContext
    _selected = True
    return "egl"


@contextlib.contextmanager
def dm_control_without_renderer() -> Iterator[None]:
    """Import dm_control inside this block without it choosing an OpenGL backend of its own.

    dm_control picks its backend when first imported: without ``MUJOCO_GL`` it tries GLFW
    (whose ``glfw.init()`` warns without a display) and then EGL. quad_ctrl never renders
    through dm_control (its renders are ``mujoco.Renderer``'s), so inside the block an unset
    ``MUJOCO_GL`` reads ``disable`` for dm_control only, and is unset again afterwards.
    """
    unset = not os.environ.get("MUJOCO_GL")
    if unset:
        os.environ["MUJOCO_GL"] = "disable"
    try:
        yield
    finally:
        if unset and os.environ.get("MUJOCO_GL") == "disable":
            del os.environ["MUJOCO_GL"]
