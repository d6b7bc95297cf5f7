"""Moved to :mod:`quad_ctrl.sim.vehicle`; this old path is the very same module object.

``from quad_ctrl.model import QuadModel, build_model, base_inertia`` (the names the 0.2 module
re-exported, and every other name of the vehicle package) keeps working.
"""

from quad_ctrl._compat import alias

alias(__name__, "quad_ctrl.sim.vehicle")
