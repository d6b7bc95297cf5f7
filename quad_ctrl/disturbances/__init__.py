"""Disturbance torque models; a scenario's list of them is summed, per frame."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from quad_ctrl.disturbances import library as _library  # noqa: F401  (registers built-ins)
from quad_ctrl.disturbances import profiles as _profiles  # noqa: F401
from quad_ctrl.disturbances.base import Disturbance, DisturbanceParams
from quad_ctrl.disturbances.registry import DISTURBANCES

__all__ = ["DISTURBANCES", "Disturbance", "DisturbanceParams", "sum_by_frame"]


def sum_by_frame(
    disturbances: Sequence[Disturbance], t: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Sum of all disturbances at times ``t``: (body-frame (N, 3), world-frame (N, 3)) [N m]."""
    body = np.zeros((t.shape[0], 3))
    world = np.zeros((t.shape[0], 3))
    for dist in disturbances:
        (body if dist.frame == "body" else world)[:] += dist.torque(t)
    return body, world
