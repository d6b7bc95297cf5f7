"""The disturbance registry."""

from __future__ import annotations

from typing import Any

from quad_ctrl.registry import Registry

__all__ = ["DISTURBANCES"]

#: name -> Disturbance subclass (plugins: entry-point group ``quad_ctrl.disturbances``).
DISTURBANCES: Registry[Any] = Registry("disturbance", entry_point_group="quad_ctrl.disturbances")
