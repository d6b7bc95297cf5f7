"""Scenario files (TOML): the strict schema, loading, and error messages with file, key and line.

A scenario is data: it is parsed with :mod:`tomllib` and validated by pydantic in strict mode
(no coercion of ``"0.002"`` or ``true`` into numbers, no unknown keys, no NaN/inf). Nothing in it
is evaluated or unpickled. Every error is a :class:`~quad_ctrl.errors.ConfigError` whose message
names the file, the key path, the bad value and, where it can be found, the line.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from quad_ctrl.controllers import CONTROLLERS, ControllerParams
from quad_ctrl.disturbances import DISTURBANCES, DisturbanceParams
from quad_ctrl.errors import ConfigError, UnknownPluginError
from quad_ctrl.paths import resolve_scenario, shipped_scenarios

__all__ = ["Scenario", "ScenarioFile", "load_scenario", "parse_scenario", "scenario_from_data"]

Positive = Annotated[float, Field(gt=0)]
NonNeg = Annotated[float, Field(ge=0)]
Vec3 = tuple[float, float, float]
_MAX_BYTES = 1_000_000


class _Strict(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True, allow_inf_nan=False)


class Physics(_Strict):
    """``[physics]``: the MuJoCo integration."""

    timestep: Positive = Field(le=0.1, description="physics step h [s]")
    integrator: Literal["RK4", "Euler", "implicit", "implicitfast"] = Field(
        default="RK4", description="MuJoCo integrator"
    )


class Control(_Strict):
    """``[control]``: the controller's sampling."""

    period: Positive = Field(
        le=1.0, description="control period [s]; a whole multiple of physics.timestep (ZOH)"
    )


class VehicleNames(_Strict):
    """``[vehicle.names]``: the vehicle file's element names where they are not the defaults."""

    body: str | None = Field(
        default=None, min_length=1, description="the free body (default 'quad', or the only one)"
    )
    rotors: tuple[str, str, str, str] | None = Field(
        default=None, description="the four rotor actuators, in quad_ctrl's rotor order 1..4"
    )
    gyro: str | None = Field(default=None, min_length=1, description="gyro sensor (default 'gyro')")
    accel: str | None = Field(
        default=None, min_length=1, description="accelerometer sensor (default 'accel')"
    )
    quat: str | None = Field(
        default=None, min_length=1, description="framequat attitude sensor (default 'quat')"
    )
    pos: str | None = Field(
        default=None, min_length=1, description="framepos sensor (default 'pos'; added if absent)"
    )
    vel: str | None = Field(
        default=None,
        min_length=1,
        description="framelinvel sensor (default 'vel'; added if absent)",
    )


class Vehicle(_Strict):
    """``[vehicle]``: which vehicle, its mount and actuation."""

    model: str | None = Field(
        default=None,
        min_length=1,
        max_length=4096,
        description="vehicle MJCF: a shipped name (quadrotor, x2_class, micro) or a path relative "
        "to the scenario file; default quadrotor",
    )
    names: VehicleNames | None = Field(
        default=None, description="[vehicle.names]: element names of a file with other names"
    )
    mount: Literal["stand", "free"] = Field(
        description="'stand': ball joint at the CoM (pure attitude); 'free': free flight"
    )
    actuation: Literal["torque", "rotors"] = Field(
        description="'torque': ideal body torque at the CoM; 'rotors': four thrust rotors + mixer"
    )
    collective_thrust: Positive | None = Field(
        default=None, description="collective thrust for 'rotors' [N]; default: hover m g"
    )
    torque_limit: Annotated[float, Field(gt=0, le=1e4)] | None = Field(
        default=None,
        description="ideal-torque limit on each body axis for 'torque' (the applied torque "
        "is clamped to +-limit; rotors are limited by their thrust range); none: unlimited [N m]",
    )

    @model_validator(mode="after")
    def _torque_limit_needs_torque(self) -> Vehicle:
        if self.torque_limit is not None and self.actuation != "torque":
            raise ValueError(
                "@vehicle.torque_limit: applies to actuation = 'torque' (rotors are limited "
                "by their thrust range)"
            )
        return self


class Plant(_Strict):
    """``[plant]``: the simulated vehicle's inertia and payload (the controller keeps its J)."""

    inertia_scale: Positive | tuple[Positive, Positive, Positive] = Field(
        default=1.0, description="factor(s) on the MJCF inertia (x, y, z) [-]"
    )
    inertia: tuple[Positive, Positive, Positive] | None = Field(
        default=None, description="explicit plant diagonal inertia [kg m^2]; overrides the MJCF"
    )
    payload_mass: Annotated[float, Field(ge=0, le=5)] = Field(
        default=0.0, description="point payload rigidly attached to the body [kg] (MjSpec edit)"
    )
    payload_offset: Vec3 = Field(
        default=(0.0, 0.0, 0.0),
        description="payload position in the body frame from the CoM [m] (moves the CoM off "
        "the pivot)",
    )
    payload_mass_fraction: Annotated[float, Field(ge=0, le=1)] | None = Field(
        default=None,
        description="payload as a fraction of the vehicle's mass [-]; exclusive with payload_mass",
    )
    payload_offset_unit: Literal["m", "arm"] = Field(
        default="m",
        description="unit of payload_offset: 'm', or 'arm' (the vehicle's arm: CoM to the "
        "farthest rotor in the rotor plane)",
    )

    @model_validator(mode="after")
    def _exclusive(self) -> Plant:
        if self.inertia is not None and self.inertia_scale != 1.0:
            raise ValueError("@inertia: give plant.inertia or plant.inertia_scale, not both")
        if self.payload_mass_fraction is not None and self.payload_mass != 0.0:
            raise ValueError(
                "@payload_mass_fraction: give plant.payload_mass or plant.payload_mass_fraction, "
                "not both"
            )
        return self

    def scale3(self) -> Vec3:
        """inertia_scale as three factors."""
        s = self.inertia_scale
        return (s, s, s) if isinstance(s, float | int) else s


class Initial(_Strict):
    """``[initial]``: initial attitude and rate."""

    euler_zyx: Vec3 = Field(
        default=(0.0, 0.0, 0.0), description="[yaw, pitch, roll] ZYX angles (paper's eta) [rad]"
    )
    euler_rates_zyx: Vec3 | None = Field(
        default=None,
        description="[yaw, pitch, roll] rates (paper's eta-dot) [rad/s], converted by W(eta)",
    )
    omega_body: Vec3 | None = Field(
        default=None, description="body rate (x, y, z) [rad/s]; exclusive with euler_rates_zyx"
    )

    @model_validator(mode="after")
    def _exclusive(self) -> Initial:
        if self.euler_rates_zyx is not None and self.omega_body is not None:
            raise ValueError(
                "@omega_body: give initial.euler_rates_zyx or initial.omega_body, not both"
            )
        return self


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


class Rotors(_Strict):
    """``[rotors]``: rotor dynamics and allocation (actuation = 'rotors')."""

    time_constant: NonNeg | None = Field(
        default=None, le=1.0, description="first-order motor lag [s]; 0: none; default: the MJCF's"
    )
    delay: NonNeg = Field(
        default=0.0, le=0.5, description="transport delay of the rotor command [s] (whole steps)"
    )
    mixer: Literal["clip", "prioritized"] = Field(
        default="prioritized",
        description="'prioritized': roll/pitch first, then yaw, then collective; 'clip': "
        "pseudo-inverse + per-rotor clipping (loses the roll request when roll and yaw "
        "saturate together)",
    )


class Fault(_Strict):
    """``[[faults]]``: a rotor loss of effectiveness injected at a time."""

    type: Literal["rotor_loss"] = Field(description="fault kind")
    rotor: Annotated[int, Field(ge=1, le=4)] = Field(description="rotor number 1..4")
    effectiveness: Annotated[float, Field(ge=0, le=1)] = Field(
        description="remaining thrust fraction [-] (0: rotor off)"
    )
    t: NonNeg = Field(description="injection time [s]")


class Sensors(_Strict):
    """``[sensors]``: seeded sensor noise and the attitude estimator (MuJoCo applies none)."""

    latency: Literal["one_step", "none"] = Field(
        default="one_step",
        description="'one_step': the readings of the state one physics step before the sample "
        "(what MuJoCo's sensors give after mj_step); 'none': the state at the sampling instant "
        "(the accelerometer then under the wrench held over the previous step); "
        "sensors.delay adds on top",
    )
    gyro_noise_std: NonNeg = Field(
        default=0.0, le=10, description="white gyro noise per axis [rad/s]"
    )
    gyro_bias: Vec3 = Field(default=(0.0, 0.0, 0.0), description="constant gyro bias [rad/s]")
    delay: NonNeg = Field(
        default=0.0, le=0.5, description="delay of gyro, accelerometer and attitude sensor [s]"
    )
    gyro_bias_std: NonNeg = Field(
        default=0.0, le=1, description="random constant gyro bias drawn per run [rad/s]"
    )
    attitude_noise_std: NonNeg = Field(
        default=0.0, le=1, description="attitude-sensor noise, rotation angle per axis [rad]"
    )
    accel_noise_std: NonNeg = Field(default=0.0, le=50, description="accelerometer noise [m/s^2]")
    pos_noise_std: NonNeg = Field(
        default=0.0, le=10, description="white position-sensor noise per axis [m]"
    )
    vel_noise_std: NonNeg = Field(
        default=0.0, le=10, description="white velocity-sensor noise per axis [m/s]"
    )
    estimator: Literal["none", "complementary"] = Field(
        default="none",
        description="'none': the controller gets the (noisy) attitude sensor; 'complementary': a "
        "complementary filter of the gyro with accelerometer and attitude-sensor aids",
    )
    k_acc: NonNeg = Field(
        default=1.0, le=100, description="accelerometer tilt-aid gain [1/s] (0 in free flight)"
    )
    k_att: NonNeg = Field(default=0.5, le=100, description="attitude-sensor aid gain [1/s]")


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


class Acceptance(_Strict):
    """``[acceptance]``: criteria every controller's run is checked against (exit 1 if failed)."""

    max_att_err: Positive | None = Field(
        default=None, description="peak attitude error limit [rad]"
    )
    max_att_err_after: NonNeg = Field(
        default=0.0, description="evaluate max_att_err from this time on [s] (e.g. after a step)"
    )
    max_final_error: Positive | None = Field(
        default=None, description="final attitude error limit [rad]"
    )
    max_settling_time: Positive | None = Field(default=None, description="settling-time limit [s]")
    max_time_saturated: NonNeg | None = Field(
        default=None, description="limit on time with a saturated rotor [s]"
    )
    max_altitude_error: Positive | None = Field(
        default=None, description="peak |z - z_ref| limit in free flight [m]"
    )
    max_overshoot: NonNeg | None = Field(
        default=None, description="overshoot limit of a step reference (a fraction, 0.1 = 10 %) [-]"
    )
    max_rise_time: Positive | None = Field(
        default=None, description="10-90 % rise-time limit of a step reference [s]"
    )
    max_tracking_rms_att: Positive | None = Field(
        default=None, description="RMS attitude error to the reference limit [rad]"
    )
    max_tracking_rms_pos: Positive | None = Field(
        default=None, description="RMS position error to the reference limit [m]"
    )
    max_position_peak_error: Positive | None = Field(
        default=None, description="peak |p - p_ref| limit [m]"
    )


class Limits(_Strict):
    """``[limits]``: the health envelope."""

    omega_max: Positive = Field(
        default=100.0, description="body-rate magnitude that ends a run as out_of_envelope [rad/s]"
    )


class MetricsCfg(_Strict):
    """``[metrics]``: metric settings."""

    settling_band: Positive = Field(
        default=0.02, le=math.pi, description="attitude-error band for settling_time [rad]"
    )


class ScenarioFile(_Strict):
    """The top level of a scenario file (controller and disturbance tables validated apart)."""

    name: str | None = Field(
        default=None,
        min_length=1,
        max_length=64,
        pattern=r"^[A-Za-z0-9_.-]+$",
        description="scenario name (default: file stem); names the default output folder",
    )
    description: str = Field(default="", max_length=4000, description="free text")
    seed: int = Field(ge=0, le=2**63 - 1, description="seed of the scenario's random generator")
    duration: Positive = Field(le=1e5, description="simulated time [s]")
    physics: Physics
    control: Control
    vehicle: Vehicle
    plant: Plant = Plant()
    initial: Initial = Initial()
    limits: Limits = Limits()
    metrics: MetricsCfg = MetricsCfg()
    reference: Reference = Reference()
    rotors: Rotors = Rotors()
    faults: tuple[Fault, ...] = Field(default=(), description="[[faults]]: injected faults")
    sensors: Sensors = Sensors()
    altitude: Altitude | None = Field(
        default=None,
        description="[altitude]: altitude hold (required for mount = 'free' with rotors and an "
        "attitude reference)",
    )
    position: Position = Field(
        default=Position(), description="[position]: the position loop of position references"
    )
    acceptance: Acceptance = Acceptance()
    rate_loop: RateLoop = RateLoop()
    controllers: dict[str, dict[str, Any]] = Field(
        min_length=1,
        description="[controllers.<label>]: one table per controller to run; key 'controller' "
        "names the registered controller (default: the label), the rest are its parameters",
    )
    disturbances: tuple[dict[str, Any], ...] = Field(
        default=(), description="[[disturbances]]: summed; each has 'type', 'frame' and params"
    )

    @model_validator(mode="after")
    def _timing(self) -> ScenarioFile:
        ratio = self.control.period / self.physics.timestep
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ValueError(
                f"@control.period: {self.control.period} s is not a whole multiple of "
                f"physics.timestep = {self.physics.timestep} s"
            )
        if self.duration < self.control.period:
            raise ValueError(
                f"@duration: {self.duration} s is shorter than "
                f"control.period = {self.control.period} s"
            )
        if self.faults and self.vehicle.actuation != "rotors":
            raise ValueError("@faults: rotor faults need actuation = 'rotors'")
        for f in self.faults:
            if f.t >= self.duration:
                raise ValueError(
                    f"@faults: fault at t = {f.t} s is after duration = {self.duration} s"
                )
        if self.altitude is not None and (
            self.vehicle.mount != "free" or self.vehicle.actuation != "rotors"
        ):
            raise ValueError(
                "@altitude: the altitude hold needs mount = 'free' and actuation = 'rotors'"
            )
        flies_position = self.reference.type in POSITION_REFERENCES
        if flies_position and (self.vehicle.mount != "free" or self.vehicle.actuation != "rotors"):
            raise ValueError(
                f"@reference.type: {self.reference.type!r} is a position reference; it needs "
                "mount = 'free' and actuation = 'rotors'"
            )
        if flies_position and self.altitude is not None:
            raise ValueError(
                f"@altitude: reference type {self.reference.type!r} is flown by the position "
                "loop ([position]); remove [altitude]"
            )
        acc = self.acceptance
        ref = self.reference
        has_step = ref.type == "position_step" or (
            ref.type == "attitude_step" and any(v != 0.0 for v in ref.euler_zyx)
        )
        for key in ("max_overshoot", "max_rise_time"):
            if getattr(acc, key) is not None and not has_step:
                raise ValueError(
                    f"@acceptance.{key}: needs a step reference (attitude_step with a nonzero "
                    f"euler_zyx, or position_step); reference.type is {ref.type!r}"
                )
        for key in ("max_tracking_rms_pos", "max_position_peak_error"):
            if getattr(acc, key) is not None and not flies_position:
                raise ValueError(
                    f"@acceptance.{key}: needs a position reference (reference.type in "
                    f"{', '.join(sorted(POSITION_REFERENCES))}); got {ref.type!r}"
                )
        if "position" in self.model_fields_set and not flies_position:
            raise ValueError(
                "@position: the position loop applies to position references (reference.type "
                f"in {', '.join(sorted(POSITION_REFERENCES))}), not {self.reference.type!r}"
            )
        if (
            self.vehicle.mount == "free"
            and self.vehicle.actuation == "rotors"
            and self.altitude is None
            and not flies_position
        ):
            raise ValueError(
                "@altitude: free flight through rotors with an attitude reference needs an "
                "[altitude] table (altitude hold)"
            )
        if self.vehicle.collective_thrust is not None and self.vehicle.actuation != "rotors":
            raise ValueError(
                "@vehicle.collective_thrust: applies only to actuation = 'rotors' "
                f"(got {self.vehicle.collective_thrust})"
            )
        return self


@dataclass(frozen=True)
class ControllerSpec:
    """One controller entry: its label, registered name, class and validated params."""

    label: str
    name: str
    cls: type
    params: ControllerParams
    tuning: dict[str, Any] | None = None


@dataclass(frozen=True)
class DisturbanceSpec:
    """One disturbance entry: registered name, class and validated params."""

    name: str
    cls: type
    params: DisturbanceParams
    relative: dict[str, Any] | None = None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes:
        file: the validated top-level tables.
        controllers: controller entries in file order.
        disturbances: disturbance entries in file order.
        source: the file path ("<string>" when parsed from text).
        text: the file's text.
        vehicle_info: the vehicle as loaded (:class:`quad_ctrl.vehicle.VehicleInfo`): its
            file, mass, inertia, authority; pass it to ``build_model(vehicle=...)``.
    """

    file: ScenarioFile
    controllers: tuple[ControllerSpec, ...]
    disturbances: tuple[DisturbanceSpec, ...]
    source: str = "<string>"
    text: str = ""
    raw: dict[str, Any] = field(default_factory=dict)
    vehicle_info: Any = None

    def vehicle_summary(self) -> dict[str, Any] | None:
        """``summary.json``'s ``vehicle``: {model, sha256, mass, inertia, added}."""
        return None if self.vehicle_info is None else self.vehicle_info.summary()

    @property
    def name(self) -> str:
        """Scenario name (the file's ``name`` or its stem)."""
        if self.file.name:
            return self.file.name
        return Path(self.source).stem if self.source != "<string>" else "scenario"

    @property
    def n_sub(self) -> int:
        """Physics steps per control period."""
        return round(self.file.control.period / self.file.physics.timestep)

    @property
    def n_steps(self) -> int:
        """Physics steps in the run (duration rounded down to whole control periods)."""
        n_ctrl = math.floor(self.file.duration / self.file.control.period + 1e-9)
        return n_ctrl * self.n_sub

    def controller(self, label: str) -> ControllerSpec:
        """The entry labelled ``label`` (ConfigError listing the labels otherwise)."""
        for c in self.controllers:
            if c.label == label:
                return c
        raise UnknownPluginError(
            f"controller {label!r} is not in scenario {self.source}; "
            f"valid: {', '.join(c.label for c in self.controllers)}"
        )

    def disturbance_tracks(self, t: Any, rng: Any) -> tuple[Any, Any]:
        """The summed disturbances at times ``t`` [s]: (body (N, 3), world (N, 3)) [N m].

        Each model is built fresh and draws its random parameters from ``rng`` in file order.
        """
        from quad_ctrl.disturbances import sum_by_frame

        dists = [d.cls(d.params) for d in self.disturbances]
        for d in dists:
            d.reset(rng)
        return sum_by_frame(dists, t)

    def wrench_tracks(self, t: Any, rng: Any) -> Any:
        """The summed disturbance wrench at times ``t`` [s] (a WrenchTracks).

        Torques, forces, wind and drag coefficients: :func:`quad_ctrl.disturbances.wrench_tracks`.

        Each model is built fresh and draws its random parameters from ``rng`` in file order,
        as in :meth:`disturbance_tracks` (the same draws for the same generator state).
        """
        from quad_ctrl.disturbances import wrench_tracks

        dists = [d.cls(d.params) for d in self.disturbances]
        for d in dists:
            d.reset(rng)
        return wrench_tracks(dists, t)

    def to_json(self) -> dict[str, Any]:
        """The parsed scenario as JSON-ready data (for summary.json)."""
        data = self.file.model_dump(mode="json")
        data["controllers"] = {
            c.label: {
                "controller": c.name,
                **c.params.model_dump(mode="json", by_alias=True),
                **({"tuning": c.tuning} if c.tuning is not None else {}),
            }
            for c in self.controllers
        }
        data["disturbances"] = [
            {**d.params.model_dump(mode="json"), **({"relative": d.relative} if d.relative else {})}
            for d in self.disturbances
        ]
        data["name"] = self.name
        return data


# --------------------------------------------------------------------------------------------
# loading


def _tuplify(obj: Any, depth: int = 0) -> Any:
    if depth > 64:
        raise ConfigError("nesting deeper than 64 levels")
    if isinstance(obj, dict):
        return {k: _tuplify(v, depth + 1) for k, v in obj.items()}
    if isinstance(obj, list):
        return tuple(_tuplify(v, depth + 1) for v in obj)
    return obj


def _short(value: Any) -> str:
    r = repr(value)
    return r if len(r) <= 60 else r[:40] + f"...<{len(r)} chars>"


_HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")


def find_line(text: str, loc: tuple[str | int, ...]) -> int | None:
    """1-based line where key path ``loc`` is defined in TOML ``text`` (best effort)."""
    if not text or not loc:
        return None
    keys = [k for k in loc if isinstance(k, str)]
    if not keys:
        return None
    table: list[str] = []
    best: int | None = None
    for n, line in enumerate(text.splitlines(), start=1):
        m = _HEADER.match(line)
        if m:
            table = [p.strip().strip('"') for p in m.group(1).split(".")]
            if table == keys:
                best = best or n
            continue
        km = re.match(r"^\s*([A-Za-z0-9_\-\"]+)\s*=", line)
        if km:
            full = [*table, km.group(1).strip('"')]
            if full == keys:
                return n
            if best is None and full[: len(keys)] == keys:
                best = n
    if best is None and len(keys) > 1:
        return find_line(text, tuple(keys[:-1]))
    return best


def _fmt_loc(loc: tuple[str | int, ...]) -> str:
    out = ""
    for k in loc:
        out += f"[{k}]" if isinstance(k, int) else (f".{k}" if out else str(k))
    return out or "(top level)"


def _clean_loc(loc: tuple[Any, ...], data: Any) -> tuple[str | int, ...]:
    """Keep the parts of a pydantic error location that are real keys/indices of ``data``.

    pydantic inserts union-member tags (``constrained-float``, ``tuple[...]``) into locations;
    walking the parsed TOML keeps only what the user wrote.
    """
    out: list[str | int] = []
    node = data
    for part in loc:
        if isinstance(node, dict) and part in node:
            out.append(part)
            node = node[part]
        elif isinstance(node, tuple | list) and isinstance(part, int) and 0 <= part < len(node):
            out.append(part)
            node = node[part]
        elif isinstance(node, dict) and isinstance(part, str) and not ("[" in part or "-" in part):
            out.append(part)  # a missing required key
            node = None
        elif isinstance(node, tuple | list) and isinstance(part, int):
            out.append(part)  # a missing item
            node = None
    return tuple(out)


def validation_messages(
    err: ValidationError,
    source: str,
    text: str,
    prefix: tuple[str | int, ...] = (),
    data: Any = None,
) -> list[str]:
    """One ``source:line: key.path: problem (got value)`` message per error in ``err``.

    Errors a union reports once per alternative at the same place are reported once, at the
    most specific location (the bad item of a vector rather than the union as a whole).
    """
    raw = [
        (e, _clean_loc(tuple(x for x in e["loc"] if x != "__root__"), data)) for e in err.errors()
    ]
    # an unknown key usually explains a missing one (a typo): report it first; then the most
    # specific location (e.g. the bad item of a vector rather than the union as a whole)
    raw.sort(key=lambda el: (el[0]["type"] != "extra_forbidden", -len(el[1])))
    out: list[str] = []
    kept: list[tuple[str | int, ...]] = []
    for e, inner in raw:
        loc = prefix + inner
        kind = e["type"]
        text_msg = str(e["msg"])
        cross = re.match(r"^(?:Value error, )?@([\w.]+): (.*)$", text_msg, re.S)
        if cross:  # a cross-field rule names its own key path
            loc = prefix + tuple(cross.group(1).split("."))
        elif any(k[: len(loc)] == loc for k in kept):
            continue  # another alternative of a union already reported here
        kept.append(loc)
        line = find_line(text, loc)
        where = f"{source}:{line}" if line else source
        if cross:
            msg = f"{_fmt_loc(loc)}: {cross.group(2)}"
        elif kind == "extra_forbidden":
            msg = f"{_fmt_loc(loc)}: unknown key (value {_short(e.get('input'))})"
        elif kind == "missing" and loc and isinstance(loc[-1], int):
            msg = f"{_fmt_loc(loc[:-1])}: too few items (item {loc[-1]} is missing)"
        elif kind == "missing":
            msg = f"{_fmt_loc(loc)}: required key is missing"
        elif kind in ("too_long", "too_short"):
            msg = f"{_fmt_loc(loc)}: {text_msg}"
        else:
            msg = f"{_fmt_loc(loc)}: {text_msg} (got {_short(e.get('input'))})"
        out.append(f"{where}: {msg}")
    return out


def _raise_validation(
    err: ValidationError,
    source: str,
    text: str,
    prefix: tuple[str | int, ...] = (),
    data: Any = None,
) -> None:
    """Raise one ConfigError carrying every message of ``err`` (see validation_messages)."""
    raise ConfigError.from_messages(validation_messages(err, source, text, prefix, data)) from None


def parse_scenario(text: str, source: str = "<string>", *, vehicle: str | None = None) -> Scenario:
    """Validate scenario ``text``; ``source`` names it in error messages.

    Args:
        text: the TOML text.
        source: its file path (relative vehicle paths are taken from its folder).
        vehicle: fly it on this vehicle instead (see :func:`scenario_from_data`).
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: TOML syntax error: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{source}: TOML nesting too deep") from None
    except ValueError as exc:  # e.g. integers longer than Python's int-string limit
        raise ConfigError(f"{source}: TOML value rejected: {exc}") from None
    if not raw:
        raise ConfigError(f"{source}: scenario file is empty")
    return scenario_from_data(raw, source, text, vehicle=vehicle)


def scenario_from_data(
    raw: dict[str, Any], source: str = "<data>", text: str = "", *, vehicle: str | None = None
) -> Scenario:
    """Validate parsed scenario data (what tomllib returns); ``text``, if given, gives lines.

    The vehicle is loaded here (:func:`quad_ctrl.vehicle.inspect_vehicle`) and everything
    stated relative to it is resolved into numbers (:mod:`quad_ctrl.tuning`): controller
    gains given as bandwidth and damping, ``"vehicle"`` inertias, ``scale_to = "authority"``
    disturbances, gust coefficients, ``plant.payload_mass_fraction``.

    ``vehicle`` (a shipped name or a path, relative to the working directory) replaces
    ``[vehicle] model`` and drops ``[vehicle.names]`` (they name another file's elements).

    Every error is collected (top level, each controller table, each disturbance table) and
    raised as one :class:`ConfigError` whose ``messages`` list them all.

    Sweeps and analyses build their variants this way, with no TOML round trip.
    """
    data = _tuplify(raw)
    if vehicle is not None:
        veh = dict(data.get("vehicle", {})) if isinstance(data.get("vehicle"), dict) else {}
        veh.pop("names", None)
        veh["model"] = str(Path(vehicle).resolve()) if _looks_like_path(vehicle) else vehicle
        data = {**data, "vehicle": veh}
    errors: list[str] = []
    top: ScenarioFile | None = None
    vinfo: Any = None
    try:
        top = ScenarioFile.model_validate(data)
    except ValidationError as exc:
        errors += validation_messages(exc, source, text, data=data)
    if top is not None:
        try:
            top, vinfo = _resolve_vehicle(top, source, text, vehicle)
        except ConfigError as exc:
            errors += exc.messages
    if top is not None:
        try:
            _check_plant(top, source, text, vinfo)
            _check_limits(top, source, text, vinfo)
        except ConfigError as exc:
            errors += exc.messages
    # the tables are checked also when the top level failed, so that every error is listed
    tables = top.controllers if top is not None else data.get("controllers")
    ctrls = []
    for label, table in tables.items() if isinstance(tables, dict) else ():
        if not isinstance(table, dict):
            continue  # reported by the top level
        if not re.fullmatch(r"[A-Za-z0-9_-]{1,40}", str(label)):
            errors.append(
                f"{_where(source, text, ('controllers', label))}: controllers.{label}: "
                "label must be 1-40 letters, digits, '_' or '-'"
            )
            continue
        body = dict(table)
        name = body.pop("controller", label)
        if not isinstance(name, str):
            errors.append(
                f"{_where(source, text, ('controllers', label, 'controller'))}: "
                f"controllers.{label}.controller: must be a string (got {_short(name)})"
            )
            continue
        try:
            cls = CONTROLLERS.get(name)
        except UnknownPluginError as exc:
            errors.append(
                f"{_where(source, text, ('controllers', label))}: controllers.{label}: {exc}"
            )
            continue
        try:
            body, tuning = _tune_controller(name, body, label, top, vinfo, source, text)
        except ConfigError as exc:
            errors += exc.messages
            continue
        try:
            params = cls.Params.model_validate(body)
        except ValidationError as exc:
            errors += validation_messages(exc, source, text, ("controllers", label), data=body)
            continue
        ctrls.append(ControllerSpec(label, name, cls, params, tuning))
    d_tables = top.disturbances if top is not None else data.get("disturbances", ())
    dists = []
    for i, table in enumerate(d_tables if isinstance(d_tables, tuple) else ()):
        if not isinstance(table, dict):
            continue  # reported by the top level
        kind = table.get("type")
        if not isinstance(kind, str):
            errors.append(
                f"{_where(source, text, ('disturbances',))}: disturbances[{i}].type: required "
                f"string naming the disturbance; valid: {', '.join(DISTURBANCES.names())}"
            )
            continue
        try:
            cls = DISTURBANCES.get(kind)
        except UnknownPluginError as exc:
            errors.append(
                f"{_where(source, text, ('disturbances', 'type'))}: disturbances[{i}].type: {exc}"
            )
            continue
        try:
            params = cls.Params.model_validate(dict(table))
        except ValidationError as exc:
            errors += validation_messages(exc, source, text, ("disturbances", i), data=dict(table))
            continue
        if params.t_end is not None and params.t_end <= params.t_start:
            errors.append(
                f"{_where(source, text, ('disturbances', 't_end'))}: disturbances[{i}].t_end: "
                f"must be after t_start = {params.t_start} (got {params.t_end})"
            )
            continue
        try:
            params, relative = _relative_disturbance(kind, params, i, vinfo, source, text)
        except ConfigError as exc:
            errors += exc.messages
            continue
        dists.append(DisturbanceSpec(kind, cls, params, relative))
    if errors or top is None:
        raise ConfigError.from_messages(errors or [f"{source}: invalid scenario"])
    return Scenario(
        top, tuple(ctrls), tuple(dists), source=source, text=text, raw=raw, vehicle_info=vinfo
    )


def _looks_like_path(name: str) -> bool:
    from quad_ctrl.vehicle import shipped_vehicles

    return name not in shipped_vehicles() or "/" in name or name.endswith(".xml")


def _resolve_vehicle(
    top: ScenarioFile, source: str, text: str, override: str | None
) -> tuple[ScenarioFile, Any]:
    """Load the vehicle; make the payload fraction and the rate loop's inertia numbers."""
    from quad_ctrl.tuning import QUADROTOR_RATE_INERTIA
    from quad_ctrl.vehicle import inspect_vehicle

    veh = top.vehicle
    src = Path(source)
    base = src.parent if source not in ("<string>", "<data>") and src.is_file() else None
    names = veh.names.model_dump(exclude_none=True) if veh.names is not None else None
    where = (
        f"--vehicle {override}"
        if override is not None
        else f"{_where(source, text, ('vehicle', 'model'))}: vehicle.model"
    )
    try:
        info = inspect_vehicle(veh.model, names, base_dir=base, mount=veh.mount)
    except ConfigError as exc:
        raise ConfigError.from_messages([f"{where}: {m}" for m in exc.messages]) from None
    plant = top.plant
    if plant.payload_mass_fraction is not None:
        plant = plant.model_copy(update={"payload_mass": plant.payload_mass_fraction * info.mass})
    if plant.payload_offset_unit == "arm":
        off = tuple(float(v * info.arm) for v in plant.payload_offset)
        plant = plant.model_copy(update={"payload_offset": off, "payload_offset_unit": "m"})
    rate = top.rate_loop
    if rate.inertia is None or rate.inertia == "vehicle":
        j = (
            QUADROTOR_RATE_INERTIA
            if rate.inertia is None and info.model == "quadrotor"
            else info.inertia
        )
        rate = rate.model_copy(update={"inertia": tuple(j)})
    return top.model_copy(update={"plant": plant, "rate_loop": rate}), info


def _plant_inertia(top: ScenarioFile, vinfo: Any) -> tuple[float, float, float]:
    from quad_ctrl.model import base_inertia

    if top.plant.inertia is not None:
        return tuple(top.plant.inertia)  # type: ignore[return-value]
    base = vinfo.inertia if vinfo is not None else base_inertia()
    a, b, c = (float(x * f) for x, f in zip(base, top.plant.scale3(), strict=True))
    return (a, b, c)


def _tune_controller(
    name: str,
    body: dict[str, Any],
    label: str,
    top: ScenarioFile | None,
    vinfo: Any,
    source: str,
    text: str,
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    from quad_ctrl.tuning import resolve_controller

    def where(key: str) -> str:
        return f"{_where(source, text, ('controllers', label, key))}: controllers.{label}.{key}"

    if top is None:
        return resolve_controller(name, body, None, None, 1.0, where)
    return resolve_controller(
        name,
        body,
        vinfo,
        _plant_inertia(top, vinfo) if vinfo is not None else None,
        top.control.period,
        where,
    )


def _relative_disturbance(
    kind: str, params: Any, i: int, vinfo: Any, source: str, text: str
) -> tuple[Any, dict[str, Any] | None]:
    from quad_ctrl.tuning import resolve_disturbance

    def where(key: str) -> str:
        return f"{_where(source, text, ('disturbances', key))}: disturbances[{i}].{key}"

    return resolve_disturbance(kind, params, vinfo, where)


def _check_plant(top: ScenarioFile, source: str, text: str, vinfo: Any = None) -> None:
    """The plant inertia must be a physical rigid body (MuJoCo refuses A + B < C)."""
    plant = top.plant
    j = _plant_inertia(top, vinfo)
    key = "plant.inertia" if plant.inertia is not None else "plant.inertia_scale"
    a, b, c = j
    if a + b < c or a + c < b or b + c < a:
        raise ConfigError(
            f"{_where(source, text, tuple(key.split('.')))}: {key}: the plant inertia "
            f"{[round(x, 9) for x in j]} kg m^2 is not a rigid body (needs Jx + Jy >= Jz and "
            "every other pairing; MuJoCo refuses it)"
        )


def _check_limits(top: ScenarioFile, source: str, text: str, vinfo: Any = None) -> None:
    """Bounds MuJoCo's compiler and the step cap impose (see quad_ctrl.resources)."""
    from quad_ctrl.resources import MJ_MINVAL, check_steps

    plant = top.plant
    j = _plant_inertia(top, vinfo)
    key = "plant.inertia" if plant.inertia is not None else "plant.inertia_scale"
    if min(j) < MJ_MINVAL:
        raise ConfigError(
            f"{_where(source, text, tuple(key.split('.')))}: {key}: plant inertia {list(j)} "
            f"kg m^2 has a component below MuJoCo's mjMINVAL = {MJ_MINVAL:g} kg m^2 (the "
            "compiler refuses it)"
        )
    n_ctrl = math.floor(top.duration / top.control.period + 1e-9)
    n_steps = n_ctrl * round(top.control.period / top.physics.timestep)
    check_steps(n_steps, _where(source, text, ("duration",)))


def _where(source: str, text: str, loc: tuple[str | int, ...]) -> str:
    line = find_line(text, loc)
    return f"{source}:{line}" if line else source


def load_scenario(path: str | Path, *, vehicle: str | None = None) -> Scenario:
    """Read and validate a scenario file (ConfigError on any problem, nothing else).

    Args:
        path: a scenario file, or the name of a shipped scenario (``"paper"``), resolved as the
            CLI does (:func:`quad_ctrl.paths.resolve_scenario`).
        vehicle: fly it on this vehicle instead of its ``[vehicle] model`` (a shipped name or
            a path relative to the working directory).
    """
    p = resolve_scenario(path)
    src = str(p)
    if not p.exists():
        hint = ""
        if p.suffix != ".toml" and "/" not in src:
            hint = f" (nor a shipped scenario: {', '.join(shipped_scenarios())})"
        raise ConfigError(f"{src}: scenario file not found{hint}")
    if p.is_dir():
        raise ConfigError(f"{src}: is a folder, not a scenario file")
    from quad_ctrl.resources import read_regular

    blob = read_regular(p, "scenario file", _MAX_BYTES)  # regular files only: no FIFO, /dev/zero
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{src}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    if not text.strip():
        raise ConfigError(f"{src}: scenario file is empty")
    return parse_scenario(text, src, vehicle=vehicle)
