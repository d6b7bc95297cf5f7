"""The core disturbance profiles: the paper's exponential decay, constant/step and sinusoid."""

from __future__ import annotations

from typing import Annotated

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from quad_ctrl.disturbances.base import Disturbance, DisturbanceParams, Vec3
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
    """d(t) = value while on (a step at t_start, optionally ending at t_end)."""

    value: Vec3 = Field(description="torque per axis [N m]")


@DISTURBANCES.register("constant")
class Constant(Disturbance):
    """A constant torque; with t_start > 0 it is a step, with t_end a pulse."""

    Params = ConstantParams
    params: ConstantParams

    def profile(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """Value for every time."""
        return np.broadcast_to(np.asarray(self.params.value), (tau.shape[0], 3)).copy()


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
