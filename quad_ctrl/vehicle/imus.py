"""IMUs by their datasheets: the ``sensors.imu`` presets and the error model's shared algebra.

The error model of the loop's gyro and accelerometer (:func:`quad_ctrl.sim.sensors.measure`),
in Allan-variance terms (IEEE Std 952-1997, Annex C; El-Sheimy, Hou and Niu, IEEE Trans.
Instrum. Meas. 57(1), 2008), per axis, sampled every control period T:

    y_k = M x_k + b_k + (N / sqrt(T)) w_k,    b_{k+1} = b_k + K sqrt(T) v_k,
    M = I + diag(s) - [theta]_x,

x the true rate [rad/s] or specific force [m/s^2] in the imu site frame, w, v independent
standard normal draws, N the white-noise density (angle / velocity random walk, ARW / VRW), K
the bias random walk (rate / acceleration random walk), b_0 the initial bias (fixed plus a
per-run draw), s the scale-factor errors [-] and theta the axis misalignment, a small rotation
vector [rad] (the sensor axes turned by theta from the site's: first order in theta). Its
Allan variance is sigma^2(tau) = N^2 / tau + K^2 tau / 3 (slopes -1/2 and +1/2 on a log-log
Allan-deviation plot; sigma(1 s) = N, sigma(3 s) from the random walk alone = K).

Datasheets give N, an initial offset and (some) a bias-instability floor B (the flicker-noise
plateau, sigma = B sqrt(2 ln 2 / pi) = 0.664 B), never K. A preset's K is the one for which the
white-plus-random-walk Allan curve has its minimum on the datasheet's floor: the minimum of
N^2 / tau + K^2 tau / 3 is 2 N K / sqrt(3) at tau* = sqrt(3) N / K, so
K = sqrt(3) (0.664 B)^2 / (2 N) (:func:`bias_random_walk_from_instability`). Flicker noise
itself is not generated (no finite-state model has it exactly); where a datasheet gives no B
the preset has no bias random walk (K = 0).
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "ALLAN_FLICKER",
    "IMU_PRESETS",
    "IMU_SOURCES",
    "bias_random_walk_from_instability",
    "sensor_matrix",
]

#: Allan deviation of flicker noise per unit bias instability: sqrt(2 ln 2 / pi) [-]
ALLAN_FLICKER: Final = math.sqrt(2.0 * math.log(2.0) / math.pi)
_DEG: Final = math.pi / 180.0  # [rad / deg]
_G0: Final = 9.80665  # standard gravity [m/s^2] (datasheets' g)


def bias_random_walk_from_instability(bias_instability: float, noise_density: float) -> float:
    """K [unit/s/sqrt(Hz)] whose Allan minimum with white noise N sits on the floor 0.664 B.

    K = sqrt(3) (0.664 B)^2 / (2 N) (module docstring); 0 if B = 0 or N = 0.
    """
    if bias_instability <= 0.0 or noise_density <= 0.0:
        return 0.0
    return math.sqrt(3.0) * (ALLAN_FLICKER * bias_instability) ** 2 / (2.0 * noise_density)


def sensor_matrix(scale_factor: tuple[float, ...], misalignment: tuple[float, ...]) -> NDArray:
    """M = I + diag(s) - [theta]_x (3 x 3): reading = M x for a true vector x (first order).

    ``scale_factor`` s [-] per axis, ``misalignment`` theta [rad]: the sensor's axes are the
    site's turned by the rotation vector theta, so a vector reads R(theta)^T x ~ (I - [theta]_x) x.
    """
    s = np.asarray(scale_factor, dtype=float)
    t = np.asarray(misalignment, dtype=float)
    skew = np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])
    return np.eye(3) + np.diag(s) - skew


def _preset(
    gyro_n_dps: float,
    gyro_b_dph: float,
    gyro_off_dps: float,
    accel_n_ug: float,
    accel_off_mg: float,
) -> dict[str, float]:
    """The ``[sensors]`` keys of a datasheet's figures (in the datasheet's own units)."""
    n_g = gyro_n_dps * _DEG  # [rad/s/sqrt(Hz)]
    b_g = gyro_b_dph * _DEG / 3600.0  # [rad/s]
    return {
        "gyro_noise_density": n_g,
        "gyro_bias_random_walk": bias_random_walk_from_instability(b_g, n_g),
        "gyro_bias_std": gyro_off_dps * _DEG,
        "accel_noise_density": accel_n_ug * 1e-6 * _G0,
        "accel_bias_random_walk": 0.0,  # neither datasheet gives an accelerometer B
        "accel_bias_std": accel_off_mg * 1e-3 * _G0,
    }


#: each preset's datasheet and the figures its keys come from (README, docs/reference.md)
IMU_SOURCES: Final = {
    "bmi088": (
        "Bosch Sensortec BMI088 data sheet, BST-BMI088-DS001 (revision 1.4, September 2018), "
        "section 1 (specification): gyroscope output noise density 0.014 deg/s/sqrt(Hz), bias "
        "stability 2 deg/h, zero-rate offset +-1 deg/s (typical); accelerometer output noise "
        "density 175 ug/sqrt(Hz) (+-3 g range), zero-g offset +-20 mg (typical). No "
        "accelerometer bias-instability figure."
    ),
    "icm42688p": (
        "TDK InvenSense ICM-42688-P datasheet, DS-000347 (revision 1.7): gyroscope rate noise "
        "spectral density 0.0028 deg/s/sqrt(Hz), initial zero-rate output tolerance +-0.5 "
        "deg/s (board level); accelerometer noise spectral density 70 ug/sqrt(Hz) (low-noise "
        "mode), initial zero-g output tolerance +-20 mg (board level). No bias-instability "
        "figure for either sensor: the preset has no bias random walk."
    ),
}

#: ``sensors.imu`` presets: the keys they fill (explicit keys win). The typical offsets are
#: taken as the standard deviation of the per-run initial bias draw (``*_bias_std``); scale
#: factor and misalignment are left at zero (datasheets give tolerances, not a unit's values).
IMU_PRESETS: Final = {
    "bmi088": _preset(0.014, 2.0, 1.0, 175.0, 20.0),
    "icm42688p": _preset(0.0028, 0.0, 0.5, 70.0, 20.0),
}
