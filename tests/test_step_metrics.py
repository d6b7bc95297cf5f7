"""Step and tracking metrics on synthetic responses with known closed forms; their criteria."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import scenario_text

from quad_ctrl import parse_scenario
from quad_ctrl.errors import ConfigError
from quad_ctrl.metrics import (
    AttitudeStepSpec,
    PositionStepSpec,
    attitude_step_progress,
    compute_metrics,
    overshoot,
    position_peak_error,
    position_step_progress,
    quat_to_rotvec,
    rise_time,
    tracking_rms_att,
    tracking_rms_pos,
)
from quad_ctrl.rotations import euler_zyx_to_quat, quat_mul
from quad_ctrl.studies.acceptance import evaluate


def _second_order(t, zeta, wn=10.0):
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2)."""
    wd = wn * math.sqrt(1 - zeta**2)
    return 1 - np.exp(-zeta * wn * t) * (
        np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)
    )


def _crossing(level, zeta, wn=10.0):
    """First time the closed-form response reaches ``level`` (bisection before the peak)."""
    lo, hi = 0.0, math.pi / (wn * math.sqrt(1 - zeta**2))
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _second_order(np.array(mid), zeta, wn) < level else (lo, mid)
    return 0.5 * (lo + hi)


def _exp_axis(axis, angle):
    n = np.asarray(axis, float) / np.linalg.norm(axis)
    angle = np.atleast_1d(angle)
    return np.concatenate([np.cos(angle / 2)[:, None], np.sin(angle / 2)[:, None] * n], axis=1)


Q_BEFORE = euler_zyx_to_quat([0.7, -0.2, 0.3])  # a tilted, yawed pre-step reference
AXIS = np.array([0.3, -1.0, 0.5]) / np.linalg.norm([0.3, -1.0, 0.5])
ANGLE = 0.35


@pytest.mark.parametrize("zeta", [0.2, 0.48, 0.7])
def test_attitude_overshoot_and_rise_time_of_a_second_order_step(zeta):
    t = np.arange(0.0, 2.0, 1e-4)
    theta = ANGLE * _second_order(t, zeta)
    q = quat_mul(np.broadcast_to(Q_BEFORE, (t.size, 4)), _exp_axis(AXIS, theta))
    q_after = quat_mul(Q_BEFORE, _exp_axis(AXIS, ANGLE)[0])
    prog = attitude_step_progress(q, q_after, AXIS, ANGLE)
    np.testing.assert_allclose(prog, theta / ANGLE, atol=1e-12)
    expect = math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert overshoot(q, q_after, AXIS, ANGLE) == pytest.approx(expect, abs=1e-6)
    tr = _crossing(0.9, zeta) - _crossing(0.1, zeta)
    assert rise_time(t, prog) == pytest.approx(tr, abs=1e-6)


def test_overshoot_ignores_motion_off_the_step_axis_and_floors_at_zero():
    t = np.linspace(0, 1, 1001)
    q_after = quat_mul(Q_BEFORE, _exp_axis(AXIS, ANGLE)[0])
    # on target, then a wobble about an axis orthogonal to the step's
    ortho = np.cross(AXIS, [1.0, 0.0, 0.0])
    q = quat_mul(np.broadcast_to(q_after, (t.size, 4)), _exp_axis(ortho, 0.05 * np.sin(20 * t)))
    assert overshoot(q, q_after, AXIS, ANGLE) < 1e-3
    # an overdamped approach never overshoots: 0, not negative
    theta = ANGLE * (1 - np.exp(-5 * t))
    q = quat_mul(np.broadcast_to(Q_BEFORE, (t.size, 4)), _exp_axis(AXIS, theta))
    assert overshoot(q, q_after, AXIS, ANGLE) == 0.0


def test_rise_time_none_when_never_reaching_90_percent():
    t = np.linspace(0, 1, 101)
    assert rise_time(t, 0.8 * (1 - np.exp(-10 * t))) is None
    # first-order response: t90 - t10 = ln(9) / a exactly
    t = np.linspace(0, 2, 200001)
    assert rise_time(t, 1 - np.exp(-4 * t)) == pytest.approx(math.log(9) / 4, abs=1e-8)


def test_position_metrics():
    t = np.linspace(0, 3, 3001)
    start, target = np.array([0.0, 0.0, 1.0]), np.array([1.0, 2.0, 1.0])
    y = _second_order(t, 0.5, wn=4.0)
    pos = start + y[:, None] * (target - start)
    np.testing.assert_allclose(position_step_progress(pos, start, target), y, atol=1e-12)
    ref = np.tile(target, (t.size, 1))
    d = np.linalg.norm(pos - ref, axis=1)
    assert tracking_rms_pos(pos, ref) == pytest.approx(float(np.sqrt(np.mean(d**2))), rel=1e-12)
    assert position_peak_error(pos, ref) == pytest.approx(math.sqrt(5.0), rel=1e-12)
    q = _exp_axis([0, 0, 1], 0.1 * np.ones(t.size))
    assert tracking_rms_att(q, None) == pytest.approx(0.1, rel=1e-12)


def test_quat_to_rotvec_both_signs():
    v = np.array([0.2, -0.5, 1.1])
    q = _exp_axis(v, np.linalg.norm(v))[0]
    np.testing.assert_allclose(quat_to_rotvec(q), v, atol=1e-14)
    np.testing.assert_allclose(quat_to_rotvec(-q), v, atol=1e-14)
    np.testing.assert_allclose(quat_to_rotvec(np.array([1.0, 0, 0, 0])), 0.0, atol=0)


def _metrics(t, quat, **kw):
    n = t.size
    return compute_metrics(
        t=t, quat_wxyz=quat, omega_body=np.zeros((n, 3)), torque_body=np.zeros((n, 3)),
        dist_body=np.zeros((n, 3)), dhat_body=None, dt=float(t[1] - t[0]), settling_band=0.02, **kw,
    )  # fmt: skip


def test_compute_metrics_fills_the_new_fields_only_when_they_apply():
    t = np.arange(0.0, 3.0, 0.002)
    theta = np.where(t >= 1.0, ANGLE * _second_order(np.maximum(t - 1.0, 0.0), 0.48), 0.0)
    q = quat_mul(np.broadcast_to(Q_BEFORE, (t.size, 4)), _exp_axis(AXIS, theta))
    q_after = quat_mul(Q_BEFORE, _exp_axis(AXIS, ANGLE)[0])
    qref = np.where((t >= 1.0)[:, None], q_after, Q_BEFORE)
    spec = AttitudeStepSpec(1.0, Q_BEFORE, q_after, AXIS, ANGLE)
    m = _metrics(t, q, quat_ref_wxyz=qref, step=spec)
    assert m.overshoot == pytest.approx(
        math.exp(-math.pi * 0.48 / math.sqrt(1 - 0.48**2)), abs=1e-3
    )
    assert m.rise_time == pytest.approx(_crossing(0.9, 0.48) - _crossing(0.1, 0.48), abs=2e-4)
    assert m.tracking_rms_att > 0 and m.tracking_rms_pos is None and m.position_peak_error is None
    plain = _metrics(t, q, quat_ref_wxyz=qref)
    assert plain.overshoot is None and plain.rise_time is None
    pos = np.zeros((t.size, 3))
    pos[:, 0] = np.where(t >= 1.0, _second_order(np.maximum(t - 1.0, 0.0), 0.3, 4.0), 0.0)
    pstep = PositionStepSpec(1.0, np.zeros(3), np.array([1.0, 0.0, 0.0]))
    pref = np.where((t >= 1.0)[:, None], [1.0, 0.0, 0.0], 0.0)
    m = _metrics(t, q, quat_ref_wxyz=qref, pos_world=pos, pos_ref_world=pref, step=pstep)
    assert m.overshoot == pytest.approx(math.exp(-math.pi * 0.3 / math.sqrt(1 - 0.09)), abs=1e-3)
    assert m.position_peak_error == pytest.approx(1.0)
    assert set(m.to_json()) >= {"overshoot", "rise_time", "tracking_rms_att", "tracking_rms_pos"}


STEP_TOML = scenario_text(
    controllers="[controllers.hinf]\na = 0.1\nb = 0.2",
    duration=3.0, seed=0, period=0.002,
    sections=(
        "[reference]\neuler_zyx = [0.0, 0.0, 0.35]\nt_step = 1.0\n"
        "[acceptance]\nmax_overshoot = 0.1\nmax_rise_time = 0.5"
    ),
)  # fmt: skip


def test_an_18_percent_overshoot_fails_a_10_percent_limit():
    sc = parse_scenario(STEP_TOML)
    t = np.arange(0.0, 3.0, 0.002)
    axis = np.array([1.0, 0.0, 0.0])
    q1 = euler_zyx_to_quat([0.0, 0.0, 0.35])
    spec = AttitudeStepSpec(1.0, np.array([1.0, 0, 0, 0]), q1, axis, 0.35)

    def result(zeta):
        theta = np.where(t >= 1.0, 0.35 * _second_order(np.maximum(t - 1.0, 0.0), zeta), 0.0)
        q = _exp_axis(axis, theta)
        m = _metrics(t, q, quat_ref_wxyz=np.where((t >= 1)[:, None], q1, [1.0, 0, 0, 0]), step=spec)
        return SimpleNamespace(completed=True, metrics=m, t=t, att_err=None, pos_world=None)

    bad = evaluate(sc, result(0.48))  # 17.9 % overshoot
    assert bad["max_overshoot"]["value"] == pytest.approx(0.179, abs=2e-3)
    assert not bad["max_overshoot"]["pass"] and bad["max_rise_time"]["pass"]
    good = evaluate(sc, result(0.7))  # 4.6 %
    assert good["max_overshoot"]["pass"] and good["max_rise_time"]["pass"]


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (("euler_zyx = [0.0, 0.0, 0.35]", "euler_zyx = [0.0, 0.0, 0.0]"), "needs a step reference"),
        (("max_rise_time = 0.5", "max_tracking_rms_pos = 0.1"), "needs a position reference"),
    ],
)
def test_criteria_that_cannot_apply_are_rejected_at_load(edit, needle):
    with pytest.raises(ConfigError) as ei:
        parse_scenario(STEP_TOML.replace(*edit))
    assert needle in str(ei.value)
