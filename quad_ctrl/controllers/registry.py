"""The controller registry (built-ins register on import; plugins via entry points)."""

from __future__ import annotations

from typing import Any

from quad_ctrl.registry import Registry

__all__ = ["CONTROLLERS"]


def _check(obj: Any) -> None:
    """Refuse (TypeError) an entry point that does not name a Controller subclass."""
    from quad_ctrl.controllers.base import Controller, ControllerParams
    from quad_ctrl.plugin_guard import check_plugin_class

    check_plugin_class(obj, Controller, ControllerParams, "controller")


#: name -> Controller subclass. Third-party packages add to it through the entry-point group
#: ``quad_ctrl.controllers`` (the entry point names a Controller subclass; anything else is
#: reported under ``plugin_errors`` and its name refused, naming the entry point).
CONTROLLERS: Registry[Any] = Registry(
    "controller", entry_point_group="quad_ctrl.controllers", check=_check
)
