"""What a vehicle's configuration draws from its scenario's seed, and its IMU error model.

Split from :mod:`quad_ctrl.sim.configure` (whose :func:`~quad_ctrl.sim.configure.
configure_vehicle` calls :func:`configure_seeded` in its place): everything else a vehicle's
configuration holds is the same for every seed, so an agent's new episode of the same scenario
with another seed copies that and runs only :func:`configure_seeded`
(:class:`quad_ctrl.sim.agents.AgentBatch`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from quad_ctrl.scenario import Scenario
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.mekf import MEKF_BIAS0_STD, MEKF_NV2_FLOOR, MEKF_RA_FLOOR, MEKF_RQ_FLOOR
from quad_ctrl.vehicle.imus import sensor_matrix

if TYPE_CHECKING:
    from quad_ctrl.sim.group import Group

__all__ = ["configure_imu", "configure_seeded"]


def configure_seeded(g: Group, k: int, sc: Scenario) -> None:
    """All of vehicle k's configuration that depends on the scenario's seed (the rest does not).

    The disturbances' draws, then the per-run gyro bias and the IMU model (its accelerometer
    bias), from the scenario's generator in file order; the sensor noise generator's state.
    """
    sf, s = sc.file, sc.file.sensors
    rng = np.random.default_rng(sf.seed)
    sc.disturbance_models(rng)  # the generator's draws (a plugin's error: named, refused)
    bias = np.asarray(s.gyro_bias, dtype=float)
    if s.gyro_bias_std > 0:
        bias = bias + rng.normal(0.0, s.gyro_bias_std, 3)
    g.vf[k, L.VF_GYRO_BIAS : L.VF_GYRO_BIAS + 3] = bias
    configure_imu(g, k, s, rng)
    g.rng[k] = np.uint64(sf.seed) ^ np.uint64(0x5DEECE66D)


def configure_imu(g: Group, k: int, s: Any, rng: np.random.Generator) -> None:
    """Vehicle k's IMU error model (:mod:`quad_ctrl.vehicle.imus`) from ``[sensors]`` ``s``.

    After the gyro bias's draw from the scenario's generator ``rng``, the accelerometer's
    (only when ``accel_bias_std`` > 0: a scenario without it draws what it drew before).
    """
    vi, vf, vs = g.vi[k], g.vf[k], g.vs[k]
    vi[L.VI_IMU] = 1 if s.imu_errors() else 0
    root_t = math.sqrt(g.period)  # random-walk step per sample: K sqrt(T)
    vf[L.VF_GYRO_RW] = s.gyro_bias_random_walk * root_t
    vf[L.VF_ACCEL_RW] = s.accel_bias_random_walk * root_t
    ab = np.asarray(s.accel_bias, dtype=float)
    if s.accel_bias_std > 0:
        ab = ab + rng.normal(0.0, s.accel_bias_std, 3)
    vf[L.VF_ACCEL_BIAS : L.VF_ACCEL_BIAS + 3] = ab
    vf[L.VF_GYRO_M : L.VF_GYRO_M + 9] = sensor_matrix(
        s.gyro_scale_factor, s.gyro_misalignment
    ).ravel()
    vf[L.VF_ACCEL_M : L.VF_ACCEL_M + 9] = sensor_matrix(
        s.accel_scale_factor, s.accel_misalignment
    ).ravel()
    vs[L.VS_GYRO_BIAS : L.VS_GYRO_BIAS + 3] = vf[L.VF_GYRO_BIAS : L.VF_GYRO_BIAS + 3]
    vs[L.VS_ACCEL_BIAS : L.VS_ACCEL_BIAS + 3] = ab
    if vf[L.VF_GYRO_RW] > 0.0 or vf[L.VF_ACCEL_RW] > 0.0:
        vi[L.VI_NOISE] = 1
    # the MEKF's noise model (quad_ctrl.sim.mekf): the same keys, per control period T
    t = g.period
    vf[L.VF_MEKF_NV2] = max(vf[L.VF_GYRO_STD] ** 2 * t, MEKF_NV2_FLOOR)
    vf[L.VF_MEKF_NU2] = s.gyro_bias_random_walk**2
    vf[L.VF_MEKF_RA] = max((vf[L.VF_ACCEL_STD] / vf[L.VF_G]) ** 2, MEKF_RA_FLOOR)
    vf[L.VF_MEKF_RQ] = max(vf[L.VF_ATT_STD] ** 2, MEKF_RQ_FLOOR)
    vf[L.VF_MEKF_P0Q] = max(vf[L.VF_ATT_STD] ** 2, MEKF_RQ_FLOOR)
    vf[L.VF_MEKF_P0B] = max(s.gyro_bias_std, MEKF_BIAS0_STD) ** 2
