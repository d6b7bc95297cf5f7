"""Build the simulated vehicle from its MJCF and read it by name (see :mod:`quad_ctrl.vehicle`).

Kept for the imports that predate :mod:`quad_ctrl.vehicle`, which holds the implementation.
"""

from __future__ import annotations

from quad_ctrl.vehicle import (
    ROTORS,
    SHIPPED_VEHICLES,
    TORQUES,
    QuadModel,
    VehicleInfo,
    base_inertia,
    build_model,
    build_vehicle,
    inspect_vehicle,
    resolve_vehicle,
    shipped_vehicles,
)

__all__ = [
    "ROTORS",
    "SHIPPED_VEHICLES",
    "TORQUES",
    "QuadModel",
    "VehicleInfo",
    "base_inertia",
    "build_model",
    "build_vehicle",
    "inspect_vehicle",
    "resolve_vehicle",
    "shipped_vehicles",
]
