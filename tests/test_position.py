"""The geometric position loop on a point mass whose attitude follows the reference exactly."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import scenario_text

from quad_ctrl import parse_scenario
from quad_ctrl.position.control import (
    O_ALPHA,
    O_OMEGA,
    O_QUAT,
    O_THRUST,
    OUT_LEN,
    altitude_control,
    position_control,
)
from quad_ctrl.position.flatness import flat_attitude, rotmat_to_quat
from quad_ctrl.position.gains import (
    G_KD_XY,
    G_KD_Z,
    G_KI_Z,
    G_KP_XY,
    G_KP_Z,
    altitude_gains,
    position_gains,
)
from quad_ctrl.references import reference_tracks
from quad_ctrl.rotations import euler_zyx_to_quat, quat_conj, quat_mul, quat_to_matrix
from quad_ctrl.scenario.schema_flight import Altitude, Position

M, G, DT = 0.74, 9.81, 0.002
HINF = "[controllers.hinf]\na = 0.1\nb = 0.2"  # the reference tracks need a controller
Z3 = np.zeros(3)


def _cfg(**kw):
    base = dict(
        bandwidth_xy=2.0, damping_xy=0.5, integral_xy=0.0,
        bandwidth_z=3.0, damping_z=1.0, integral_z=0.0,
        i_limit=4.0, tilt_max=0.8,
    )  # fmt: skip
    base.update(kw)
    return SimpleNamespace(**base)


def _fly(gains, tracks, p0, v0, *, mass_true=M, ff=True, force_world=Z3, yaw=None):
    """Point mass m_true p'' = T b3 - m_true g e3 + f; the attitude follows the loop's reference
    with one control step of delay (the thrust is projected on the attitude it had)."""
    n = tracks["pos_ref_world"].shape[0]
    p, v = np.array(p0, float), np.array(v0, float)
    q = np.array([1.0, 0.0, 0.0, 0.0])
    integ = np.zeros(3)
    out = np.empty(OUT_LEN)
    pos = np.empty((n, 3))
    zero = np.zeros((n, 3))
    acc, jerk, snap = (
        (tracks[k] if ff else zero) for k in ("acc_ref_world", "jerk_ref_world", "snap_ref_world")
    )
    for i in range(n):
        pos[i] = p
        psi = 0.0 if yaw is None else yaw[i]
        position_control(
            p, v, q, tracks["pos_ref_world"][i], tracks["vel_ref_world"][i], acc[i], jerk[i],
            snap[i], psi, 0.0, 0.0, M, G, gains, integ, DT, out,
        )  # fmt: skip
        q = out[O_QUAT : O_QUAT + 4].copy()
        a = (
            out[O_THRUST] * quat_to_matrix(q)[:, 2] / mass_true
            - [0, 0, G]
            + np.asarray(force_world, float) / mass_true
        )
        p = p + v * DT + 0.5 * a * DT * DT
        v = v + a * DT
    return pos


def _step_tracks(n, target):
    z = np.zeros((n, 3))
    tr = {
        k: z.copy() for k in ("vel_ref_world", "acc_ref_world", "jerk_ref_world", "snap_ref_world")
    }
    tr["pos_ref_world"] = np.tile(np.asarray(target, float), (n, 1))
    return tr


def test_gains_from_bandwidth_and_mass():
    g = position_gains(Position(), M)
    assert g[G_KP_XY] == pytest.approx(M * 4.0) and g[G_KD_XY] == pytest.approx(M * 4.0)
    assert g[G_KP_Z] == pytest.approx(M * 25.0) and g[G_KD_Z] == pytest.approx(M * 10.0)
    assert g[G_KI_Z] == pytest.approx(M * 20.0)
    a = altitude_gains(Altitude(), M)
    # the [altitude] defaults are the measured kp 25, kd 10, ki 20 (per unit mass)
    assert (a[G_KP_Z], a[G_KD_Z], a[G_KI_Z]) == pytest.approx((M * 25, M * 10, M * 20))
    assert (Altitude().kp, Altitude().kd, Altitude().ki) == pytest.approx((25.0, 10.0, 20.0))


@pytest.mark.parametrize("zeta", [0.3, 0.5, 0.7])
def test_position_step_has_the_stated_damping(zeta):
    gains = position_gains(_cfg(damping_xy=zeta), M)
    n = 4000
    pos = _fly(gains, _step_tracks(n, [1.0, 0.0, 1.0]), [0.0, 0.0, 1.0], Z3)
    over = np.max(pos[:, 0]) - 1.0
    assert over == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), abs=4e-3)
    # time of the peak pi / (omega_n sqrt(1 - zeta^2))
    t_peak = np.argmax(pos[:, 0]) * DT
    assert t_peak == pytest.approx(math.pi / (2.0 * math.sqrt(1 - zeta**2)), abs=0.02)
    # inside the decay envelope exp(-zeta wn t) / sqrt(1 - zeta^2) at the end; z held
    t_end = (n - 1) * DT
    assert abs(pos[-1, 0] - 1.0) < math.exp(-zeta * 2.0 * t_end) / math.sqrt(1 - zeta**2) + 1e-3
    assert np.max(np.abs(pos[:, 2] - 1.0)) < 0.02


def test_critically_damped_z_step_follows_the_closed_form():
    gains = position_gains(_cfg(), M)
    n = 2000
    pos = _fly(gains, _step_tracks(n, [0.0, 0.0, 1.5]), [0.0, 0.0, 1.0], Z3)
    t = np.arange(n) * DT
    wn = 3.0
    expect = 1.0 + 0.5 * (1 - (1 + wn * t) * np.exp(-wn * t))
    np.testing.assert_allclose(pos[:, 2], expect, atol=2e-3)
    assert np.max(pos[:, 2]) < 1.5 + 1e-4  # no overshoot at zeta = 1


def _circle_tracks(n, ramp=0.0):
    text = scenario_text(
        controllers=HINF, duration=20.0, seed=0, period=DT, mount="free", actuation="rotors",
        sections=(
            '[reference]\ntype = "circle"\ncenter = [-1.0, 0.0, 1.0]\nradius = 1.0\nperiod = 3.0\n'
            f"ramp_time = {ramp}"
        ),
    )  # fmt: skip
    return reference_tracks(parse_scenario(text), np.arange(n) * DT)


def test_feed_forward_tracks_a_circle_and_feedback_alone_lags():
    n = 4000
    tr = _circle_tracks(n)
    gains = position_gains(_cfg(damping_xy=0.9), M)
    on = _fly(gains, tr, tr["pos_ref_world"][0], tr["vel_ref_world"][0])
    err = np.linalg.norm(on - tr["pos_ref_world"], axis=1)
    assert np.max(err) < 2e-3  # only the one-step attitude delay and ZOH remain
    off = _fly(gains, tr, tr["pos_ref_world"][0], tr["vel_ref_world"][0], ff=False)
    err_off = np.linalg.norm(off - tr["pos_ref_world"], axis=1)
    # a PD loop on a circle at Omega lags by |1 / (1 - Omega^2 / wn^2 + ...)|: tens of cm here
    assert np.max(err_off[n // 2 :]) > 0.3
    # from a 0.3 m offset it converges to the circle (error -> 0)
    off0 = _fly(gains, tr, tr["pos_ref_world"][0] + [0.0, 0.3, 0.0], tr["vel_ref_world"][0])
    err0 = np.linalg.norm(off0 - tr["pos_ref_world"], axis=1)
    assert err0[0] == pytest.approx(0.3) and np.max(err0[-500:]) < 2e-3


def test_integral_removes_a_mass_error_and_its_clamp_bounds_it():
    n = 6000
    gains = position_gains(_cfg(integral_z=0.8, integral_xy=0.3), M)
    tr = _step_tracks(n, [0.0, 0.0, 1.0])
    heavy = _fly(gains, tr, [0.0, 0.0, 1.0], Z3, mass_true=M + 0.15, force_world=[0.2, 0, 0])
    assert abs(heavy[-1, 2] - 1.0) < 2e-3 and abs(heavy[-1, 0]) < 5e-3
    # the same, with an integral limit of 1 m/s^2 < the needed 0.15 g / 0.74 = 1.99 m/s^2
    gains = position_gains(_cfg(integral_z=0.8, i_limit=1.0), M)
    sag = _fly(gains, tr, [0.0, 0.0, 1.0], Z3, mass_true=M + 0.15)
    # steady state: kp e = 0.15 g - m i_limit (per unit nominal mass: wn^2 e)
    e_ss = (0.15 * G - M * 1.0) / (M * 9.0)
    assert 1.0 - sag[-1, 2] == pytest.approx(e_ss, rel=0.01)


def test_tilt_limit_caps_the_attitude_reference():
    gains = position_gains(_cfg(tilt_max=0.3), M)
    out = np.empty(OUT_LEN)
    lim = position_control(
        Z3, Z3, np.array([1.0, 0, 0, 0]), np.array([10.0, 0, 0]), Z3, Z3, Z3, Z3,
        0.0, 0.0, 0.0, M, G, gains, np.zeros(3), DT, out,
    )  # fmt: skip
    r = quat_to_matrix(out[O_QUAT : O_QUAT + 4])
    assert lim and math.acos(r[2, 2]) == pytest.approx(0.3, abs=1e-12)
    assert r[0, 2] > 0  # tilted towards +x
    # thrust is F . (R e3) with the measured attitude (here upright): the vertical part m g
    assert out[O_THRUST] == pytest.approx(M * G)


def test_reference_rates_equal_finite_differences_along_a_flat_trajectory():
    """Zero tracking error on a figure-eight with a varying heading: omega_ref and alpha_ref are
    the derivatives of the attitude the loop produces."""
    text = scenario_text(
        controllers=HINF, duration=20.0, seed=0, period=0.002, mount="free", actuation="rotors",
        sections=(
            '[reference]\ntype = "figure_eight"\ncenter = [0.0, 0.0, 1.0]\nradius = 1.5\n'
            "period = 4.0\nramp_time = 1.0"
        ),
    )  # fmt: skip
    sc = parse_scenario(text)
    gains = position_gains(_cfg(integral_xy=0.5, integral_z=0.5), M)
    h = 1e-5
    centres = np.linspace(1.3, 9.0, 120)
    t = (centres[:, None] + np.array([-h, 0.0, h])).ravel()
    tr = reference_tracks(sc, t)
    psi = 0.6 * np.sin(1.3 * t)
    dpsi = 0.6 * 1.3 * np.cos(1.3 * t)
    ddpsi = -0.6 * 1.69 * np.sin(1.3 * t)
    out = np.empty((t.size, OUT_LEN))
    for i in range(t.size):
        position_control(
            tr["pos_ref_world"][i], tr["vel_ref_world"][i], np.array([1.0, 0, 0, 0]),
            tr["pos_ref_world"][i], tr["vel_ref_world"][i], tr["acc_ref_world"][i],
            tr["jerk_ref_world"][i], tr["snap_ref_world"][i], psi[i], dpsi[i], ddpsi[i],
            M, G, gains, np.zeros(3), DT, out[i],
        )  # fmt: skip
    q = out[:, O_QUAT : O_QUAT + 4].reshape(-1, 3, 4)
    w = out[:, O_OMEGA : O_OMEGA + 3].reshape(-1, 3, 3)
    al = out[:, O_ALPHA : O_ALPHA + 3].reshape(-1, 3, 3)
    w_fd = 2 * quat_mul(quat_conj(q[:, 1]), (q[:, 2] - q[:, 0]) / (2 * h))[:, 1:]
    np.testing.assert_allclose(w_fd, w[:, 1], atol=1e-7)
    np.testing.assert_allclose((w[:, 2] - w[:, 0]) / (2 * h), al[:, 1], atol=1e-4)
    assert np.max(np.abs(w[:, 1])) > 0.5 and np.max(np.abs(al[:, 1])) > 0.5  # not vacuous
    # the heading psi: b1c = (cos psi, sin psi, 0) lies in the b1-b3 plane (b2 . b1c = 0)
    r = quat_to_matrix(q[:, 1])
    p1 = psi.reshape(-1, 3)[:, 1]
    np.testing.assert_allclose(r[:, 0, 1] * np.cos(p1) + r[:, 1, 1] * np.sin(p1), 0.0, atol=1e-12)
    # so b1c = (b1 . b1c) b1 + (b3 . b1c) b3 with b1 . b1c = +sqrt(1 - (b3 . b1c)^2)
    b1_c = r[:, 0, 0] * np.cos(p1) + r[:, 1, 0] * np.sin(p1)
    b3_c = r[:, 0, 2] * np.cos(p1) + r[:, 1, 2] * np.sin(p1)
    np.testing.assert_allclose(b1_c, np.sqrt(1 - b3_c**2), atol=1e-12)
    # and its thrust axis is the direction of a + g e3
    f = tr["acc_ref_world"].reshape(-1, 3, 3)[:, 1] + [0, 0, G]
    np.testing.assert_allclose(r[:, :, 2], f / np.linalg.norm(f, axis=1)[:, None], atol=1e-12)


def test_flat_attitude_of_hover_is_the_heading():
    q, w, a = np.empty(4), np.empty(3), np.empty(3)
    flat_attitude(np.array([0.0, 0.0, 7.0]), Z3, Z3, 0.7, 0.2, 0.0, q, w, a)
    np.testing.assert_allclose(q, euler_zyx_to_quat([0.7, 0.0, 0.0]), atol=1e-15)
    np.testing.assert_allclose(w, [0.0, 0.0, 0.2], atol=1e-15)
    np.testing.assert_allclose(a, 0.0, atol=1e-15)


def test_rotmat_to_quat_round_trip():
    rng = np.random.default_rng(3)
    qs = rng.normal(size=(500, 4))
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    qs[:, 0] = np.abs(qs[:, 0])
    out = np.empty(4)
    for qi in qs:
        rotmat_to_quat(quat_to_matrix(qi), out)
        np.testing.assert_allclose(out, qi, atol=1e-12)


def test_altitude_hold_is_the_z_row_with_tilt_compensation():
    gains = altitude_gains(Altitude(), M)
    integ = np.zeros(1)
    q = euler_zyx_to_quat([0.3, 0.2, -0.1])
    thrust = altitude_control(0.9, 0.05, q, 1.0, 0.0, 0.0, M, G, gains, integ, DT)
    cos_tilt = quat_to_matrix(q)[2, 2]
    # the loop's previous hold: T = m (g + kp ez + ki int - kd vz) / cos(tilt)
    expect = M * (G + 25 * 0.1 + 20 * 0.1 * DT - 10 * 0.05) / cos_tilt
    assert thrust == pytest.approx(expect, rel=1e-12) and integ[0] == pytest.approx(0.1 * DT)
    # and it is what position_control's z row gives (same gains, level attitude)
    pgains = position_gains(Position(), M)
    out = np.empty(OUT_LEN)
    level = np.array([1.0, 0, 0, 0])
    position_control(
        np.array([0.0, 0.0, 0.9]), np.array([0.0, 0.0, 0.05]), level, np.array([0.0, 0.0, 1.0]),
        Z3, Z3, Z3, Z3, 0.0, 0.0, 0.0, M, G, pgains, np.zeros(3), DT, out,
    )  # fmt: skip
    thrust_level = altitude_control(0.9, 0.05, level, 1.0, 0.0, 0.0, M, G, gains, np.zeros(1), DT)
    assert out[O_THRUST] == pytest.approx(thrust_level, rel=1e-12)
