"""The controller registry (built-ins register on import; plugins via entry points)."""

from __future__ import annotations

from typing import Any

from quad_ctrl.registry import Registry

__all__ = ["CONTROLLERS"]

#: name -> Controller subclass. Third-party packages add to it through the entry-point group
#: ``quad_ctrl.controllers`` (the entry point names a Controller subclass).
CONTROLLERS: Registry[Any] = Registry("controller", entry_point_group="quad_ctrl.controllers")
