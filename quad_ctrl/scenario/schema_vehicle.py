"""Scenario tables of the vehicle and its hardware.

``[physics]``, ``[control]``, ``[vehicle]``, ``[plant]``, ``[initial]``, ``[rotors]``,
``[[faults]]``; ``[sensors]`` is :mod:`quad_ctrl.scenario.schema_sensors` (re-exported here).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import Field, SerializerFunctionWrapHandler, model_serializer, model_validator

from quad_ctrl.scenario.schema_common import NonNeg, Positive, Vec3, _Strict, omit_defaults
from quad_ctrl.scenario.schema_sensors import NOISE_SENSORS, Sensors  # noqa: F401 (re-exported)

#: the actuations whose command goes through the mixer: a collective thrust and body torque
#: mapped onto four actuators (the rotors, or a wrench-form file's thrust and three moments)
MIXER_ACTUATIONS = ("rotors", "wrench")


#: ``[rotors]`` keys that describe rotors (refused with ``actuation = "wrench"``)
ROTOR_KEYS = ("time_constant", "delay", "mixer")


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
    actuation: Literal["torque", "rotors", "wrench"] = Field(
        description="'torque': ideal body torque at the CoM; 'rotors': four thrust rotors + "
        "mixer; 'wrench': a file whose actuators are one body thrust and three body moments "
        "(Menagerie's Crazyflie 2 cf2.xml), each clipped to its ctrlrange"
    )
    collective_thrust: Positive | None = Field(
        default=None,
        description="collective thrust for 'rotors' and 'wrench' [N]; default: hover m g",
    )
    drag: Literal["vehicle", "mjcf_fluid", "off"] | None = Field(
        default=None,
        description="aerodynamic drag of free flight: 'vehicle' (the vehicle's declared linear "
        "drag F = R D R^T (v_air - v), custom numeric quad_ctrl_drag_coefficient), 'mjcf_fluid' "
        "(MuJoCo's fluid model of the file's <option> density/viscosity), 'off' (vacuum); "
        "default 'mjcf_fluid' for a file that sets a fluid, else 'vehicle' (vacuum when the "
        "file declares no drag); never both",
    )
    torque_limit: Annotated[float, Field(gt=0, le=1e4)] | None = Field(
        default=None,
        description="ideal-torque limit on each body axis for 'torque' (the applied torque "
        "is clamped to +-limit; rotors are limited by their thrust range); none: unlimited [N m]",
    )

    ground: bool = Field(
        default=False,
        description="free flight with rotors: a floor at z = 0, landing-gear contact and the "
        "ground effect on each rotor (Cheeseman-Bennett, quad_ctrl.sim.ground); off: no floor, "
        "no contact",
    )
    rotor_radius: Annotated[float, Field(gt=0, le=2)] | None = Field(
        default=None,
        description="rotor radius R of the ground effect and the battery's induced power [m]; "
        "default: the file's custom numeric quad_ctrl_rotor_radius, else the shipped "
        "vehicle's (its propeller discs)",
    )

    @model_validator(mode="after")
    def _torque_limit_needs_torque(self) -> Vehicle:
        if self.torque_limit is not None and self.actuation != "torque":
            raise ValueError(
                "@vehicle.torque_limit: applies to actuation = 'torque' (rotors are limited "
                "by their thrust range)"
            )
        if self.ground and self.mount != "free":
            raise ValueError(
                "@vehicle.ground: a floor needs mount = 'free' (the stand holds the vehicle "
                "at its pivot)"
            )
        if self.ground and self.actuation != "rotors":
            raise ValueError(
                "@vehicle.ground: the ground effect acts on rotors: needs actuation = 'rotors'"
            )
        return self

    @property
    def mixed(self) -> bool:
        """The command goes through the mixer (``actuation`` in :data:`MIXER_ACTUATIONS`)."""
        return self.actuation in MIXER_ACTUATIONS

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return omit_defaults(handler(self), self, ("ground", "rotor_radius"))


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


_Km = Annotated[float, Field(ge=-1e4, le=1e4)]
#: bound of each initial ZYX angle [rad]: every attitude has angles within [-pi, pi] (pitch
#: [-pi/2, pi/2]), so one turn either way leaves room for any way of writing one (a yaw of
#: 3 pi / 2) and refuses what no attitude means (1e308 rad, or degrees typed as radians > 360)
MAX_INITIAL_ANGLE = 2.0 * math.pi
_Angle = Annotated[float, Field(ge=-MAX_INITIAL_ANGLE, le=MAX_INITIAL_ANGLE)]
_Speed = Annotated[float, Field(ge=-100, le=100)]


class Initial(_Strict):
    """``[initial]``: initial attitude and rate; in free flight also position and velocity.

    ``position`` and ``velocity`` are those of the imu site (the point the position loop flies
    and the references describe), world frame; see :mod:`quad_ctrl.sim.initial`.
    """

    euler_zyx: tuple[_Angle, _Angle, _Angle] = Field(
        default=(0.0, 0.0, 0.0),
        description="[yaw, pitch, roll] ZYX angles (paper's eta) [rad], each within one turn "
        "(-2 pi to 2 pi)",
    )
    euler_rates_zyx: Vec3 | None = Field(
        default=None,
        description="[yaw, pitch, roll] rates (paper's eta-dot) [rad/s], converted by W(eta)",
    )
    omega_body: Vec3 | None = Field(
        default=None, description="body rate (x, y, z) [rad/s]; exclusive with euler_rates_zyx"
    )
    position: tuple[_Km, _Km, _Km] | None = Field(
        default=None,
        description="free flight: where the imu site starts (world); default: the position "
        "reference's start (circle: center + (radius, 0, 0); figure_eight: center; hover: its "
        "position), else the model's hover keyframe [m]",
    )
    velocity: tuple[_Speed, _Speed, _Speed] | None = Field(
        default=None,
        description="free flight: velocity of the imu site at t = 0 (world); "
        "default: at rest [m/s]",
    )

    @model_validator(mode="after")
    def _exclusive(self) -> Initial:
        if self.euler_rates_zyx is not None and self.omega_body is not None:
            raise ValueError(
                "@omega_body: give initial.euler_rates_zyx or initial.omega_body, not both"
            )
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
