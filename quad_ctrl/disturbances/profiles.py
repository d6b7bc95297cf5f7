"""The core disturbance profiles: the paper's exponential decay, constant/step and sinusoid."""

from __future__ import annotations

from typing import Annotated

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from quad_ctrl.disturbances.base import Disturbance, DisturbanceParams, Vec3, check_force_point
from quad_ctrl.disturbances.registry import DISTURBANCES

__all__ = ["Constant", "ExpDecay", "Sinusoid"]

Positive = Annotated[float, Field(gt=0)]


class ExpDecayParams(DisturbanceParams):
    """d(t) = amplitude exp(-rate (t - t_start)) for t >= t_start."""

    amplitude: Vec3 = Field(description="torque at t_start, per axis [N m]")
    rate: Positive = Field(default=1.0, description="decay rate [1/s] (the paper: 1)")


@DISTURBANCES.register("exp_decay")
class ExpDecay(Disturbance):
    """The paper's profile: d(t) = [2, 2, 2.5] exp(-t) N m (Section 5)."""

    Params = ExpDecayParams
    params: ExpDecayParams

    def profile(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """Amplitude * exp(-rate * tau)."""
        return np.exp(-self.params.rate * tau)[:, None] * np.asarray(self.params.amplitude)


class ConstantParams(DisturbanceParams):
    """d(t) = value and f(t) = force while on (a step at t_start, optionally ending at t_end)."""

    value: Vec3 | None = Field(default=None, description="torque per axis [N m]")
    force: Vec3 | None = Field(default=None, description="force per axis [N]")
    point_body: Vec3 = Field(
        default=(0.0, 0.0, 0.0),
        description="where the force acts, body frame from the centre of mass [m] (frame = "
        "'body' only)",
    )

    @model_validator(mode="after")
    def _some(self) -> ConstantParams:
        if self.value is None and self.force is None:
            raise ValueError("@value: give value (a torque), force, or both")
        check_force_point(self.frame, self.point_body, self.force is not None)
        return self


@DISTURBANCES.register("constant")
class Constant(Disturbance):
    """A constant torque and/or force; with t_start > 0 it is a step, with t_end a pulse."""

    Params = ConstantParams
    params: ConstantParams

    def profile(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """The torque value for every time (0 without one)."""
        v = np.zeros(3) if self.params.value is None else np.asarray(self.params.value)
        return np.broadcast_to(v, (tau.shape[0], 3)).copy()

    def profile_force(self, tau: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """The force for every time (None without one)."""
        if self.params.force is None:
            return None
        return np.broadcast_to(np.asarray(self.params.force), (tau.shape[0], 3)).copy()


class SinusoidParams(DisturbanceParams):
    """d(t) = offset + amplitude sin(2 pi frequency (t - t_start) + phase)."""

    amplitude: Vec3 = Field(description="amplitude per axis [N m]")
    frequency: Positive = Field(description="frequency [Hz]")
    phase: Vec3 = Field(default=(0.0, 0.0, 0.0), description="phase per axis [rad]")
    offset: Vec3 = Field(default=(0.0, 0.0, 0.0), description="constant offset per axis [N m]")


@DISTURBANCES.register("sinusoid")
class Sinusoid(Disturbance):
    """A sinusoidal torque per axis."""

    Params = SinusoidParams
    params: SinusoidParams

    def profile(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """Offset + amplitude sin(2 pi f tau + phase)."""
        p = self.params
        arg = 2.0 * np.pi * p.frequency * tau[:, None] + np.asarray(p.phase)
        return np.asarray(p.offset) + np.asarray(p.amplitude) * np.sin(arg)
