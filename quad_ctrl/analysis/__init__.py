"""Moved to :mod:`quad_ctrl.studies.analysis`; this old path is the very same package object.

Each submodule is registered under its old name too, so ``import quad_ctrl.analysis.hji`` and
``from quad_ctrl.analysis.variants import gain_scenario`` reach the one module object (never a
second copy), and patching either name patches both.
"""

import pkgutil

from quad_ctrl._compat import alias

_new = alias(__name__, "quad_ctrl.studies.analysis")
for _sub in pkgutil.iter_modules(_new.__path__):
    alias(f"{__name__}.{_sub.name}", f"{_new.__name__}.{_sub.name}")
