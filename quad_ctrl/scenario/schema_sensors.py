"""The ``[sensors]`` table: noise in Allan-variance terms, IMU presets, the attitude estimator.

The error model and the presets' sources are in :mod:`quad_ctrl.vehicle.imus`; the loop applies
them in :func:`quad_ctrl.sim.sensors.measure`.
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import Field, model_validator

from quad_ctrl.scenario.schema_common import NonNeg, Vec3, _Strict
from quad_ctrl.vehicle.imus import IMU_PRESETS

__all__ = ["IMU_KEYS", "NOISE_SENSORS", "Sensors"]

#: the sensors with white noise, each with ``<name>_noise_std`` and ``<name>_noise_density``
NOISE_SENSORS = ("gyro", "attitude", "accel", "pos", "vel")
#: the IMU error keys beyond white noise and the gyro's constant bias (off at their defaults)
IMU_KEYS = (
    "gyro_bias_random_walk",
    "accel_bias",
    "accel_bias_std",
    "accel_bias_random_walk",
    "gyro_scale_factor",
    "gyro_misalignment",
    "accel_scale_factor",
    "accel_misalignment",
)
_MAX_SCALE = 0.5  # |scale factor error| bound [-]
_MAX_MISALIGN = 0.1  # |misalignment| bound per axis [rad] (the model is first order in it)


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
        default=0.0,
        le=10,
        description="white gyro noise per axis per control-period sample [rad/s] (alias of "
        "gyro_noise_density: std = density / sqrt(control.period))",
    )
    gyro_noise_density: NonNeg | None = Field(
        default=None,
        le=10,
        description="white gyro noise density per axis [rad/s/sqrt(Hz)]; exclusive with "
        "gyro_noise_std",
    )
    gyro_bias: Vec3 = Field(default=(0.0, 0.0, 0.0), description="constant gyro bias [rad/s]")
    delay: NonNeg = Field(
        default=0.0, le=0.5, description="delay of gyro, accelerometer and attitude sensor [s]"
    )
    gyro_bias_std: NonNeg = Field(
        default=0.0, le=1, description="random constant gyro bias drawn per run [rad/s]"
    )
    attitude_noise_std: NonNeg = Field(
        default=0.0,
        le=1,
        description="attitude-sensor noise, rotation angle per axis per sample [rad] (alias "
        "of attitude_noise_density)",
    )
    attitude_noise_density: NonNeg | None = Field(
        default=None, le=1, description="attitude-sensor noise density per axis [rad/sqrt(Hz)]"
    )
    accel_noise_std: NonNeg = Field(
        default=0.0,
        le=50,
        description="accelerometer noise per axis per sample [m/s^2] (alias of "
        "accel_noise_density)",
    )
    accel_noise_density: NonNeg | None = Field(
        default=None, le=50, description="accelerometer noise density per axis [m/s^2/sqrt(Hz)]"
    )
    pos_noise_std: NonNeg = Field(
        default=0.0,
        le=10,
        description="white position-sensor noise per axis per sample [m] (alias of "
        "pos_noise_density)",
    )
    pos_noise_density: NonNeg | None = Field(
        default=None, le=10, description="position-sensor noise density per axis [m/sqrt(Hz)]"
    )
    vel_noise_std: NonNeg = Field(
        default=0.0,
        le=10,
        description="white velocity-sensor noise per axis per sample [m/s] (alias of "
        "vel_noise_density)",
    )
    vel_noise_density: NonNeg | None = Field(
        default=None,
        le=10,
        description="velocity-sensor noise density per axis [m/s/sqrt(Hz)]",
    )
    imu: Literal["none", "bmi088", "icm42688p"] = Field(
        default="none",
        description="IMU preset from its datasheet (docs/reference.md#imu-presets): fills the "
        "gyro and accelerometer noise densities, bias random walks and initial-bias draws; a "
        "key given explicitly wins",
    )
    gyro_bias_random_walk: NonNeg = Field(
        default=0.0,
        le=1,
        description="gyro bias random walk K per axis [rad/s^2/sqrt(Hz)] (Allan slope +1/2): "
        "the bias moves by K sqrt(control.period) per sample",
    )
    accel_bias: Vec3 = Field(
        default=(0.0, 0.0, 0.0), description="constant accelerometer bias [m/s^2]"
    )
    accel_bias_std: NonNeg = Field(
        default=0.0, le=10, description="random constant accelerometer bias drawn per run [m/s^2]"
    )
    accel_bias_random_walk: NonNeg = Field(
        default=0.0,
        le=10,
        description="accelerometer bias random walk per axis [m/s^3/sqrt(Hz)] (Allan slope +1/2)",
    )
    gyro_scale_factor: Vec3 = Field(
        default=(0.0, 0.0, 0.0),
        description="gyro scale-factor error per axis [-] (reading (1 + s) x; at most 0.5 in size)",
    )
    gyro_misalignment: Vec3 = Field(
        default=(0.0, 0.0, 0.0),
        description="gyro axis misalignment, a small rotation vector of its axes from the imu "
        "site's [rad] (reading (I - [theta]x) x, first order; each at most 0.1 in size)",
    )
    accel_scale_factor: Vec3 = Field(
        default=(0.0, 0.0, 0.0),
        description="accelerometer scale-factor error per axis [-] (at most 0.5 in size)",
    )
    accel_misalignment: Vec3 = Field(
        default=(0.0, 0.0, 0.0),
        description="accelerometer axis misalignment, small rotation vector [rad] (each at "
        "most 0.1 in size)",
    )
    estimator: Literal["none", "complementary", "mekf"] = Field(
        default="none",
        description="'none': the controller gets the (noisy) attitude sensor; 'complementary': a "
        "complementary filter of the gyro with accelerometer and attitude-sensor aids; 'mekf': "
        "a multiplicative extended Kalman filter with gyro-bias states, its noises from the "
        "sensor keys, the aids where k_acc, k_att > 0",
    )
    k_acc: NonNeg = Field(
        default=1.0, le=100, description="accelerometer tilt-aid gain [1/s] (0 in free flight)"
    )
    k_att: NonNeg = Field(default=0.5, le=100, description="attitude-sensor aid gain [1/s]")
    k_bias: NonNeg = Field(
        default=0.5,
        le=100,
        description="gyro-bias integral gain of the complementary filter (Mahony's k_I over "
        "the aid gains) [1/s]: b_hat' = -k_bias omega_c; 0: no bias estimate",
    )

    @model_validator(mode="before")
    @classmethod
    def _fill_preset(cls, data: Any) -> Any:
        """``imu = NAME``: the preset's keys where the table gives neither them nor an alias."""
        if not isinstance(data, dict):
            return data
        name = data.get("imu")
        if not isinstance(name, str) or name not in IMU_PRESETS:
            return data
        data = dict(data)
        for key, value in IMU_PRESETS[name].items():
            alias = key.replace("_noise_density", "_noise_std")
            if key not in data and alias not in data:
                data[key] = value
        return data

    @model_validator(mode="after")
    def _small_errors(self) -> Sensors:
        for sensor in ("gyro", "accel"):
            for kind, bound in (("scale_factor", _MAX_SCALE), ("misalignment", _MAX_MISALIGN)):
                key = f"{sensor}_{kind}"
                value = getattr(self, key)
                if any(abs(v) > bound for v in value):
                    raise ValueError(
                        f"@sensors.{key}: {list(value)}: each component must be within "
                        f"+-{bound} (the error model is first order)"
                    )
        return self

    def imu_errors(self) -> bool:
        """Whether any error of :data:`IMU_KEYS` is on (the loop's IMU path; else the plain one)."""
        return any(
            (any(v != 0.0 for v in val) if isinstance(val, tuple) else val > 0.0)
            for val in (getattr(self, key) for key in IMU_KEYS)
        )

    @model_validator(mode="after")
    def _one_noise_form(self) -> Sensors:
        for name in NOISE_SENSORS:
            if getattr(self, f"{name}_noise_density") is not None and (
                f"{name}_noise_std" in self.model_fields_set
            ):
                raise ValueError(
                    f"@sensors.{name}_noise_density: give sensors.{name}_noise_density or "
                    f"sensors.{name}_noise_std (its per-sample alias), not both"
                )
        return self

    def noise_std(self, name: str, period: float) -> float:
        """Per-sample white-noise std of sensor ``name`` sampled every ``period`` [s].

        sigma = density / sqrt(period) for a density given [unit/sqrt(Hz)] (white noise of
        one-sided density N sampled at 1/period: variance N^2 / period), else ``*_noise_std``.
        The loop draws noise once per control period, so ``period`` is ``control.period``.
        """
        density = getattr(self, f"{name}_noise_density")
        if density is None:
            return float(getattr(self, f"{name}_noise_std"))
        return float(density) / math.sqrt(period)
