"""More disturbance torques: impulse, chirp, band-limited random torque and a 1-cos gust.

All are seeded from the scenario's generator (``reset(rng)``), state their frame, and compose
by summation with every other entry of ``[[disturbances]]``.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from quad_ctrl.disturbances.base import Disturbance, DisturbanceParams, Vec3
from quad_ctrl.disturbances.registry import DISTURBANCES

__all__ = ["BandLimited", "Chirp", "Gust", "Impulse"]

Positive = Annotated[float, Field(gt=0)]
F64 = NDArray[np.float64]


class ImpulseParams(DisturbanceParams):
    """A rectangular torque pulse carrying a given angular impulse."""

    impulse: Vec3 = Field(description="angular impulse per axis [N m s]")
    width: Positive = Field(default=0.01, le=1.0, description="pulse width [s]")


@DISTURBANCES.register("impulse")
class Impulse(Disturbance):
    """d = impulse / width during [t_start, t_start + width): a hit of known angular impulse."""

    Params = ImpulseParams
    params: ImpulseParams

    def profile(self, tau: F64) -> F64:
        """The pulse: impulse / width inside, 0 after."""
        on = (tau < self.params.width - 1e-12)[:, None]
        return np.where(on, np.asarray(self.params.impulse) / self.params.width, 0.0)


class ChirpParams(DisturbanceParams):
    """A linear frequency sweep."""

    amplitude: Vec3 = Field(description="amplitude per axis [N m]")
    f0: Positive = Field(description="start frequency [Hz]")
    f1: Positive = Field(description="end frequency [Hz]")
    sweep_time: Positive = Field(description="time to sweep from f0 to f1 [s]")


@DISTURBANCES.register("chirp")
class Chirp(Disturbance):
    """d = A sin(2 pi (f0 tau + (f1 - f0) tau^2 / (2 T))), tau since t_start (then f1 held)."""

    Params = ChirpParams
    params: ChirpParams

    def profile(self, tau: F64) -> F64:
        """The swept sine."""
        p = self.params
        k = (p.f1 - p.f0) / p.sweep_time
        tt = np.minimum(tau, p.sweep_time)
        phase = p.f0 * tt + 0.5 * k * tt**2 + p.f1 * np.maximum(tau - p.sweep_time, 0.0)
        return np.asarray(p.amplitude) * np.sin(2 * np.pi * phase)[:, None]


class BandLimitedParams(DisturbanceParams):
    """Gaussian-like random torque with a flat spectrum up to a cutoff."""

    std: Vec3 = Field(description="standard deviation per axis [N m]")
    cutoff: Positive = Field(le=1000, description="highest frequency [Hz]")
    components: Annotated[int, Field(ge=8, le=4096)] = Field(
        default=128, description="number of sinusoids in the sum [-]"
    )

    @model_validator(mode="after")
    def _std(self) -> BandLimitedParams:
        if any(s < 0 for s in self.std):
            raise ValueError("@std: must be >= 0")
        return self


@DISTURBANCES.register("band_limited")
class BandLimited(Disturbance):
    """Sum of N sinusoids at frequencies k f_c / N with seeded random phases (Shinozuka method).

    Flat one-sided spectrum on (0, cutoff], variance std^2 per axis, evaluated exactly at any
    time (no dependence on the step size).
    """

    Params = BandLimitedParams
    params: BandLimitedParams

    def reset(self, rng: np.random.Generator) -> None:
        """Draw the phases (components x 3) from the scenario's generator."""
        n = self.params.components
        self._freq = np.arange(1, n + 1) * self.params.cutoff / n
        self._phase = rng.uniform(0.0, 2 * np.pi, (n, 3))

    def profile(self, tau: F64) -> F64:
        """sqrt(2 / N) std sum_k cos(2 pi f_k tau + phi_k)."""
        n = self.params.components
        out = np.zeros((tau.shape[0], 3))
        for k in range(n):  # N x time, chunked by component to bound memory
            out += np.cos(2 * np.pi * self._freq[k] * tau[:, None] + self._phase[k])
        return out * np.sqrt(2.0 / n) * np.asarray(self.params.std)


class GustParams(DisturbanceParams):
    """A discrete 1-cos gust and its rotor-flapping moment."""

    speed: Positive = Field(le=50, description="peak gust speed [m/s]")
    direction: Vec3 = Field(default=(1.0, 0.0, 0.0), description="direction the air moves (world)")
    duration: Positive = Field(default=1.0, le=60, description="gust length in time [s]")
    k_flap: Positive = Field(
        default=0.02, le=1.0, description="rotor flapping moment per airspeed [N m/(m/s)]"
    )

    @model_validator(mode="after")
    def _dir(self) -> GustParams:
        n = float(np.linalg.norm(self.direction))
        if n < 1e-9:
            raise ValueError("@direction: must not be the zero vector")
        if self.frame != "world":
            raise ValueError("@frame: a gust is defined in the world frame (frame = 'world')")
        return self


@DISTURBANCES.register("gust")
class Gust(Disturbance):
    """Discrete gust v(t) = V/2 (1 - cos(2 pi tau / T)) (the 1-cos shape of MIL-F-8785C).

    Aerodynamic mapping (stated, linear): the blade-flapping hub moment of rotors in an edgewise
    airflow, M = k_flap (e_z x v), which tilts the vehicle downwind; evaluated about the hover
    attitude (e_z = world z) and applied in the world frame. k_flap ~ 0.02 N m/(m/s) for four
    7-8 inch rotors (the order of published flapping-moment identifications for this size).
    The gust's drag force is not applied: this testbed's disturbances are torques.
    """

    Params = GustParams
    params: GustParams

    def airspeed(self, tau: F64) -> F64:
        """Gust air velocity (N, 3) [m/s] in the world frame."""
        p = self.params
        d = np.asarray(p.direction) / np.linalg.norm(p.direction)
        shape = np.where(
            tau < p.duration, 0.5 * p.speed * (1 - np.cos(2 * np.pi * tau / p.duration)), 0.0
        )
        return shape[:, None] * d

    def profile(self, tau: F64) -> F64:
        """k_flap (e_z x v)."""
        return self.params.k_flap * np.cross(np.array([0.0, 0.0, 1.0]), self.airspeed(tau))
