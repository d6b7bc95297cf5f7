"""Moved to :mod:`quad_ctrl.sim.runner`; this old path is the very same module object."""

from quad_ctrl._compat import alias

alias(__name__, "quad_ctrl.sim.runner")
