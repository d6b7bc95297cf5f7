"""The disturbance-torque contract: a frame-explicit, seeded function of time."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Annotated, ClassVar, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

__all__ = ["Disturbance", "DisturbanceParams", "Vec3"]

Vec3 = tuple[float, float, float]
NonNeg = Annotated[float, Field(ge=0)]


class DisturbanceParams(BaseModel):
    """Common keys of every disturbance entry (``[[disturbances]]`` in a scenario)."""

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True, allow_inf_nan=False)

    type: str = Field(description="registered disturbance name")
    frame: Literal["body", "world"] = Field(
        description="frame of the torque vector: 'body' (x, y, z body axes) or 'world' (z up)"
    )
    t_start: NonNeg = Field(default=0.0, description="time the disturbance switches on [s]")
    t_end: NonNeg | None = Field(
        default=None, description="time it switches off [s]; none: stays on"
    )


class Disturbance(ABC):
    """A torque disturbance d(t) [N m] in a stated frame.

    Subclasses set ``Params`` and implement :meth:`profile` (the shape for t >= t_start,
    evaluated on an array of times measured from t_start). The runner evaluates every
    disturbance once for all physics-step times and holds each value over its step.
    """

    Params: ClassVar[type[DisturbanceParams]] = DisturbanceParams

    def __init__(self, params: DisturbanceParams) -> None:
        self.params = params

    @property
    def frame(self) -> str:
        """``"body"`` or ``"world"``."""
        return self.params.frame

    def reset(self, rng: np.random.Generator) -> None:  # noqa: B027  (deterministic by default)
        """Draw any random parameters from the scenario's generator (none by default)."""

    @abstractmethod
    def profile(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """Torque (N, 3) [N m] at times ``tau`` [s] since t_start (tau >= 0)."""

    def torque(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """Torque (N, 3) [N m] in :attr:`frame` at absolute times ``t`` [s]; zero when off."""
        t = np.asarray(t, dtype=np.float64)
        on = t >= self.params.t_start
        if self.params.t_end is not None:
            on &= t < self.params.t_end
        out = np.zeros((t.shape[0], 3))
        if np.any(on):
            out[on] = self.profile(t[on] - self.params.t_start)
        return out
