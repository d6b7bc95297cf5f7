"""Every run metric with its unit and formula: ``quad-ctrl list --json`` (``metrics``) and docs.

Notation: rows k = 0..N-1 are the control steps, t_k = k dt; e_k the geodesic attitude error
to the attitude reference the law was given; u the applied body torque; d the true disturbance
(body frame); p the imu site's position and p_ref its reference. The settling choice (event
t_0 and band) is :mod:`quad_ctrl.settling`'s.
"""

from __future__ import annotations

__all__ = ["METRIC_DEFINITIONS"]

_SETTLE = (
    "t_s - t_0, t_0 = settling_event_time (a step's t_step; else t = 0 for a start away from "
    "rest; else the earliest disturbance t_start or fault t; else 0) and t_s the first control "
    "step from which e_k <= settling_band for every k with t_k >= t_0 up to the end (0 if no "
    "such step is outside; null if the last one is)"
)

#: name, unit and definition of every key of ``runs.<label>.metrics`` in summary.json
METRIC_DEFINITIONS: list[dict[str, str]] = [
    {"name": "iae", "unit": "rad s", "definition": "sum_k e_k dt"},
    {"name": "ise", "unit": "rad^2 s", "definition": "sum_k e_k^2 dt"},
    {"name": "itae", "unit": "rad s^2", "definition": "sum_k t_k e_k dt"},
    {"name": "peak_error", "unit": "rad", "definition": "max_k e_k"},
    {"name": "settling_time", "unit": "s", "definition": _SETTLE},
    {
        "name": "settling_band",
        "unit": "rad",
        "definition": "the band settling_time used: settling_band_fraction x step angle for an "
        "attitude step, else metrics.settling_band",
    },
    {
        "name": "settling_band_kind",
        "unit": "-",
        "definition": "'fraction_of_step' (attitude step) or 'absolute' (metrics.settling_band)",
    },
    {
        "name": "settling_band_fraction",
        "unit": "-",
        "definition": "metrics.settling_band_fraction when the band is a fraction of the step "
        "(default 0.02, the textbook 2 %), else null",
    },
    {"name": "settling_event_time", "unit": "s", "definition": "t_0 of settling_time"},
    {
        "name": "settling_event",
        "unit": "-",
        "definition": "what happens at t_0: attitude_step, position_step, initial_condition, "
        "disturbance, fault or start",
    },
    {"name": "peak_torque", "unit": "N m", "definition": "max_k |u_k|"},
    {"name": "control_energy", "unit": "N^2 m^2 s", "definition": "sum_k |u_k|^2 dt"},
    {
        "name": "observer_rms",
        "unit": "N m",
        "definition": "sqrt(mean_k |d_k - dhat_k|^2) (null without an observer)",
    },
    {
        "name": "l2_ratio",
        "unit": "-",
        "definition": "sqrt(sum_k |z_k|^2 / sum_k |d_k|^2), z = [Y; omega; u] (null if d = 0; "
        "not the zero-state gain)",
    },
    {"name": "final_error", "unit": "rad", "definition": "e_{N-1}, at the last control step"},
    {
        "name": "time_saturated",
        "unit": "s",
        "definition": "dt x number of control steps with a saturated mixer (rotors only)",
    },
    {
        "name": "saturation_counts",
        "unit": "-",
        "definition": "control steps each rotor sat on a limit (rotors only)",
    },
    {
        "name": "overshoot",
        "unit": "-",
        "definition": "step references: max(0, max_{t_k >= t_step} s_k - 1), s_k the progress "
        "(attitude: n . log(conj(q_before) q_k) / angle; position: (p_k - p0) . d / |d|^2)",
    },
    {
        "name": "rise_time",
        "unit": "s",
        "definition": "step references: t_90 - t_10, t_x the first time s reaches x (linear "
        "between control steps; t_90 the first after t_10), null if s never reaches 0.9",
    },
    {
        "name": "tracking_rms_att",
        "unit": "rad",
        "definition": "sqrt(mean_k e_nom,k^2), e_nom the geodesic error to the reference's "
        "nominal attitude: position references its flat attitude (thrust axis along "
        "a_ref + g e3, heading yaw_ref), attitude references the reference itself (then equal "
        "to tracking_rms_att_cmd)",
    },
    {
        "name": "tracking_rms_att_cmd",
        "unit": "rad",
        "definition": "sqrt(mean_k e_k^2): to the attitude reference given to the law (position "
        "references: the position loop's command)",
    },
    {
        "name": "tracking_rms_pos",
        "unit": "m",
        "definition": "sqrt(mean_k |p_k - p_ref,k|^2) (position references)",
    },
    {
        "name": "position_peak_error",
        "unit": "m",
        "definition": "max_k |p_k - p_ref,k| (position references)",
    },
    {
        "name": "position_settling_time",
        "unit": "s",
        "definition": "position step: as settling_time on |p_k - p_ref,k| with t_0 = t_step and "
        "band position_settling_band",
    },
    {
        "name": "position_settling_band",
        "unit": "m",
        "definition": "position step: settling_band_fraction x |target - start|",
    },
    {
        "name": "position_overshoot",
        "unit": "-",
        "definition": "position step: overshoot of s = (p - p0) . d / |d|^2 (= overshoot)",
    },
    {
        "name": "position_rise_time",
        "unit": "s",
        "definition": "position step: 10-90 % rise time of s (= rise_time)",
    },
    {
        "name": "touchdown_speed",
        "unit": "m/s",
        "definition": "[vehicle] ground only: max(0, -v_z) of the body at the first control step "
        "whose lowest landing-gear point is at or below the floor (z <= 0), after the first "
        "step it was more than 0.01 m above it (take-off); absent if no such contact",
    },
]
