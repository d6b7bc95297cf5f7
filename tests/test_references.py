"""References: analytic derivatives against finite differences and closed forms; the schema."""

import itertools
import math

import numpy as np
import pytest
from conftest import scenario_text

from quad_ctrl import parse_scenario
from quad_ctrl.errors import ConfigError
from quad_ctrl.references import (
    MINSNAP_PEAK_ACC,
    MINSNAP_PEAK_SPEED,
    AttitudeStepSpec,
    PositionStepSpec,
    minjerk,
    minsnap,
    reference_tracks,
    step_spec,
)
from quad_ctrl.rotations import euler_zyx_to_quat, quat_conj, quat_mul, quat_to_matrix

G = 9.81
DERIV = ("pos_ref_world", "vel_ref_world", "acc_ref_world", "jerk_ref_world", "snap_ref_world")


def _scenario(reference: str, mount="free", extra="") -> object:
    alt = "[altitude]\nz_ref = 1.0\n" if "attitude_" in reference else ""
    text = scenario_text(
        controllers="[controllers.hinf]\na = 0.1\nb = 0.2", duration=20.0, seed=0, period=0.002,
        mount=mount, actuation="rotors", sections=f"{alt}[reference]\n{reference}\n{extra}",
    )  # fmt: skip
    return parse_scenario(text)


CIRCLE = 'type = "circle"\ncenter = [-1.0, 0.0, 1.0]\nradius = 1.0\nperiod = 4.0\nramp_time = 2.0'
EIGHT = (
    'type = "figure_eight"\ncenter = [0.0, 0.0, 1.5]\nradius = 1.2\nperiod = 6.0\nramp_time = 3.0'
)
WAYPTS = (
    'type = "waypoints"\nwaypoints = [[1.0, 0.0, 1.0], [1.0, 2.0, 2.0], [0.0, 0.0, 1.0]]\n'
    "max_speed = 1.0\nmax_acc = 1.5\nt_start = 0.5"
)


def _fd_check(sc, t, h=1e-4):
    """Each derivative track equals the central difference of the one below it.

    Central differences err by h^2 / 6 times the third derivative; with h = 1e-4 and these
    trajectories (derivatives below ~100 in SI units) that is < 1e-6, far below a wrong factor.
    """
    plus, minus, mid = (reference_tracks(sc, t + d) for d in (h, -h, 0.0))
    for lo, hi in itertools.pairwise(DERIV):
        fd = (plus[lo] - minus[lo]) / (2 * h)
        np.testing.assert_allclose(fd, mid[hi], atol=2e-6, err_msg=f"d/dt {lo} != {hi}")
    return mid


def _away_from(t, breaks, h=1e-4):
    """Times more than 3 h from every break (where jerk or snap jumps: ramp ends, joints)."""
    return t[np.all(np.abs(t[:, None] - np.asarray(breaks)[None, :]) > 3 * h, axis=1)]


def _waypoint_joints():
    pts = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 2.0, 2.0], [0.0, 0.0, 1.0]])
    d = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    dur = np.maximum(MINSNAP_PEAK_SPEED * d / 1.0, np.sqrt(MINSNAP_PEAK_ACC * d / 1.5))
    return pts, 0.5 + np.concatenate([[0.0], np.cumsum(dur)])


@pytest.mark.parametrize(
    ("ref", "breaks"),
    [(CIRCLE, [0.0, 2.0]), (EIGHT, [0.0, 3.0]), (WAYPTS, list(_waypoint_joints()[1]))],
    ids=["circle", "figure_eight", "waypoints"],
)
def test_position_derivatives_equal_finite_differences(ref, breaks):
    sc = _scenario(ref)
    t = _away_from(np.linspace(0.0, 15.0, 1501) + 0.00377, breaks)
    mid = _fd_check(sc, t)
    assert np.max(np.abs(mid["snap_ref_world"])) > 1.0  # the check is not vacuous


def test_circle_closed_form_at_full_speed():
    sc = _scenario(CIRCLE)
    om = 2 * math.pi / 4.0
    t = np.linspace(2.0, 10.0, 401)  # after the 2 s ramp
    tr = reference_tracks(sc, t)
    rel = tr["pos_ref_world"] - [-1.0, 0.0, 1.0]
    np.testing.assert_allclose(np.linalg.norm(rel, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(tr["vel_ref_world"], axis=1), om, atol=1e-12)
    np.testing.assert_allclose(tr["acc_ref_world"], -(om**2) * rel, atol=1e-12)
    np.testing.assert_allclose(tr["jerk_ref_world"], -(om**2) * tr["vel_ref_world"], atol=1e-12)
    np.testing.assert_allclose(tr["snap_ref_world"], om**4 * rel, atol=1e-12)
    # the phase after the ramp is Omega (tau - T_r / 2): the lap lags a ramp-free one by T_r / 2
    phi = om * (t - 1.0)
    np.testing.assert_allclose(rel[:, 0], np.cos(phi), atol=1e-12)
    np.testing.assert_allclose(rel[:, 1], np.sin(phi), atol=1e-12)
    # the flat attitude tilts by atan(r Omega^2 / g) towards the centre, heading kept at 0
    r = quat_to_matrix(tr["quat_ref_wxyz"])
    tilt = np.arccos(r[:, 2, 2])
    np.testing.assert_allclose(tilt, math.atan(om**2 / G), atol=1e-12)
    b3_xy = r[:, :2, 2]
    np.testing.assert_allclose(np.sum(b3_xy * rel[:, :2], axis=1) < 0, True)
    # heading 0 held: b2 = unit(b3 x (1, 0, 0)) has no world x component, b1 . e_x > 0
    np.testing.assert_allclose(r[:, 0, 1], 0.0, atol=1e-12)
    assert np.all(r[:, 0, 0] > 0.9)
    # the thrust axis turns on a cone at Omega: the body rate has |b3'| = Omega sin(tilt)
    b3_rate = np.hypot(tr["omega_ref_body"][:, 0], tr["omega_ref_body"][:, 1])
    np.testing.assert_allclose(b3_rate, om * math.sin(math.atan(om**2 / G)), rtol=1e-9)


def test_ramp_starts_from_rest_and_reaches_full_speed():
    sc = _scenario(CIRCLE)
    tr = reference_tracks(sc, np.array([0.0, 1.0, 2.0, 3.0]))
    np.testing.assert_allclose(tr["pos_ref_world"][0], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(tr["vel_ref_world"][0], 0.0, atol=1e-15)
    np.testing.assert_allclose(tr["acc_ref_world"][0], 0.0, atol=1e-15)
    speed = np.linalg.norm(tr["vel_ref_world"], axis=1)
    om = 2 * math.pi / 4.0
    # smoothstep at the midpoint is 1/2; full speed from the end of the ramp on
    np.testing.assert_allclose(speed[1:], [0.5 * om, om, om], rtol=1e-12)


def test_figure_eight_is_the_lemniscate_of_gerono():
    sc = _scenario(EIGHT)
    t = np.linspace(3.0, 20.0, 500)
    tr = reference_tracks(sc, t)
    x, y = (tr["pos_ref_world"][:, :2] - [0.0, 0.0]).T
    a = 1.2
    # Gerono: x^4 = a^2 (x^2 - y^2)... in this orientation (x = a sin, y = a sin cos):
    # y^2 = x^2 (1 - x^2 / a^2)
    np.testing.assert_allclose(y**2, x**2 * (1 - x**2 / a**2), atol=1e-12)
    np.testing.assert_allclose(tr["pos_ref_world"][:, 2], 1.5)
    assert np.max(x) == pytest.approx(a, abs=1e-3) and np.max(y) == pytest.approx(a / 2, abs=1e-3)


def test_waypoints_rest_at_each_waypoint_with_the_stated_peaks():
    sc = _scenario(WAYPTS)
    pts, joints = _waypoint_joints()
    tr = reference_tracks(sc, joints)
    np.testing.assert_allclose(tr["pos_ref_world"], pts, atol=1e-12)
    np.testing.assert_allclose(tr["vel_ref_world"], 0.0, atol=1e-12)
    np.testing.assert_allclose(tr["acc_ref_world"], 0.0, atol=1e-12)
    t = np.linspace(0.0, joints[-1] + 1.0, 200001)
    tr = reference_tracks(sc, t)
    speed = np.linalg.norm(tr["vel_ref_world"], axis=1)
    acc = np.linalg.norm(tr["acc_ref_world"], axis=1)
    assert np.max(speed) <= 1.0 + 1e-9 and np.max(acc) <= 1.5 + 1e-6
    # each segment meets one of the two bounds (the longer duration wins)
    for j in range(3):
        seg = (t >= joints[j]) & (t < joints[j + 1])
        hit_v = abs(np.max(speed[seg]) - 1.0) < 1e-6
        hit_a = abs(np.max(acc[seg]) - 1.5) < 1e-4
        assert hit_v or hit_a
    np.testing.assert_allclose(
        tr["pos_ref_world"][t < 0.5] - np.array([0.0, 0.0, 1.0]), 0.0, atol=1e-15
    )


@pytest.mark.parametrize("profile", [minjerk, minsnap])
def test_smooth_profiles_derivatives_and_end_conditions(profile):
    x = np.linspace(0, 1, 200001)[1:-1]
    s = profile(x)
    h = 1e-6
    sp, sm = profile(x + h), profile(x - h)
    for k in range(4):  # each derivative is the central difference of the one below
        np.testing.assert_allclose((sp[k] - sm[k]) / (2 * h), s[k + 1], atol=1e-5)
    ends = profile(np.array([0.0, 1.0]))
    np.testing.assert_array_equal(ends[0], [0.0, 1.0])
    np.testing.assert_allclose(profile(np.array([1e-9, 1 - 1e-9]))[1], 0.0, atol=1e-12)


def test_minsnap_closed_form_peaks_and_rest_to_rest_jerk():
    x = np.linspace(0, 1, 2000001)
    s = minsnap(x)
    assert np.max(s[1]) == pytest.approx(MINSNAP_PEAK_SPEED, rel=1e-12)
    assert np.max(s[2]) == pytest.approx(MINSNAP_PEAK_ACC, rel=1e-9)
    # jerk is zero at both ends (a quintic's is 60): the body-rate reference does not jump
    np.testing.assert_allclose(minsnap(np.array([1e-9, 1 - 1e-9]))[3], 0.0, atol=1e-6)
    assert minjerk(np.array([1e-9]))[3][0] == pytest.approx(60.0)


def _omega_fd(q, h):
    """Body rate from central differences of quaternions: omega = 2 vec(conj(q) q')."""
    qd = (q[2:] - q[:-2]) / (2 * h)
    return 2 * quat_mul(quat_conj(q[1:-1]), qd)[:, 1:]


@pytest.mark.parametrize(
    "ref",
    [
        'type = "attitude_sinusoid"\naxis = [1.0, 1.0, 0.5]\namplitude = 0.3\nfrequency = 1.5\n'
        "euler_zyx = [0.4, 0.1, -0.2]\nt_start = 0.5",
        'type = "attitude_chirp"\naxis = [0.0, 1.0, 0.0]\namplitude = 0.2\nf0 = 0.5\nf1 = 4.0\n'
        "sweep_time = 3.0\nt_start = 1.0",
    ],
    ids=["sinusoid", "chirp"],
)
def test_attitude_reference_rates_equal_finite_differences(ref):
    sc = _scenario(ref)
    h = 1e-5
    t = np.arange(0.6, 6.0, h)[::1]
    t = np.sort(np.concatenate([t0 + np.array([-h, 0.0, h]) for t0 in np.linspace(1.2, 5.9, 300)]))
    tr = reference_tracks(sc, t)
    q = tr["quat_ref_wxyz"].reshape(-1, 3, 4)
    w = tr["omega_ref_body"].reshape(-1, 3, 3)
    for k in range(q.shape[0]):
        np.testing.assert_allclose(_omega_fd(q[k], h)[0], w[k, 1], atol=1e-7)
        np.testing.assert_allclose(
            (w[k, 2] - w[k, 0]) / (2 * h), tr["alpha_ref_body"].reshape(-1, 3, 3)[k, 1], atol=1e-4
        )


def test_attitude_sinusoid_closed_form():
    sc = _scenario('type = "attitude_sinusoid"\namplitude = 0.25\nfrequency = 2.0\nt_start = 1.0')
    t = np.linspace(0.0, 3.0, 3001)
    tr = reference_tracks(sc, t)
    theta = np.where(t >= 1.0, 0.25 * np.sin(2 * np.pi * 2.0 * (t - 1.0)), 0.0)
    # about body x: q = (cos(theta/2), sin(theta/2), 0, 0)
    np.testing.assert_allclose(tr["quat_ref_wxyz"][:, 0], np.cos(theta / 2), atol=1e-14)
    np.testing.assert_allclose(tr["quat_ref_wxyz"][:, 1], np.sin(theta / 2), atol=1e-14)
    assert np.max(tr["omega_ref_body"][:, 0]) == pytest.approx(0.25 * 4 * np.pi, rel=1e-12)
    # the position tracks hold the start (x, y) at the altitude-hold height
    np.testing.assert_allclose(tr["pos_ref_world"] - np.array([0.0, 0.0, 1.0]), 0.0, atol=1e-15)


def test_attitude_step_is_the_previous_reference_and_its_step():
    sc = _scenario('type = "attitude_step"\neuler_zyx = [0.0, 0.0, 0.2]\nt_step = 1.0')
    t = np.arange(1000) * 0.002
    tr = reference_tracks(sc, t)
    q1 = euler_zyx_to_quat([0.0, 0.0, 0.2])
    np.testing.assert_allclose(
        tr["quat_ref_wxyz"][t < 1.0 - 1e-9] - np.array([1.0, 0.0, 0.0, 0.0]), 0.0, atol=1e-15
    )
    np.testing.assert_allclose(tr["quat_ref_wxyz"][t >= 1.0], np.tile(q1, (500, 1)), atol=0)
    spec = step_spec(sc)
    assert isinstance(spec, AttitudeStepSpec)
    np.testing.assert_allclose(spec.axis_body, [1.0, 0.0, 0.0], atol=1e-15)
    assert spec.angle == pytest.approx(0.2, abs=1e-15) and spec.t_step == 1.0


def test_hover_and_position_step():
    sc = _scenario('type = "hover"\nyaw = 0.5')
    tr = reference_tracks(sc, np.arange(10) * 0.002, pos0_world=(0.3, -0.2, 1.1))
    np.testing.assert_allclose(tr["pos_ref_world"] - np.array([0.3, -0.2, 1.1]), 0.0, atol=1e-15)
    np.testing.assert_allclose(
        tr["quat_ref_wxyz"] - np.array([math.cos(0.25), 0, 0, math.sin(0.25)]), 0.0, atol=1e-15
    )
    sc = _scenario('type = "position_step"\nposition = [1.0, 0.0, 1.5]\nt_step = 0.01')
    tr = reference_tracks(sc, np.arange(10) * 0.002)
    np.testing.assert_allclose(tr["pos_ref_world"][:5] - np.array([0.0, 0.0, 1.0]), 0.0, atol=1e-15)
    np.testing.assert_allclose(tr["pos_ref_world"][5:] - np.array([1.0, 0.0, 1.5]), 0.0, atol=1e-15)
    spec = step_spec(sc)
    assert isinstance(spec, PositionStepSpec)
    np.testing.assert_allclose(spec.target_world - spec.start_world, [1.0, 0.0, 0.5])


@pytest.mark.parametrize(
    ("ref", "mount", "extra", "needle"),
    [
        ('type = "circle"\ncenter = [0.0, 0.0, 1.0]\nradius = 1.0', "free", "", "reference.period"),
        (
            'type = "circle"\ncenter = [0.0, 0.0, 1.0]\nradius = 1.0\nperiod = 2.0\nt_step = 1.0',
            "free",
            "",
            "reference.t_step: not a key of type = 'circle'",
        ),
        ('type = "hover"', "stand", "", "reference.type: 'hover' is a position reference"),
        ('type = "hover"', "free", "[altitude]\nz_ref = 1.0", "altitude: reference type 'hover'"),
        (
            'type = "attitude_step"',
            "free",
            "[position]\nbandwidth_xy = 1.0",
            "position: the position loop",
        ),
        (
            'type = "waypoints"\nwaypoints = [[1.0, 0.0, 1.0]]',
            "free",
            "",
            "give segment_times or max_speed",
        ),
        (
            'type = "waypoints"\nwaypoints = [[1.0, 0.0, 1.0]]\nsegment_times = [1.0, 2.0]',
            "free",
            "",
            "one per waypoint",
        ),
        (
            'type = "attitude_sinusoid"\namplitude = 0.1\nfrequency = 1.0\naxis = [0.0, 0.0, 0.0]',
            "free",
            "",
            "reference.axis: must not be the zero vector",
        ),
    ],
)
def test_schema_rejects_with_the_key(ref, mount, extra, needle):
    with pytest.raises(ConfigError, match=None) as ei:
        _scenario(ref, mount=mount, extra=extra)
    assert needle in str(ei.value)


def test_schema_accepts_position_gains_with_position_reference():
    sc = _scenario('type = "hover"', extra="[position]\nbandwidth_xy = 1.5\ntilt_max = 0.4")
    assert sc.file.position.bandwidth_xy == 1.5 and sc.file.altitude is None
