"""Run metrics from the recorded control-step arrays (rad, s, N m)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quad_ctrl.rotations import geodesic_angle, quat_conj, quat_mul, quat_to_matrix, vee_y

__all__ = ["Metrics", "compute_metrics"]

F64 = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Metrics:
    """Metrics of one run; integrals are sums over control steps times the period.

    Attributes:
        iae: integral of |e| dt [rad s], e the geodesic attitude error.
        ise: integral of e^2 dt [rad^2 s].
        itae: integral of t |e| dt [rad s^2].
        peak_error: max e [rad].
        settling_time: first time after which e stays inside ``settling_band`` [s]
            (None if it never does).
        settling_band: the band [rad].
        peak_torque: max |u| of the applied body torque [N m].
        control_energy: integral of |u|^2 dt [N^2 m^2 s].
        observer_rms: RMS of |d - dhat| [N m] (None without an observer).
        l2_ratio: ||z||_2 / ||d||_2 with z = [Y; omega; u] [-] (None if d = 0). The paper's
            runs start away from rest, so this is not the zero-state gain of eq. (6).
        final_error: e at the last control step [rad].
        time_saturated: time the mixer could not meet the request [s] (None for ideal torque).
        saturation_counts: control steps each rotor sat on a limit (None for ideal torque).
    """

    iae: float
    ise: float
    itae: float
    peak_error: float
    settling_time: float | None
    settling_band: float
    peak_torque: float
    control_energy: float
    observer_rms: float | None
    l2_ratio: float | None
    final_error: float
    time_saturated: float | None = None
    saturation_counts: list[int] | None = None

    def to_json(self) -> dict[str, Any]:
        """Plain dict (None for missing values)."""
        return asdict(self)


def compute_metrics(
    *,
    t: F64,
    quat_wxyz: F64,
    omega_body: F64,
    torque_body: F64,
    dist_body: F64,
    dhat_body: F64 | None,
    dt: float,
    settling_band: float,
    quat_ref_wxyz: F64 | None = None,
    saturated: NDArray[np.bool_] | None = None,
    saturation_counts: NDArray[np.int64] | None = None,
    **_: Any,
) -> Metrics:
    """Metrics of one run from its control-step arrays (see :class:`Metrics`)."""
    if t.size == 0:
        nan = float("nan")
        return Metrics(nan, nan, nan, nan, None, settling_band, nan, nan, None, None, nan)  # empty
    e = geodesic_angle(quat_wxyz, quat_ref_wxyz)
    u2 = np.sum(torque_body**2, axis=1)
    outside = np.nonzero(e > settling_band)[0]
    if outside.size == 0:
        settling: float | None = float(t[0])
    elif outside[-1] + 1 < e.size:
        settling = float(t[outside[-1] + 1])
    else:
        settling = None
    obs = None
    if dhat_body is not None:
        obs = float(np.sqrt(np.mean(np.sum((dist_body - dhat_body) ** 2, axis=1))))
    q_err = quat_wxyz if quat_ref_wxyz is None else quat_mul(quat_conj(quat_ref_wxyz), quat_wxyz)
    y = vee_y(quat_to_matrix(q_err))
    z2 = np.sum(y**2, axis=1) + np.sum(omega_body**2, axis=1) + u2
    d2 = float(np.sum(dist_body**2) * dt)
    l2 = float(np.sqrt(np.sum(z2) * dt / d2)) if d2 > 0 else None
    return Metrics(
        iae=float(np.sum(e) * dt),
        ise=float(np.sum(e**2) * dt),
        itae=float(np.sum(t * e) * dt),
        peak_error=float(np.max(e)),
        settling_time=settling,
        settling_band=float(settling_band),
        peak_torque=float(np.sqrt(np.max(u2))),
        control_energy=float(np.sum(u2) * dt),
        observer_rms=obs,
        l2_ratio=l2,
        final_error=float(e[-1]),
        time_saturated=None if saturated is None else float(np.sum(saturated) * dt),
        saturation_counts=None
        if saturation_counts is None
        else [int(c) for c in saturation_counts],
    )
