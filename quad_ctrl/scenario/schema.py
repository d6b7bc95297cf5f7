"""The scenario file's top level (:class:`ScenarioFile`) and its checking tables.

Here: ``[acceptance]``, ``[limits]``, ``[metrics]``; the other tables are in
:mod:`~quad_ctrl.scenario.schema_vehicle` and :mod:`~quad_ctrl.scenario.schema_flight`.
"""

from __future__ import annotations

import math
from typing import Any

from pydantic import Field, SerializerFunctionWrapHandler, model_serializer, model_validator

from quad_ctrl.resources import MAX_PHYSICS_STEPS
from quad_ctrl.scenario.schema_battery import Battery
from quad_ctrl.scenario.schema_common import (
    FOLDER_NAME,
    NonNeg,
    Positive,
    _Strict,
    omit_defaults,
)
from quad_ctrl.scenario.schema_flight import (
    POSITION_REFERENCES,
    Altitude,
    Position,
    RateLoop,
    Reference,
)
from quad_ctrl.scenario.schema_vehicle import (
    ROTOR_KEYS,
    Control,
    Fault,
    Initial,
    Physics,
    Plant,
    Rotors,
    Sensors,
    Vehicle,
)
from quad_ctrl.timesteps import whole_steps_error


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
    max_settling_time: Positive | None = Field(
        default=None,
        description="limit on settling_time, counted from the settling event (a step's t_step, "
        "a disturbance's t_start, t = 0 for an initial condition) [s]",
    )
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
        default=None,
        description="limit on the RMS attitude error to the reference's nominal attitude "
        "(position references: its flat attitude) [rad]",
    )
    max_tracking_rms_att_cmd: Positive | None = Field(
        default=None,
        description="limit on the RMS attitude error to the attitude reference given to the "
        "law (position references: the position loop's command) [rad]",
    )
    max_tracking_rms_pos: Positive | None = Field(
        default=None, description="RMS position error to the reference limit [m]"
    )
    max_position_peak_error: Positive | None = Field(
        default=None, description="peak |p - p_ref| limit [m]"
    )
    max_position_settling_time: Positive | None = Field(
        default=None, description="position_settling_time limit of a position step [s]"
    )
    max_position_overshoot: NonNeg | None = Field(
        default=None, description="position_overshoot limit of a position step (a fraction) [-]"
    )
    max_position_rise_time: Positive | None = Field(
        default=None, description="10-90 % position_rise_time limit of a position step [s]"
    )
    max_touchdown_speed: Positive | None = Field(
        default=None,
        description="limit on touchdown_speed, the descent speed at the first floor contact "
        "after take-off ([vehicle] ground) [m/s]",
    )

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return omit_defaults(handler(self), self, ("max_touchdown_speed",))


class Limits(_Strict):
    """``[limits]``: the health envelope."""

    omega_max: Positive = Field(
        default=100.0, description="body-rate magnitude that ends a run as out_of_envelope [rad/s]"
    )


class MetricsCfg(_Strict):
    """``[metrics]``: metric settings."""

    settling_band: Positive = Field(
        default=0.02,
        le=math.pi,
        description="absolute attitude-error band of settling_time without an attitude step "
        "(regulation, trajectories, position steps) [rad]",
    )
    settling_band_fraction: Positive = Field(
        default=0.02,
        lt=1.0,
        description="band of a step's settling time as a fraction of the step: attitude "
        "step (settling_time, times the step angle), position step (position_settling_time, "
        "times the step distance) [-]",
    )


class ScenarioFile(_Strict):
    """The top level of a scenario file (controller and disturbance tables validated apart)."""

    name: str | None = Field(
        default=None,
        min_length=1,
        max_length=64,
        pattern=FOLDER_NAME,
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
    battery: Battery | None = Field(
        default=None,
        description="[battery]: a LiPo pack whose loaded voltage caps each rotor's thrust "
        "(actuation = 'rotors'); none: an ideal supply",
    )

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return omit_defaults(handler(self), self, ("battery",))

    @model_validator(mode="after")
    def _timing(self) -> ScenarioFile:
        ratio = self.control.period / self.physics.timestep
        if not math.isfinite(ratio):  # h so small that the step count overflows: h's fault
            raise ValueError(
                f"@physics.timestep: {self.physics.timestep!r} s is too small: duration / "
                f"physics.timestep = {self.duration / self.physics.timestep:.3g} physics steps "
                f"(control.period / physics.timestep overflows float64), over the maximum of "
                f"{MAX_PHYSICS_STEPS:.0e} per run; lengthen physics.timestep"
            )
        if not math.isfinite(ratio) or abs(ratio - round(ratio)) > 1e-9 * ratio or ratio < 0.5:
            raise ValueError(
                f"@control.period: {self.control.period} s is not a whole multiple of "
                f"physics.timestep = {self.physics.timestep} s"
            )
        for key, value in (
            ("rotors.delay", self.rotors.delay),
            ("sensors.delay", self.sensors.delay),
        ):
            msg = whole_steps_error(value, self.physics.timestep)
            if msg is not None:
                raise ValueError(f"@{key}: {msg}")
        if self.duration < self.control.period:
            raise ValueError(
                f"@duration: {self.duration} s is shorter than "
                f"control.period = {self.control.period} s"
            )
        for key in ("position", "velocity"):
            if getattr(self.initial, key) is not None and self.vehicle.mount != "free":
                raise ValueError(
                    f"@initial.{key}: applies to free flight (vehicle.mount = 'free'); on the "
                    f"stand the pivot is fixed (mount is {self.vehicle.mount!r})"
                )
        if self.faults and self.vehicle.actuation != "rotors":
            raise ValueError(
                "@faults: rotor faults need actuation = 'rotors' (actuation is "
                f"{self.vehicle.actuation!r}"
                + (
                    "; a wrench-form vehicle has no rotors)"
                    if self.vehicle.actuation == "wrench"
                    else ")"
                )
            )
        if self.vehicle.actuation == "wrench":
            for key in ROTOR_KEYS:
                if key in self.rotors.model_fields_set:
                    raise ValueError(
                        f"@rotors.{key}: describes rotors (motor lag, command delay, rotor "
                        f"mixer); actuation = 'wrench' drives a body thrust and three moments "
                        f"directly (got {getattr(self.rotors, key)!r}): remove it"
                    )
        if self.battery is not None and self.vehicle.actuation != "rotors":
            raise ValueError("@battery: the battery feeds rotors: needs actuation = 'rotors'")
        if self.vehicle.rotor_radius is not None and not (
            self.vehicle.ground or self.battery is not None
        ):
            raise ValueError(
                "@vehicle.rotor_radius: applies with ground = true or a [battery] (it sets "
                "the ground effect's and the induced power's rotor size)"
            )
        for f in self.faults:
            if f.t >= self.duration:
                raise ValueError(
                    f"@faults: fault at t = {f.t} s is after duration = {self.duration} s"
                )
        if self.altitude is not None and (self.vehicle.mount != "free" or not self.vehicle.mixed):
            raise ValueError(
                "@altitude: the altitude hold needs mount = 'free' and actuation = 'rotors' "
                "or 'wrench'"
            )
        flies_position = self.reference.type in POSITION_REFERENCES
        if flies_position and (self.vehicle.mount != "free" or not self.vehicle.mixed):
            raise ValueError(
                f"@reference.type: {self.reference.type!r} is a position reference; it needs "
                "mount = 'free' and actuation = 'rotors' or 'wrench'"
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
        for key in (
            "max_position_settling_time",
            "max_position_overshoot",
            "max_position_rise_time",
        ):
            if getattr(acc, key) is not None and ref.type != "position_step":
                raise ValueError(
                    f"@acceptance.{key}: needs a position_step reference; reference.type is "
                    f"{ref.type!r}"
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
            and self.vehicle.mixed
            and self.altitude is None
            and not flies_position
        ):
            raise ValueError(
                "@altitude: free flight through rotors with an attitude reference needs an "
                "[altitude] table (altitude hold)"
            )
        if self.vehicle.collective_thrust is not None and not self.vehicle.mixed:
            raise ValueError(
                "@vehicle.collective_thrust: applies only to actuation = 'rotors' or 'wrench' "
                f"(got {self.vehicle.collective_thrust})"
            )
        return self
