"""The disturbance registry."""

from __future__ import annotations

from typing import Any

from quad_ctrl.registry import Registry

__all__ = ["DISTURBANCES"]


def _check(obj: Any) -> None:
    """Refuse (TypeError) an entry point that does not name a Disturbance subclass."""
    from quad_ctrl.disturbances.base import Disturbance, DisturbanceParams
    from quad_ctrl.plugin_guard import check_plugin_class

    check_plugin_class(obj, Disturbance, DisturbanceParams, "disturbance")


#: name -> Disturbance subclass (plugins: entry-point group ``quad_ctrl.disturbances``, each
#: checked to name a Disturbance subclass with a DisturbanceParams schema).
DISTURBANCES: Registry[Any] = Registry(
    "disturbance", entry_point_group="quad_ctrl.disturbances", check=_check
)
