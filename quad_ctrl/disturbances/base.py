"""The disturbance contract: a frame-explicit, seeded function of time (torque and/or force)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Annotated, ClassVar, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

__all__ = ["Disturbance", "DisturbanceParams", "Vec3", "check_force_point"]

Vec3 = tuple[float, float, float]
NonNeg = Annotated[float, Field(ge=0)]


class DisturbanceParams(BaseModel):
    """Common keys of every disturbance entry (``[[disturbances]]`` in a scenario)."""

    model_config = ConfigDict(
        strict=True, extra="forbid", frozen=True, allow_inf_nan=False, defer_build=True
    )

    type: str = Field(description="registered disturbance name")
    frame: Literal["body", "world"] = Field(
        description="frame of the torque and force vectors: 'body' (x, y, z body axes) or "
        "'world' (z up)"
    )
    t_start: NonNeg = Field(default=0.0, description="time the disturbance switches on [s]")
    t_end: NonNeg | None = Field(
        default=None, description="time it switches off [s]; none: stays on"
    )
    scale_to: Literal["authority"] | None = Field(
        default=None,
        description="'authority': the amplitudes are fractions of the vehicle's per-axis torque "
        "authority at hover [-] (made N m when the scenario is loaded; "
        "quad_ctrl.disturbances.relative)",
    )


def check_force_point(frame: str, point_body: Vec3, has_force: bool) -> None:
    """Validate a force's point of application (ValueError naming ``@point_body``).

    A point off the centre of mass applies only to a body-frame force (its moment r x F is then
    fixed in the body); a world-frame force acts at the centre of mass.
    """
    if any(v != 0.0 for v in point_body):
        if not has_force:
            raise ValueError("@point_body: applies to a force; this entry has none")
        if frame != "body":
            raise ValueError(
                "@point_body: a world-frame force acts at the centre of mass; give the force in "
                "frame = 'body' to apply it at a body point"
            )


class Disturbance(ABC):
    """A disturbance: a torque d(t) [N m] and optionally a force f(t) [N], in a stated frame.

    Subclasses set ``Params`` and implement :meth:`profile` (the torque's shape for
    t >= t_start, evaluated on an array of times measured from t_start); a model with a force
    also implements :meth:`profile_force`. The force acts at the centre of mass, or at
    ``params.point_body`` [m] (body frame, from the CoM) where the model offers it, which adds
    the moment r x f to the body torque. The runner evaluates every disturbance once for all
    physics-step times and holds each value over its step; state-dependent wrenches (the gust's
    drag) are evaluated by the loop (:mod:`quad_ctrl.disturbances.library`).
    """

    Params: ClassVar[type[DisturbanceParams]] = DisturbanceParams
    #: a moving air mass: the model gives ``wind_world(t)`` [m/s], which the vehicle's drag and
    #: the rotor-flapping moment (its params' ``k_flap``) act on (the gust, turbulence)
    moves_air: ClassVar[bool] = False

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

    def profile_force(self, tau: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """Force (N, 3) [N] at times ``tau`` [s] since t_start, or None: no force (default)."""
        return None

    @property
    def has_force(self) -> bool:
        """Whether the model applies a force (a probe of :meth:`profile_force`)."""
        return self.profile_force(np.zeros(1)) is not None

    @property
    def point_body(self) -> NDArray[np.float64]:
        """Point of application of the force (3,) [m], body frame, from the centre of mass."""
        return np.asarray(getattr(self.params, "point_body", (0.0, 0.0, 0.0)), dtype=np.float64)

    def _on(self, t: NDArray[np.float64]) -> NDArray[np.bool_]:
        on = t >= self.params.t_start
        if self.params.t_end is not None:
            on &= t < self.params.t_end
        return on

    def torque(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """Torque (N, 3) [N m] in :attr:`frame` at absolute times ``t`` [s]; zero when off.

        The torque of the profile only: the moment of an off-centre force is added by
        :func:`quad_ctrl.disturbances.wrench_tracks`.
        """
        t = np.asarray(t, dtype=np.float64)
        on = self._on(t)
        out = np.zeros((t.shape[0], 3))
        if np.any(on):
            out[on] = self.profile(t[on] - self.params.t_start)
        return out

    def force(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """Force (N, 3) [N] in :attr:`frame` at absolute times ``t`` [s]; zero when off."""
        t = np.asarray(t, dtype=np.float64)
        on = self._on(t)
        out = np.zeros((t.shape[0], 3))
        if np.any(on):
            f = self.profile_force(t[on] - self.params.t_start)
            if f is not None:
                out[on] = f
        return out
