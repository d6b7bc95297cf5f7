"""Old module paths kept working after a move (quad_ctrl 0.3 layout to the layered one).

Two tools, used by the shims at the old paths and by the new packages:

* :func:`alias` makes an old module name (``quad_ctrl.video``) the very module object of its new
  home (``quad_ctrl.outputs.video``): ``import quad_ctrl.video``, ``from quad_ctrl import video``
  and ``monkeypatch.setattr("quad_ctrl.video.draw_overlays", ...)`` all reach the one module, so
  patching either name patches both.
* :func:`forward_patches` makes a package that re-exports its submodules' names (``quad_ctrl.
  outputs``, ``quad_ctrl.studies.sweep``) pass an assignment of such a name on to the submodules
  holding it: ``monkeypatch.setattr(quad_ctrl.sweep, "SCHEDULER_TIMEOUT_S", 3.0)`` changes the
  value the scheduler code reads, as it did when the package was one file.
"""

from __future__ import annotations

import importlib
import sys
import types

__all__ = ["alias", "forward_patches"]

_MISSING = object()


def alias(old: str, new: str) -> types.ModuleType:
    """Import module ``new`` and register it under the name ``old`` as well.

    Args:
        old: the module's former dotted name (call with the shim's ``__name__``).
        new: its dotted name now.

    Returns:
        The module ``new``.
    """
    module = importlib.import_module(new)
    sys.modules[old] = module
    return module


class _ForwardingPackage(types.ModuleType):
    """A package module whose re-exported names, when assigned, change in their submodules too."""

    def __setattr__(self, name: str, value: object) -> None:
        old = self.__dict__.get(name, _MISSING)
        if old is not _MISSING and not isinstance(old, types.ModuleType):
            prefix = self.__name__ + "."
            for modname, module in list(sys.modules.items()):
                if (
                    modname.startswith(prefix)
                    and isinstance(module, types.ModuleType)
                    and module.__dict__.get(name, _MISSING) is old
                ):
                    setattr(module, name, value)
        super().__setattr__(name, value)


def forward_patches(package: str) -> None:
    """Make assignments to package ``package``'s names reach the submodules that hold them.

    A name the package re-exports (the same object bound in one of its submodules, e.g. a
    function or a constant) is then set in every loaded submodule that binds that same object
    under that name, so code inside the submodules sees the new value.

    Args:
        package: the package's dotted name (call with ``__name__`` from its ``__init__``).
    """
    sys.modules[package].__class__ = _ForwardingPackage
