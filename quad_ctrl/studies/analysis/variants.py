"""Scenario variants the analysis runs: a sinusoidal disturbance test, an initial attitude.

Every variant is built from the scenario's validated data (``Scenario.raw``), so it is checked
by the same schema as the file and runs through the same loop (``quad_ctrl.batch.run_many``).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quad_ctrl.references import START_POS_WORLD
from quad_ctrl.scenario import Scenario, scenario_from_data

__all__ = [
    "Probe",
    "analysis_notes",
    "gain_scenario",
    "initial_attitude_scenario",
    "probe_timing",
    "sensor_age",
    "windowed_sinusoid",
]

#: sensor keys zeroed for the L2-gain runs (noise and bias are not the disturbance input)
NOISE_KEYS = (
    "gyro_noise_std",
    "gyro_bias_std",
    "attitude_noise_std",
    "accel_noise_std",
    "gyro_noise_density",
    "attitude_noise_density",
    "accel_noise_density",
    "gyro_bias_random_walk",
    "accel_bias_std",
    "accel_bias_random_walk",
    "imu",  # a preset would fill the noise keys again
)


@dataclass(frozen=True)
class Probe:
    """One sinusoidal disturbance test of the L2-gain search.

    d_i(t) = amplitude |v_i| sin(pi t / T) sin(2 pi f t + phase0 + arg v_i) in the body frame,
    from rest, over the test's length T (a half-sine window, :func:`windowed_sinusoid`).

    Attributes:
        freq_hz: frequency f [Hz].
        amplitude: |d| peak along the direction [N m].
        direction: complex unit 3-vector v (x, y, z body axes).
        phase0: common phase [rad] (drawn at random: a sinusoid sampled at zero phase near the
            Nyquist frequency is nearly all zeros).
    """

    freq_hz: float
    amplitude: float
    direction: tuple[complex, complex, complex]
    phase0: float

    def vector(self) -> NDArray[np.complex128]:
        """The direction as a complex array (3,)."""
        return np.asarray(self.direction, dtype=np.complex128)


def probe_timing(
    freq_hz: float, period: float, cycles: float, t_min: float, t_max: float
) -> tuple[float, float]:
    """(frequency [Hz], run length [s]) of a sinusoid test near ``freq_hz``.

    The length is the first of t_min, 2 t_min, 4 t_min, ... (capped at t_max) that holds about
    ``cycles`` cycles, in whole control periods; the frequency is moved to the nearest whole
    number of cycles in that length (at least one), so that the sampled input's mean square is
    exactly half its squared amplitude. Few distinct lengths keep the tests in few batches.
    """
    t = t_min
    while t < t_max and t * freq_hz < cycles:
        t = min(2.0 * t, t_max)
    t = max(1, round(t / period)) * period
    nyq = 0.5 / period
    n_cyc = max(1, round(freq_hz * t))
    if n_cyc / t >= nyq:
        n_cyc = max(1, int(nyq * t - 1e-9))
    return n_cyc / t, t


def _base(sc: Scenario) -> dict[str, Any]:
    """The scenario's data as the analysis runs it: regulation about the identity.

    The ``[reference]`` goes, and with it what only a reference gives meaning to: the
    ``[acceptance]`` criteria (the analysis checks none of them) and, for a position
    reference, the position loop ``[position]`` (free flight then holds the start height
    with the ``[altitude]`` loop at its defaults). :func:`analysis_notes` says so.
    """
    raw = copy.deepcopy(sc.raw)
    raw.pop("reference", None)  # regulation about the identity
    raw.pop("acceptance", None)
    if _position_reference(sc):
        raw.pop("position", None)
        if sc.file.vehicle.mount == "free" and "altitude" not in raw:
            raw["altitude"] = {"z_ref": float(START_POS_WORLD[2])}
    return raw


def _position_reference(sc: Scenario) -> bool:
    from quad_ctrl.scenario.schema_flight import POSITION_REFERENCES

    return sc.file.reference.type in POSITION_REFERENCES


def analysis_notes(sc: Scenario) -> list[str]:
    """What of the scenario the analysis ignores, one sentence each (printed and in the JSON)."""
    notes = []
    ref = sc.file.reference
    if "reference" in sc.raw:
        notes.append(
            f"[reference] ({ref.type!r}) is not used: every analysis regulates about the "
            "identity attitude"
        )
    acc = sc.raw.get("acceptance") or {}
    if acc:
        notes.append(
            "[acceptance] is not checked by analyze (it applies to runs of the scenario): "
            f"ignored {', '.join(sorted(acc))}"
        )
    if _position_reference(sc):
        what = "the position loop [position] is not part of the analysis"
        if sc.file.vehicle.mount == "free" and "altitude" not in sc.raw:
            what += (
                f"; free flight holds the start height z_ref = {START_POS_WORLD[2]} m with the "
                "[altitude] loop at its defaults"
            )
        notes.append(what)
    return notes


def _at_rest(raw: dict[str, Any], euler_zyx: tuple[float, float, float]) -> None:
    ini = raw.setdefault("initial", {})
    ini.pop("euler_rates_zyx", None)
    ini["euler_zyx"] = [float(v) for v in euler_zyx]
    ini["omega_body"] = [0.0, 0.0, 0.0]


def gain_scenario(sc: Scenario, probe: Probe, duration: float) -> Scenario:
    """The scenario with only ``probe``'s disturbance, from rest at the identity.

    The scenario's own disturbances, faults and reference go, and sensor noise and bias are
    switched off (they are not the disturbance input of the L2 gain: with them z is nonzero at
    d = 0 and the ratio grows without bound as |d| -> 0). Delay, latency, rotor dynamics,
    mixer, estimator and plant stay as in the file.
    """
    raw = _base(sc)
    raw["duration"] = float(duration)
    _at_rest(raw, (0.0, 0.0, 0.0))
    raw.pop("faults", None)
    sens = raw.get("sensors")
    if isinstance(sens, dict):
        for k in NOISE_KEYS:
            sens.pop(k, None)
        sens.pop("gyro_bias", None)
        sens.pop("accel_bias", None)
    raw["disturbances"] = windowed_sinusoid(probe, duration)
    return scenario_from_data(raw, sc.source)


def windowed_sinusoid(probe: Probe, duration: float) -> list[dict[str, Any]]:
    """``[[disturbances]]`` entries of the probe under a half-sine window over ``duration``.

    d_i(t) = A |v_i| sin(pi t / T) sin(2 pi f t + psi_i), written as the sum of two sinusoids at
    f -+ 1 / (2 T): it starts and ends at zero, so the loop's start-up transient costs little
    (the measured gain approaches the frequency response's within about (tau / T)^2 rather than
    tau / T for a plain sinusoid, tau the loop's slowest time constant).
    """
    v = probe.vector()
    amp = [float(0.5 * probe.amplitude * abs(c)) for c in v]
    psi = [probe.phase0 + float(np.angle(c)) for c in v]
    w = 0.5 / duration
    return [
        {
            "type": "sinusoid",
            "frame": "body",
            "amplitude": amp,
            "frequency": float(probe.freq_hz + s * w),
            "phase": [float(math.remainder(p - s * math.pi / 2, 2 * math.pi)) for p in psi],
        }
        for s in (-1.0, 1.0)
    ]


def initial_attitude_scenario(sc: Scenario, euler_zyx: tuple[float, float, float]) -> Scenario:
    """The scenario from rest at attitude ``euler_zyx`` [rad] (yaw, pitch, roll), no reference.

    Disturbances, faults, noise and everything else stay as in the file.
    """
    raw = _base(sc)
    _at_rest(raw, euler_zyx)
    return scenario_from_data(raw, sc.source)


def sensor_age(sc: Scenario) -> int:
    """Age of the measurement the law gets [physics steps]: latency plus ``sensors.delay``.

    ``sensors.latency = "one_step"`` (the readings of the step just taken; the default before
    the key existed) is 1 step, ``"none"`` 0.
    """
    s = sc.file.sensors
    lat = getattr(s, "latency", "one_step")
    h = sc.file.physics.timestep
    return (1 if lat == "one_step" else 0) + round(s.delay / h)
