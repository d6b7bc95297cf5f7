"""More disturbances: impulse (torque and/or force), chirp, band-limited torque and a 1-cos gust.

All are seeded from the scenario's generator (``reset(rng)``), state their frame, and compose
by summation with every other entry of ``[[disturbances]]``.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from quad_ctrl.controllers.jit import kernel, stack_empty, stack_empty2
from quad_ctrl.controllers.rotation_kernels import quat_to_mat
from quad_ctrl.disturbances.base import Disturbance, DisturbanceParams, Vec3, check_force_point
from quad_ctrl.disturbances.registry import DISTURBANCES

__all__ = ["BandLimited", "Chirp", "Gust", "Impulse", "gust_drag_force", "gust_drag_force_r"]

Positive = Annotated[float, Field(gt=0)]
F64 = NDArray[np.float64]


class ImpulseParams(DisturbanceParams):
    """A rectangular pulse carrying a given angular and/or linear impulse."""

    impulse: Vec3 | None = Field(default=None, description="angular impulse per axis [N m s]")
    linear_impulse: Vec3 | None = Field(
        default=None, description="linear impulse per axis (a force pulse) [N s]"
    )
    point_body: Vec3 = Field(
        default=(0.0, 0.0, 0.0),
        description="where the force acts, body frame from the centre of mass [m] (frame = "
        "'body' only)",
    )
    width: Positive = Field(default=0.01, le=1.0, description="pulse width [s]")

    @model_validator(mode="after")
    def _some(self) -> ImpulseParams:
        if self.impulse is None and self.linear_impulse is None:
            raise ValueError("@impulse: give impulse (angular), linear_impulse, or both")
        check_force_point(self.frame, self.point_body, self.linear_impulse is not None)
        return self


@DISTURBANCES.register("impulse")
class Impulse(Disturbance):
    """d = impulse / width and f = linear_impulse / width during [t_start, t_start + width).

    A hit of known angular and/or linear impulse; the force acts at ``point_body``.
    """

    Params = ImpulseParams
    params: ImpulseParams

    def _pulse(self, tau: F64, total: Vec3 | None) -> F64:
        on = (tau < self.params.width - 1e-12)[:, None]
        value = np.zeros(3) if total is None else np.asarray(total) / self.params.width
        return np.where(on, value, 0.0)

    def profile(self, tau: F64) -> F64:
        """The torque pulse: impulse / width inside, 0 after."""
        return self._pulse(tau, self.params.impulse)

    def profile_force(self, tau: F64) -> F64 | None:
        """The force pulse: linear_impulse / width inside, 0 after (None without one)."""
        if self.params.linear_impulse is None:
            return None
        return self._pulse(tau, self.params.linear_impulse)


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


#: the shipped quadrotor's flapping coefficient (models/quadrotor), used when a gust is
#: evaluated without a scenario's vehicle (a scenario fills in its vehicle's:
#: quad_ctrl.disturbances.relative)
QUADROTOR_K_FLAP = 0.02


class GustParams(DisturbanceParams):
    """A discrete 1-cos gust and its rotor-flapping moment."""

    speed: Positive = Field(le=50, description="peak gust speed [m/s]")
    direction: Vec3 = Field(default=(1.0, 0.0, 0.0), description="direction the air moves (world)")
    duration: Positive = Field(default=1.0, le=60, description="gust length in time [s]")
    k_flap: Annotated[float, Field(gt=0, le=1.0)] | None = Field(
        default=None,
        description="rotor flapping moment per airspeed [N m/(m/s)]; default: the vehicle's "
        "(custom numeric quad_ctrl_k_flap of its MJCF; the quadrotor's 0.02)",
    )
    drag_coeff: Vec3 | None = Field(
        default=None,
        description="deprecated: the drag is the vehicle's ([vehicle] drag, its MJCF's "
        "quad_ctrl_drag_coefficient); given, it replaces the vehicle's D for the whole run "
        "(per-axis maximum over gust entries) [N s/m]",
    )

    @model_validator(mode="after")
    def _dir(self) -> GustParams:
        n = float(np.linalg.norm(self.direction))
        if n < 1e-9:
            raise ValueError("@direction: must not be the zero vector")
        if self.frame != "world":
            raise ValueError("@frame: a gust is defined in the world frame (frame = 'world')")
        if self.drag_coeff is not None and any(c < 0 for c in self.drag_coeff):
            raise ValueError(f"@drag_coeff: must be >= 0 per axis (got {list(self.drag_coeff)})")
        return self


@DISTURBANCES.register("gust")
class Gust(Disturbance):
    """Discrete gust v(t) = V/2 (1 - cos(2 pi tau / T)) (the 1-cos shape of MIL-F-8785C).

    The wind w(t) (:meth:`wind_world`) is the air's velocity: the vehicle's drag
    (``[vehicle] drag``, :mod:`quad_ctrl.vehicle.aero`) acts on the air-relative velocity
    w - v, and so does the blade-flapping hub moment of rotors in an edgewise airflow,
    M = k_flap (e_z x (w - v)), which tilts the vehicle downwind (away from its motion through
    still air); evaluated about the hover attitude (e_z = world z), in the world frame.
    k_flap ~ 0.02 N m/(m/s) for four 7-8 inch rotors (the order of published flapping-moment
    identifications for this size). The wind part k_flap (e_z x w) is this disturbance's
    torque (:meth:`profile`); the loop adds the vehicle's part -k_flap (e_z x v) from the state
    at every physics step of free flight, from t = 0 on (the vehicle flies through air for the
    whole run), with the largest k_flap of the gust entries.
    """

    Params = GustParams
    params: GustParams
    moves_air = True

    def airspeed(self, tau: F64) -> F64:
        """Gust air velocity (N, 3) [m/s] in the world frame."""
        p = self.params
        d = np.asarray(p.direction) / np.linalg.norm(p.direction)
        shape = np.where(
            tau < p.duration, 0.5 * p.speed * (1 - np.cos(2 * np.pi * tau / p.duration)), 0.0
        )
        return shape[:, None] * d

    def profile(self, tau: F64) -> F64:
        """The wind part of the flapping moment, k_flap (e_z x w)."""
        return gust_k_flap(self.params) * np.cross(np.array([0.0, 0.0, 1.0]), self.airspeed(tau))

    def wind_world(self, t: F64) -> F64:
        """Wind velocity (N, 3) [m/s], world frame, at absolute times ``t``; zero when off."""
        t = np.asarray(t, dtype=np.float64)
        on = self._on(t)
        out = np.zeros((t.shape[0], 3))
        if np.any(on):
            out[on] = self.airspeed(t[on] - self.params.t_start)
        return out


def gust_k_flap(params: DisturbanceParams) -> float:
    """The flapping coefficient a gust or turbulence entry flies with [N m/(m/s)].

    The entry's ``k_flap`` (a scenario fills in its vehicle's), or the quadrotor's.
    """
    k = getattr(params, "k_flap", None)
    return float(k) if k is not None else QUADROTOR_K_FLAP


@kernel
def gust_drag_force(
    vel_world: np.ndarray,
    wind_world: np.ndarray,
    quat_wxyz: np.ndarray,
    coeffs: np.ndarray,
    out_force_world: np.ndarray,
) -> None:
    """Linear drag force f = R D R^T (w - v) [N], world frame, at the centre of mass.

    The vehicle's drag (:mod:`quad_ctrl.vehicle.aero`; the name is kept from when only a
    gust carried it); w the gusts' wind (zero without one).

    Args:
        vel_world: (3,) vehicle CoM velocity [m/s].
        wind_world: (3,) wind velocity [m/s].
        quat_wxyz: (4,) attitude (body to world).
        coeffs: (3,) D, drag per body axis [N s/m].
        out_force_world: (3,) the force (written).
    """
    r = stack_empty2(3, 3)
    quat_to_mat(quat_wxyz, r)  # the one rotation kernel (normalises q)
    gust_drag_force_r(vel_world, wind_world, r, coeffs, out_force_world)


@kernel
def gust_drag_force_r(
    vel_world: np.ndarray,
    wind_world: np.ndarray,
    r: np.ndarray,
    coeffs: np.ndarray,
    out_force_world: np.ndarray,
) -> None:
    """:func:`gust_drag_force` given the attitude as R_world_body (3x3): the loop's form."""
    a0 = wind_world[0] - vel_world[0]
    a1 = wind_world[1] - vel_world[1]
    a2 = wind_world[2] - vel_world[2]
    fb = stack_empty(3)
    for j in range(3):  # body components: D R^T (w - v)
        fb[j] = coeffs[j] * (r[0, j] * a0 + r[1, j] * a1 + r[2, j] * a2)
    for i in range(3):
        out_force_world[i] = r[i, 0] * fb[0] + r[i, 1] * fb[1] + r[i, 2] * fb[2]
