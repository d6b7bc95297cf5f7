"""Frames: a body-frame disturbance reaches the body as a body-frame torque, a world one as world."""

import numpy as np
import pytest
from conftest import scenario_text

from quad_ctrl import parse_scenario, run
from quad_ctrl.rotations import euler_zyx_to_quat, quat_to_matrix

J = np.array([0.0042, 0.0042, 0.0084])
TILT_YAW = [0.9, 0.4, -0.3]  # [yaw, pitch, roll] rad: tilted and yawed


def _run(frame, mount="stand", actuation="torque"):
    text = scenario_text(
        controllers='[controllers.zero]\ncontroller = "test_scripted"',
        disturbances=(
            f'[[disturbances]]\ntype = "constant"\nframe = "{frame}"\nvalue = [0.01, -0.02, 0.03]'
        ),
        duration=0.01, seed=0, mount=mount, actuation=actuation, initial=f"euler_zyx = {TILT_YAW}",
    )  # fmt: skip
    return run(parse_scenario(text), "zero")


@pytest.mark.parametrize("mount", ["stand", "free"])
def test_body_frame_torque_is_body_frame(mount):
    r = _run("body", mount)
    assert r.completed
    # from rest, omega_body(t) = J^-1 d t exactly while omega x J omega ~ 0 (t = 9 ms)
    t = r.t[-1]
    np.testing.assert_allclose(r.omega_body[-1], np.array([0.01, -0.02, 0.03]) / J * t, rtol=2e-3)
    np.testing.assert_allclose(r.dist_body, np.tile([0.01, -0.02, 0.03], (len(r.t), 1)), rtol=1e-9)


@pytest.mark.parametrize("mount", ["stand", "free"])
def test_world_frame_torque_is_world_frame(mount):
    r = _run("world", mount)
    rmat = quat_to_matrix(euler_zyx_to_quat(TILT_YAW))
    d_body0 = rmat.T @ np.array([0.01, -0.02, 0.03])
    np.testing.assert_allclose(r.dist_body[0], d_body0, rtol=1e-9)
    # angular momentum in the world grows as d_world t
    rm = quat_to_matrix(r.quat_wxyz[-1])
    h_world = rm @ (J * r.omega_body[-1])
    np.testing.assert_allclose(h_world, np.array([0.01, -0.02, 0.03]) * r.t[-1], rtol=3e-3)
    # and the body-frame reading differs from the world vector (the test would catch a frame mix)
    assert np.linalg.norm(d_body0 - [0.01, -0.02, 0.03]) > 0.01
