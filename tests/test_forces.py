"""Force disturbances on a tilted, yawed free body in plain MuJoCo, against the analytic wrench."""

import math

import mujoco
import numpy as np
import pytest
from conftest import scenario_text

from quad_ctrl import parse_scenario
from quad_ctrl.disturbances import (
    DISTURBANCES,
    WrenchTracks,
    gust_drag_force,
    sum_by_frame,
    wrench_tracks,
)
from quad_ctrl.errors import ConfigError
from quad_ctrl.rotations import euler_zyx_to_quat, quat_to_matrix

MASS = 0.74
J = np.array([0.0042, 0.0042, 0.0084])
H = 0.001
TILT_YAW = [0.9, 0.4, -0.3]  # [yaw, pitch, roll] rad
Q0 = euler_zyx_to_quat(TILT_YAW)
R0 = quat_to_matrix(Q0)
XML = f"""
<mujoco>
  <option timestep="{H}" integrator="RK4" gravity="0 0 0"/>
  <worldbody>
    <body name="b" pos="0 0 1">
      <freejoint/>
      <inertial pos="0 0 0" mass="{MASS}" diaginertia="{J[0]} {J[1]} {J[2]}"/>
    </body>
  </worldbody>
</mujoco>
"""


def _make(kind, **params):
    cls = DISTURBANCES.get(kind)
    vec = {k: tuple(float(x) for x in v) for k, v in params.items() if isinstance(v, list)}
    d = cls(cls.Params.model_validate({"type": kind, **params, **vec}))  # strict: TOML's tuples
    d.reset(np.random.default_rng(0))
    return d


def _simulate(tracks: WrenchTracks, n, v0=(0.0, 0.0, 0.0), drag_coeff=(0.0, 0.0, 0.0)):
    """mj_step with the tracks applied as a world wrench at the CoM (xfrc_applied), the linear
    drag D = diag(drag_coeff) evaluated from the state at every physics step (as the loop does
    with the vehicle's D). Returns (v_world (n+1, 3), h_world)."""
    coeff = np.asarray(drag_coeff, dtype=float)
    m = mujoco.MjModel.from_xml_string(XML)
    d = mujoco.MjData(m)
    d.qpos[3:7] = Q0
    d.qvel[:3] = v0
    mujoco.mj_forward(m, d)
    b = m.body("b").id
    vs, hs = [], []
    drag = np.zeros(3)
    for i in range(n + 1):
        r = d.xmat[b].reshape(3, 3)
        vs.append(d.qvel[:3].copy())
        hs.append(r @ (J * d.qvel[3:6]))  # free joint: angular velocity in the body frame
        if i == n:
            break
        gust_drag_force(d.qvel[:3].copy(), tracks.wind_world[i], d.xquat[b].copy(), coeff, drag)
        d.xfrc_applied[b, :3] = tracks.force_world[i] + r @ tracks.force_body[i] + drag
        d.xfrc_applied[b, 3:] = tracks.torque_world[i] + r @ tracks.torque_body[i]
        mujoco.mj_step(m, d)
    return np.array(vs), np.array(hs)


def test_body_force_at_a_point_gives_force_and_moment_in_the_body_frame():
    f_b, r_b = np.array([0.3, -0.2, 0.5]), np.array([0.1, 0.05, -0.02])
    dist = _make("constant", frame="body", force=list(f_b), point_body=list(r_b))
    n = 10
    tr = wrench_tracks([dist], np.arange(n + 1) * H)
    np.testing.assert_allclose(tr.force_body, np.tile(f_b, (n + 1, 1)), atol=0)
    np.testing.assert_allclose(tr.torque_body, np.tile(np.cross(r_b, f_b), (n + 1, 1)), atol=1e-17)
    assert not np.any(tr.force_world) and not np.any(tr.torque_world)
    v, h = _simulate(tr, n)
    t = n * H
    # from rest: m v = R0 f_b t and h_world = R0 (r x f_b) t while the body has barely turned
    np.testing.assert_allclose(MASS * v[-1], R0 @ f_b * t, rtol=3e-3)
    np.testing.assert_allclose(h[-1], R0 @ np.cross(r_b, f_b) * t, rtol=3e-3)
    assert np.linalg.norm(R0 @ f_b - f_b) > 0.1  # a frame mix would be caught


def test_world_force_acts_at_the_centre_of_mass_in_the_world_frame():
    f_w = np.array([-0.4, 0.25, 0.6])
    dist = _make("constant", frame="world", force=list(f_w), value=[0.0, 0.0, 0.0])
    n = 50
    tr = wrench_tracks([dist], np.arange(n + 1) * H)
    v, h = _simulate(tr, n)
    np.testing.assert_allclose(MASS * v[-1], f_w * n * H, rtol=1e-9)
    np.testing.assert_allclose(h, 0.0, atol=1e-15)  # at the CoM: no moment, no rotation


def test_impulse_force_carries_its_linear_impulse_in_its_frame():
    lin, ang = np.array([0.01, 0.02, -0.015]), np.array([0.001, -0.0005, 0.0008])
    body = _make("impulse", frame="body", linear_impulse=list(lin), t_start=0.002, width=0.005)
    world = _make("impulse", frame="world", linear_impulse=list(lin), impulse=list(ang),
                  t_start=0.002, width=0.005)  # fmt: skip
    n = 20
    t = np.arange(n + 1) * H
    v, _ = _simulate(wrench_tracks([body], t), n)
    np.testing.assert_allclose(MASS * v[-1], R0 @ lin, rtol=1e-9)  # no moment: R stays R0
    tr = wrench_tracks([world], t)
    np.testing.assert_allclose(tr.torque_world.sum(axis=0) * H, ang, rtol=1e-9)
    v, h = _simulate(tr, n)
    np.testing.assert_allclose(MASS * v[-1], lin, rtol=1e-9)
    np.testing.assert_allclose(h[-1], ang, rtol=3e-3)


def test_gust_drag_is_the_linear_drag_in_body_axes():
    coeffs = np.array([0.3, 0.25, 0.1])
    v, w = np.array([1.0, -0.4, 0.2]), np.array([-2.0, 0.5, 0.3])
    out = np.empty(3)
    gust_drag_force(v, w, Q0, coeffs, out)
    np.testing.assert_allclose(out, R0 @ np.diag(coeffs) @ R0.T @ (w - v), atol=1e-15)
    # isotropic drag does not depend on the attitude
    gust_drag_force(v, w, Q0, np.full(3, 0.3), out)
    np.testing.assert_allclose(out, 0.3 * (w - v), atol=1e-15)


def test_drag_in_still_air_decays_the_velocity_at_c_over_m():
    """Before the gust the air is still: v(t) = v0 exp(-c t / m); the loop's per-step
    evaluation gives exactly v0 (1 - c h / m)^n."""
    gust = _make("gust", frame="world", speed=5.0, t_start=100.0)
    n = 500
    tr = wrench_tracks([gust], np.arange(n + 1) * H)
    assert not np.any(tr.wind_world)
    v0 = np.array([1.0, -0.5, 0.3])
    v, _ = _simulate(tr, n, v0=v0, drag_coeff=(0.4, 0.4, 0.4))
    k = np.arange(n + 1)[:, None]
    np.testing.assert_allclose(v, v0 * (1 - 0.4 * H / MASS) ** k, rtol=1e-9)
    np.testing.assert_allclose(v[-1], v0 * math.exp(-0.4 * n * H / MASS), rtol=2e-4)


def test_gust_drag_pushes_a_tilted_yawed_body_downwind():
    gust = _make("gust", frame="world", speed=6.0, direction=[1.0, 1.0, 0.0], duration=0.4,
                 t_start=0.05)  # fmt: skip
    n = 600
    t = np.arange(n + 1) * H
    tr = wrench_tracks([gust], t)
    np.testing.assert_allclose(
        tr.wind_world, gust.airspeed(np.maximum(t - 0.05, 0.0)) * (t >= 0.05)[:, None]
    )
    # the flapping torque is the same track as before (sum_by_frame unchanged)
    _, world = sum_by_frame([gust], t)
    np.testing.assert_array_equal(tr.torque_world, world)
    no_torque = WrenchTracks(tr.torque_body * 0, tr.torque_world * 0, tr.force_body,
                             tr.force_world, tr.wind_world)  # fmt: skip
    v, _ = _simulate(no_torque, n, drag_coeff=(0.3, 0.2, 0.1))
    # reference: v_{k+1} = v_k + h R0 D R0^T (w_k - v_k) / m (no moment: R stays R0)
    dmat = R0 @ np.diag([0.3, 0.2, 0.1]) @ R0.T
    ref = np.zeros((n + 1, 3))
    for k in range(n):
        ref[k + 1] = ref[k] + H * dmat @ (tr.wind_world[k] - ref[k]) / MASS
    np.testing.assert_allclose(v, ref, rtol=1e-9, atol=1e-13)
    assert v[-1] @ [1.0, 1.0, 0.0] > 0.1  # blown downwind, by a tenth of a metre per second


def test_sum_by_frame_keeps_its_torque_only_contract():
    dist = _make("constant", frame="body", force=[1.0, 0.0, 0.0], point_body=[0.0, 0.1, 0.0])
    body, world = sum_by_frame([dist], np.arange(5) * H)
    assert not np.any(body) and not np.any(world)


@pytest.mark.parametrize(
    ("table", "needle"),
    [
        (
            'type = "constant"\nframe = "world"\nforce = [1.0, 0.0, 0.0]\npoint_body = [0.1, 0.0, 0.0]',
            "a world-frame force acts at the centre of mass",
        ),
        ('type = "constant"\nframe = "body"', "give value (a torque), force, or both"),
        (
            'type = "impulse"\nframe = "body"\nimpulse = [0.1, 0.0, 0.0]\npoint_body = [0.1, 0.0, 0.0]',
            "point_body: applies to a force",
        ),
        (
            'type = "gust"\nframe = "world"\nspeed = 3.0\ndrag_coeff = [0.1, -0.1, 0.0]',
            "drag_coeff",
        ),
    ],
)
def test_bad_force_entries_are_config_errors(table, needle):
    text = scenario_text(
        controllers="[controllers.hinf]\na = 0.1\nb = 0.2", disturbances=f"[[disturbances]]\n{table}",
        seed=0, period=0.002,
    )  # fmt: skip
    with pytest.raises(ConfigError) as ei:
        parse_scenario(text)
    assert needle in str(ei.value)
