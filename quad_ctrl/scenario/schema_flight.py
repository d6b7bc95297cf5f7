"""Scenario tables of what is flown and of the outer loops.

``[reference]``, ``[altitude]``, ``[position]``, ``[rate_loop]``.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, model_validator

from quad_ctrl.scenario.schema_common import NonNeg, Positive, Vec3, _Strict

ReferenceType = Literal[
    "attitude_step",
    "attitude_sinusoid",
    "attitude_chirp",
    "hover",
    "position_step",
    "waypoints",
    "circle",
    "figure_eight",
]
#: reference types flown by the position loop ([position]); the others are attitude references
POSITION_REFERENCES = frozenset({"hover", "position_step", "waypoints", "circle", "figure_eight"})
# type -> (keys it accepts besides 'type', keys it requires); see quad_ctrl.references
_REFERENCE_KEYS: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    "attitude_step": (frozenset({"euler_zyx", "t_step"}), frozenset()),
    "attitude_sinusoid": (
        frozenset({"euler_zyx", "axis", "amplitude", "frequency", "t_start"}),
        frozenset({"amplitude", "frequency"}),
    ),
    "attitude_chirp": (
        frozenset({"euler_zyx", "axis", "amplitude", "f0", "f1", "sweep_time", "t_start"}),
        frozenset({"amplitude", "f0", "f1", "sweep_time"}),
    ),
    "hover": (frozenset({"position", "yaw"}), frozenset()),
    "position_step": (frozenset({"position", "t_step", "yaw"}), frozenset({"position"})),
    "waypoints": (
        frozenset({"waypoints", "segment_times", "max_speed", "max_acc", "t_start", "yaw"}),
        frozenset({"waypoints"}),
    ),
    "circle": (
        frozenset({"center", "radius", "period", "ramp_time", "t_start", "yaw"}),
        frozenset({"center", "radius", "period"}),
    ),
    "figure_eight": (
        frozenset({"center", "radius", "period", "ramp_time", "t_start", "yaw"}),
        frozenset({"center", "radius", "period"}),
    ),
}


class Reference(_Strict):
    """``[reference]``: what the vehicle is asked to do (see :mod:`quad_ctrl.references`).

    ``type`` selects the reference; each type accepts only its own keys. Attitude references
    (``attitude_*``) drive the attitude law directly (in free flight with the altitude hold);
    position references (``hover``, ``position_step``, ``waypoints``, ``circle``,
    ``figure_eight``) drive the position loop ``[position]``, which produces the attitude
    reference.
    """

    type: ReferenceType = Field(default="attitude_step", description="reference kind")
    euler_zyx: Vec3 = Field(
        default=(0.0, 0.0, 0.0),
        description="attitude_step: [yaw, pitch, roll] reference after t_step; sinusoid/chirp: "
        "the attitude they oscillate about [rad]",
    )
    t_step: NonNeg = Field(
        default=0.0, description="time of the step (attitude_step, position_step) [s]"
    )
    axis: Vec3 = Field(
        default=(1.0, 0.0, 0.0),
        description="sinusoid/chirp: rotation axis in the reference body frame (normalised) [-]",
    )
    amplitude: Annotated[float, Field(ge=0, le=math.pi)] = Field(
        default=0.0, description="sinusoid/chirp: rotation amplitude [rad]"
    )
    frequency: Annotated[float, Field(gt=0, le=100)] | None = Field(
        default=None, description="attitude_sinusoid: frequency [Hz]"
    )
    f0: Annotated[float, Field(gt=0, le=100)] | None = Field(
        default=None, description="attitude_chirp: start frequency [Hz]"
    )
    f1: Annotated[float, Field(gt=0, le=100)] | None = Field(
        default=None, description="attitude_chirp: end frequency [Hz] (held after sweep_time)"
    )
    sweep_time: Positive | None = Field(
        default=None, description="attitude_chirp: time to sweep from f0 to f1 [s]"
    )
    t_start: NonNeg = Field(
        default=0.0, description="time the sinusoid, chirp or trajectory starts [s]"
    )
    position: Vec3 | None = Field(
        default=None,
        description="hover: position to hold (default: the start); position_step: the target "
        "(world) [m]",
    )
    yaw: float = Field(
        default=0.0,
        ge=-2 * math.pi,
        le=2 * math.pi,
        description="position references: heading [rad]",
    )
    waypoints: tuple[Vec3, ...] = Field(
        default=(), max_length=1000, description="waypoints: positions visited in order (world) [m]"
    )
    segment_times: tuple[Positive, ...] | None = Field(
        default=None, description="waypoints: duration of each segment [s] (one per waypoint)"
    )
    max_speed: Positive | None = Field(
        default=None, le=50, description="waypoints: peak speed that sets each segment time [m/s]"
    )
    max_acc: Positive | None = Field(
        default=None,
        le=100,
        description="waypoints: peak acceleration bound, with max_speed [m/s^2]",
    )
    center: Vec3 | None = Field(default=None, description="circle/figure_eight: centre (world) [m]")
    radius: Annotated[float, Field(gt=0, le=100)] | None = Field(
        default=None, description="circle: radius; figure_eight: half-width along x [m]"
    )
    period: Annotated[float, Field(gt=0, le=1e4)] | None = Field(
        default=None, description="circle/figure_eight: time of one lap at full speed [s]"
    )
    ramp_time: Annotated[float, Field(ge=0, le=1e4)] = Field(
        default=0.0,
        description="circle/figure_eight: smooth speed-up from rest to full speed [s]",
    )

    @model_validator(mode="after")
    def _keys(self) -> Reference:
        allowed, required = _REFERENCE_KEYS[self.type]
        given = self.model_fields_set - {"type"}
        for key in sorted(given - allowed):
            raise ValueError(
                f"@reference.{key}: not a key of type = {self.type!r} "
                f"(its keys: {', '.join(sorted(allowed))})"
            )
        for key in sorted(required - given):
            raise ValueError(f"@reference.{key}: required for type = {self.type!r}")
        if self.type in ("attitude_sinusoid", "attitude_chirp"):
            if sum(a * a for a in self.axis) < 1e-18:
                raise ValueError("@reference.axis: must not be the zero vector")
        if self.type == "waypoints":
            if (self.segment_times is None) == (self.max_speed is None):
                raise ValueError(
                    "@reference.segment_times: give segment_times or max_speed (exactly one)"
                )
            if self.max_acc is not None and self.max_speed is None:
                raise ValueError("@reference.max_acc: applies with max_speed")
            if self.segment_times is not None and len(self.segment_times) != len(self.waypoints):
                raise ValueError(
                    f"@reference.segment_times: one per waypoint ({len(self.waypoints)}), "
                    f"got {len(self.segment_times)}"
                )
            if not self.waypoints:
                raise ValueError("@reference.waypoints: give at least one waypoint")
        return self


class Altitude(_Strict):
    """``[altitude]``: altitude hold for free flight with an attitude reference.

    The z row of the position loop (:mod:`quad_ctrl.position`) with x and y free: collective
    thrust ``T = m (g + kp e_z + ki int(e_z) - kd v_z) / max(cos(tilt), 0.5)`` with the nominal
    mass m and per-unit-mass gains ``kp = omega_n^2``, ``kd = 2 zeta omega_n``,
    ``ki = k_i kp``. The defaults (omega_n = 5 rad/s, zeta = 1, k_i = 0.8 1/s, i.e. kp = 25,
    kd = 10, ki = 20) hold ``payload`` and ``rotor_fault`` within 0.1 m for every built-in law.
    """

    z_ref: float = Field(default=1.0, ge=0, le=100, description="altitude to hold [m]")
    bandwidth: Positive = Field(default=5.0, le=100, description="natural frequency [rad/s]")
    damping: Positive = Field(default=1.0, le=10, description="damping ratio [-]")
    integral: NonNeg = Field(default=0.8, le=100, description="integral rate k_i [1/s]")
    i_limit: Positive = Field(
        default=4.0, le=100, description="bound of the integral's acceleration [m/s^2]"
    )

    @property
    def kp(self) -> float:
        """Height gain per unit mass [1/s^2]."""
        return self.bandwidth**2

    @property
    def kd(self) -> float:
        """Vertical-velocity gain per unit mass [1/s]."""
        return 2.0 * self.damping * self.bandwidth

    @property
    def ki(self) -> float:
        """Integral gain per unit mass [1/s^3]."""
        return self.integral * self.bandwidth**2


class Position(_Strict):
    """``[position]``: the geometric position loop flying position references.

    Per axis group (x and y share ``*_xy``): ``Kp = m omega_n^2`` [N/m],
    ``Kd = 2 m zeta omega_n`` [N s/m], ``Ki = k_i Kp`` [N/(m s)], m the nominal mass. The
    defaults put x/y (2 rad/s) a factor 5 below the ~10 rad/s attitude loops of the shipped
    gains, and z as the altitude hold. Equations: :mod:`quad_ctrl.position`.
    """

    bandwidth_xy: Positive = Field(default=2.0, le=100, description="x/y natural frequency [rad/s]")
    damping_xy: Positive = Field(default=1.0, le=10, description="x/y damping ratio [-]")
    integral_xy: NonNeg = Field(default=0.3, le=100, description="x/y integral rate [1/s]")
    bandwidth_z: Positive = Field(default=5.0, le=100, description="z natural frequency [rad/s]")
    damping_z: Positive = Field(default=1.0, le=10, description="z damping ratio [-]")
    integral_z: NonNeg = Field(default=0.8, le=100, description="z integral rate [1/s]")
    i_limit: Positive = Field(
        default=4.0, le=100, description="bound of each axis's integral acceleration [m/s^2]"
    )
    tilt_max: Annotated[float, Field(gt=0, le=1.4)] = Field(
        default=0.6, description="largest tilt of the desired thrust from vertical [rad]"
    )


class RateLoop(_Strict):
    """``[rate_loop]``: the inner body-rate loop for controllers that command rates."""

    k_rate: tuple[Positive, Positive, Positive] = Field(
        default=(20.0, 20.0, 20.0), description="rate-loop bandwidth per axis [1/s]"
    )
    inertia: tuple[Positive, Positive, Positive] | Literal["vehicle"] | None = Field(
        default=None,
        description='inertia the rate loop assumes [kg m^2], or "vehicle"; default: the '
        "quadrotor's (0.0042, 0.0042, 0.0084) on the quadrotor, else the vehicle's (resolved "
        "to numbers when the scenario is loaded)",
    )
