"""Run metrics from the recorded control-step arrays (rad, s, N m)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quad_ctrl.rotations import geodesic_angle, quat_conj, quat_mul, quat_to_matrix, vee_y

__all__ = [
    "CONDITIONAL_METRICS",
    "AttitudeStepSpec",
    "Metrics",
    "PositionStepSpec",
    "attitude_step_progress",
    "compute_metrics",
    "overshoot",
    "overshoot_of_progress",
    "position_peak_error",
    "position_step_progress",
    "quat_to_rotvec",
    "rise_time",
    "settling_time_after",
    "touchdown_speed",
    "tracking_rms_att",
    "tracking_rms_pos",
]

F64 = NDArray[np.float64]


#: metrics that summary.json holds only for runs that measure them (``touchdown_speed``: runs
#: with a floor, ``[vehicle] ground = true``)
CONDITIONAL_METRICS = ("touchdown_speed",)


@dataclass(frozen=True)
class AttitudeStepSpec:
    """An attitude step: the reference goes from ``quat_before`` to ``quat_after`` at ``t_step``.

    Attributes:
        t_step: step time [s].
        quat_before: (4,) reference before the step (w, x, y, z).
        quat_after: (4,) reference after it, ``quat_before * exp(angle axis_body / 2)``.
        axis_body: (3,) unit axis of the step rotation, in the body frame of ``quat_before``.
        angle: step angle [rad] (> 0).
    """

    t_step: float
    quat_before: F64
    quat_after: F64
    axis_body: F64
    angle: float


@dataclass(frozen=True)
class PositionStepSpec:
    """A position step from ``start_world`` to ``target_world`` [m] at ``t_step`` [s]."""

    t_step: float
    start_world: F64
    target_world: F64


def quat_to_rotvec(q_wxyz: F64) -> F64:
    """Rotation vector (..., 3) [rad] of unit quaternions, angle in [0, pi]."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    ang = 2.0 * np.arctan2(s, q[..., :1])
    # angle / sin(angle / 2) -> 2 as the angle -> 0
    scale = np.where(s > 1e-12, ang / np.where(s > 1e-12, s, 1.0), 2.0)
    return v * scale


def attitude_step_progress(
    quat_wxyz: F64, quat_ref_wxyz: F64, step_axis: F64, step_angle: float
) -> F64:
    """Fraction (N,) of an attitude step made: 0 at the pre-step reference, 1 on the target.

    The rotation from the pre-step reference ``q_before = q_ref * exp(-angle n / 2)`` to the
    body, projected onto the step's axis n and divided by the step angle:
    ``n . log(conj(q_before) q) / angle``.

    Args:
        quat_wxyz: (N, 4) body attitude.
        quat_ref_wxyz: (4,) or (N, 4) the reference after the step.
        step_axis: (3,) step axis in the body frame of the pre-step reference.
        step_angle: step angle [rad] (> 0).
    """
    n = np.asarray(step_axis, dtype=np.float64)
    n = n / np.linalg.norm(n)
    half = -0.5 * step_angle
    back = np.concatenate([[np.cos(half)], np.sin(half) * n])
    q_before = quat_mul(np.asarray(quat_ref_wxyz, dtype=np.float64), back)
    rv = quat_to_rotvec(quat_mul(quat_conj(q_before), np.asarray(quat_wxyz, dtype=np.float64)))
    return rv @ n / step_angle


def position_step_progress(pos_world: F64, start_world: F64, target_world: F64) -> F64:
    """Fraction (N,) of a position step made: (p - p0) . d / |d|^2 with d = target - p0."""
    d = np.asarray(target_world, dtype=np.float64) - np.asarray(start_world, dtype=np.float64)
    return (np.asarray(pos_world, dtype=np.float64) - start_world) @ d / float(d @ d)


def overshoot_of_progress(progress: F64) -> float:
    """Overshoot [-] of a step response given as progress (1 = target): max(0, max - 1)."""
    return max(0.0, float(np.max(progress)) - 1.0) if progress.size else float("nan")


def overshoot(quat_wxyz: F64, quat_ref_wxyz: F64, step_axis: F64, step_angle: float) -> float:
    """Overshoot of an attitude step (a fraction; 0.18 = 18 %), from the samples after it.

    The error rotation from the pre-step reference is projected onto the step's axis, divided
    by the step angle, 1 is subtracted and the result floored at 0
    (:func:`attitude_step_progress`). For motion about the step axis this equals
    ``n . log(conj(q_ref) q) / angle``, the error beyond the target.

    Args:
        quat_wxyz: (N, 4) attitude from the step time on.
        quat_ref_wxyz: (4,) or (N, 4) the post-step reference.
        step_axis: (3,) step axis (body frame of the pre-step reference).
        step_angle: step angle [rad] (> 0).
    """
    return overshoot_of_progress(
        attitude_step_progress(quat_wxyz, quat_ref_wxyz, step_axis, step_angle)
    )


def rise_time(t: F64, progress: F64, lo: float = 0.1, hi: float = 0.9) -> float | None:
    """10-90 % rise time [s]: from the first crossing of ``lo`` to the first of ``hi`` after it.

    Crossing times are interpolated linearly between samples. None if ``hi`` is never reached.
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(progress, dtype=np.float64)

    def crossing(level: float, start: int) -> float | None:
        idx = np.nonzero(y[start:] >= level)[0]
        if idx.size == 0:
            return None
        k = start + int(idx[0])
        if k == 0 or y[k - 1] >= level:
            return float(t[k])
        f = (level - y[k - 1]) / (y[k] - y[k - 1])
        return float(t[k - 1] + f * (t[k] - t[k - 1]))

    t_lo = crossing(lo, 0)
    if t_lo is None:
        return None
    t_hi = crossing(hi, int(np.searchsorted(t, t_lo)))
    return None if t_hi is None else t_hi - t_lo


def tracking_rms_att(quat_wxyz: F64, quat_ref_wxyz: F64 | None) -> float:
    """RMS [rad] of the geodesic attitude error to the reference (identity if None)."""
    e = geodesic_angle(quat_wxyz, quat_ref_wxyz)
    return float(np.sqrt(np.mean(e**2)))


def tracking_rms_pos(pos_world: F64, pos_ref_world: F64) -> float:
    """RMS [m] of the position error |p - p_ref|."""
    d = np.asarray(pos_world, dtype=np.float64) - pos_ref_world
    return float(np.sqrt(np.mean(np.sum(d**2, axis=-1))))


def position_peak_error(pos_world: F64, pos_ref_world: F64) -> float:
    """Peak [m] of the position error |p - p_ref|."""
    d = np.asarray(pos_world, dtype=np.float64) - pos_ref_world
    return float(np.max(np.linalg.norm(d, axis=-1)))


@dataclass(frozen=True, slots=True)
class Metrics:
    """Metrics of one run; integrals are sums over control steps times the period.

    Attributes:
        iae: integral of |e| dt [rad s], e the geodesic attitude error.
        ise: integral of e^2 dt [rad^2 s].
        itae: integral of t |e| dt [rad s^2].
        peak_error: max e [rad].
        settling_time: time from the settling event (``settling_event_time``) until e enters
            ``settling_band`` and stays inside it to the end of the run [s] (None if e is
            outside at the last control step, or the run ended before the event);
            :mod:`quad_ctrl.settling` states the rule.
        settling_band: the band actually used [rad] (a fraction of the step angle for an
            attitude step, else ``metrics.settling_band``).
        peak_torque: max |u| of the applied body torque [N m].
        control_energy: integral of |u|^2 dt [N^2 m^2 s].
        observer_rms: RMS of |d - dhat| [N m] (None without an observer).
        l2_ratio: ||z||_2 / ||d||_2 with z = [Y; omega; u] [-] (None if d = 0). The paper's
            runs start away from rest, so this is not the zero-state gain of eq. (6).
        final_error: e at the last control step [rad].
        time_saturated: time the mixer could not meet the request [s] (None for ideal torque).
        saturation_counts: control steps each rotor sat on a limit (None for ideal torque).
        overshoot: overshoot of a step reference, a fraction [-] (None without a step).
        rise_time: 10-90 % rise time of a step reference [s] (None without a step, or if
            90 % is never reached).
        tracking_rms_att: RMS geodesic attitude error to the reference's nominal attitude
            [rad]: for position references the flat attitude of the reference trajectory
            (thrust along a_ref + g e3, heading yaw_ref); for attitude references the reference
            itself (then equal to ``tracking_rms_att_cmd``).
        tracking_rms_pos: RMS |p - p_ref| [m] (None without a position reference).
        position_peak_error: peak |p - p_ref| [m] (None without a position reference).
        settling_band_kind: ``"fraction_of_step"`` or ``"absolute"``.
        settling_band_fraction: the fraction of the step [-] (None for an absolute band).
        settling_event_time: time settling_time counts from [s]; settling_event: what it is
            (``attitude_step``, ``position_step``, ``initial_condition``, ``disturbance``,
            ``fault``, ``start``).
        tracking_rms_att_cmd: RMS geodesic attitude error to the attitude reference given to
            the law [rad] (position references: the position loop's command).
        position_settling_time: position step: time from ``t_step`` until |p - p_ref| enters
            ``position_settling_band`` and stays inside it [s] (None without a position step
            or if it never does).
        position_settling_band: fraction x step distance [m] (None without a position step).
        position_overshoot, position_rise_time: position step: overshoot [-] and 10-90 % rise
            time [s] of the progress (p - p0) . d / |d|^2 (equal to ``overshoot`` and
            ``rise_time``, which are the step's whatever its kind).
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
    overshoot: float | None = None
    rise_time: float | None = None
    tracking_rms_att: float | None = None
    tracking_rms_pos: float | None = None
    position_peak_error: float | None = None
    settling_band_kind: str | None = None
    settling_band_fraction: float | None = None
    settling_event_time: float | None = None
    settling_event: str | None = None
    tracking_rms_att_cmd: float | None = None
    position_settling_time: float | None = None
    position_settling_band: float | None = None
    position_overshoot: float | None = None
    position_rise_time: float | None = None
    touchdown_speed: float | None = None

    def to_json(self) -> dict[str, Any]:
        """Plain dict (None for missing values; :data:`CONDITIONAL_METRICS` only when measured)."""
        d = asdict(self)
        for key in CONDITIONAL_METRICS:  # ground runs only: earlier outputs stay identical
            if d[key] is None:
                del d[key]
        return d


def touchdown_speed(gear_low_z: F64, vel_z: F64, clearance: float = 0.01) -> float | None:
    """Descent speed [m/s] at the first floor contact after take-off (None: no such contact).

    Rows are control steps; ``gear_low_z`` [m] the lowest landing-gear point's height above the
    floor, ``vel_z`` [m/s] the body's vertical velocity (world). Airborne from the first row
    with ``gear_low_z > clearance`` [m]; the touchdown is the first later row with
    ``gear_low_z <= 0``, and the speed there max(0, -vel_z) (:mod:`quad_ctrl.sim.ground`).
    """
    up = np.flatnonzero(np.asarray(gear_low_z) > clearance)
    if up.size == 0:
        return None
    down = np.flatnonzero(np.asarray(gear_low_z)[up[0] + 1 :] <= 0.0)
    if down.size == 0:
        return None
    return max(0.0, -float(vel_z[up[0] + 1 + down[0]]))


def settling_time_after(t: F64, err: F64, band: float, t_event: float) -> float | None:
    """Settling time [s]: from ``t_event`` until ``err`` enters ``band`` and stays inside.

    Only samples at or after the event count: 0 if none of them is outside the band, None if
    the last one is (or there is none), else the time of the sample after the last one outside
    minus ``t_event``.
    """
    after = np.nonzero(t >= t_event - 1e-12)[0]
    if after.size == 0:
        return None
    outside = after[err[after] > band]
    if outside.size == 0:
        return 0.0
    if outside[-1] + 1 < err.size:
        return float(t[outside[-1] + 1]) - t_event
    return None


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
    pos_world: F64 | None = None,
    pos_ref_world: F64 | None = None,
    step: AttitudeStepSpec | PositionStepSpec | None = None,
    settling: Any = None,
    quat_nom_wxyz: F64 | None = None,
    **_: Any,
) -> Metrics:
    """Metrics of one run from its control-step arrays (see :class:`Metrics`).

    ``pos_ref_world`` (with ``pos_world``) enables the position metrics; ``step`` the overshoot
    and rise time, measured on the samples from ``step.t_step`` on. ``settling`` (a
    :class:`quad_ctrl.settling.SettlingRule`) gives the settling band and event (default: the
    absolute ``settling_band`` from t = 0); ``quat_nom_wxyz`` the nominal attitude of
    ``tracking_rms_att`` (default: ``quat_ref_wxyz``).
    """
    if settling is not None:
        settling_band = settling.band
    t_event = 0.0 if settling is None else float(settling.event_time)
    if t.size == 0:
        nan = float("nan")
        return Metrics(nan, nan, nan, nan, None, settling_band, nan, nan, None, None, nan)  # empty
    e = geodesic_angle(quat_wxyz, quat_ref_wxyz)
    e_nom = e if quat_nom_wxyz is None else geodesic_angle(quat_wxyz, quat_nom_wxyz)
    u2 = np.sum(torque_body**2, axis=1)
    settling_t = settling_time_after(t, e, settling_band, t_event)
    obs = None
    if dhat_body is not None:
        obs = float(np.sqrt(np.mean(np.sum((dist_body - dhat_body) ** 2, axis=1))))
    q_err = quat_wxyz if quat_ref_wxyz is None else quat_mul(quat_conj(quat_ref_wxyz), quat_wxyz)
    y = vee_y(quat_to_matrix(q_err))
    z2 = np.sum(y**2, axis=1) + np.sum(omega_body**2, axis=1) + u2
    d2 = float(np.sum(dist_body**2) * dt)
    l2 = float(np.sqrt(np.sum(z2) * dt / d2)) if d2 > 0 else None
    over: float | None = None
    rise: float | None = None
    if step is not None:
        after = t >= step.t_step - 1e-12
        if np.any(after):
            if isinstance(step, AttitudeStepSpec):
                prog = attitude_step_progress(
                    quat_wxyz[after], step.quat_after, step.axis_body, step.angle
                )
            elif pos_world is not None:
                prog = position_step_progress(pos_world[after], step.start_world, step.target_world)
            else:
                prog = None
            if prog is not None:
                over = overshoot_of_progress(prog)
                rise = rise_time(t[after], prog)
    has_pos = pos_world is not None and pos_ref_world is not None
    pos_step = isinstance(step, PositionStepSpec) and has_pos
    pos_band = None if settling is None else settling.position_band
    pos_settle = None
    if pos_step and pos_band is not None:
        ep = np.linalg.norm(np.asarray(pos_world) - pos_ref_world, axis=-1)
        pos_settle = settling_time_after(t, ep, pos_band, step.t_step)
    return Metrics(
        iae=float(np.sum(e) * dt),
        ise=float(np.sum(e**2) * dt),
        itae=float(np.sum(t * e) * dt),
        peak_error=float(np.max(e)),
        settling_time=settling_t,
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
        overshoot=over,
        rise_time=rise,
        tracking_rms_att=float(np.sqrt(np.mean(e_nom**2))),
        tracking_rms_pos=tracking_rms_pos(pos_world, pos_ref_world) if has_pos else None,
        position_peak_error=position_peak_error(pos_world, pos_ref_world) if has_pos else None,
        settling_band_kind=None if settling is None else settling.band_kind,
        settling_band_fraction=None if settling is None else settling.band_fraction,
        settling_event_time=t_event,
        settling_event=None if settling is None else settling.event,
        tracking_rms_att_cmd=float(np.sqrt(np.mean(e**2))),
        position_settling_time=pos_settle,
        position_settling_band=pos_band if pos_step else None,
        position_overshoot=over if pos_step else None,
        position_rise_time=rise if pos_step else None,
    )
