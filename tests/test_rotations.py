"""Shared rotation math against scipy (an independent implementation)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from quad_ctrl import rotations as R
from quad_ctrl.controllers import _kernels as K

RNG = np.random.default_rng(7)
EULERS = np.column_stack(
    [RNG.uniform(-np.pi, np.pi, 50), RNG.uniform(-1.5, 1.5, 50), RNG.uniform(-np.pi, np.pi, 50)]
)


def test_euler_zyx_to_quat_matches_scipy():
    q = R.euler_zyx_to_quat(EULERS)
    ref = Rotation.from_euler("ZYX", EULERS).as_quat()[:, [3, 0, 1, 2]]
    # same rotation: q and -q are equal
    assert np.allclose(np.abs(np.sum(q * ref, axis=1)), 1.0, atol=1e-12)


def test_matrix_matches_scipy_and_paper_formula():
    q = R.euler_zyx_to_quat(EULERS)
    m = R.quat_to_matrix(q)
    assert np.allclose(m, Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix(), atol=1e-12)
    psi, th, phi = EULERS[3]
    c, s = np.cos, np.sin
    paper = np.array(
        [
            [
                c(psi) * c(th),
                c(psi) * s(th) * s(phi) - s(psi) * c(phi),
                c(psi) * s(th) * c(phi) + s(psi) * s(phi),
            ],
            [
                s(psi) * c(th),
                s(psi) * s(th) * s(phi) + c(psi) * c(phi),
                s(psi) * s(th) * c(phi) - c(psi) * s(phi),
            ],
            [-s(th), c(th) * s(phi), c(th) * c(phi)],
        ]
    )
    assert np.allclose(m[3], paper, atol=1e-12)


def test_rpy_roundtrip():
    q = R.euler_zyx_to_quat(EULERS)
    rpy = R.quat_to_rpy(q)
    assert np.allclose(rpy[:, ::-1], EULERS, atol=1e-9)


def test_y_small_angle_and_magnitude():
    e = np.array([0.01, -0.02, 0.015])  # [psi, theta, phi]
    y = R.vee_y(R.quat_to_matrix(R.euler_zyx_to_quat(e)))
    assert np.allclose(y, -2 * e[::-1], atol=1e-3)
    q = R.euler_zyx_to_quat(EULERS)
    alpha = R.geodesic_angle(q)
    assert np.allclose(
        np.linalg.norm(R.vee_y(R.quat_to_matrix(q)), axis=1), 2 * np.sin(alpha), atol=1e-12
    )
    ref_angle = Rotation.from_quat(q[:, [1, 2, 3, 0]]).magnitude()
    assert np.allclose(alpha, ref_angle, atol=1e-9)


def test_euler_rates_to_omega_by_finite_differences():
    # omega_hat = R^T Rdot, Rdot by central differences along eta(t) = eta0 + t eta_dot
    eta0, deta = np.array([0.25, 0.25, 0.25]), np.array([10.8982, -1.6821, 0.1])
    eps = 1e-6
    rp = Rotation.from_euler("ZYX", eta0 + eps * deta).as_matrix()
    rm = Rotation.from_euler("ZYX", eta0 - eps * deta).as_matrix()
    r0 = Rotation.from_euler("ZYX", eta0).as_matrix()
    w_hat = r0.T @ (rp - rm) / (2 * eps)
    w_fd = np.array([w_hat[2, 1], w_hat[0, 2], w_hat[1, 0]])
    assert np.allclose(R.euler_rates_to_omega_body(eta0, deta), w_fd, atol=1e-6)


@pytest.mark.parametrize("k", range(5))
def test_compiled_kernels_match_numpy(k):
    q = R.euler_zyx_to_quat(EULERS[k])
    out = np.empty((3, 3))
    K.quat_to_mat(q, out)
    assert np.allclose(out, R.quat_to_matrix(q), atol=1e-14)
    qr = R.euler_zyx_to_quat(EULERS[k + 10])
    e = np.empty(4)
    K.error_quat(q, qr, e)
    assert np.allclose(e, R.quat_mul(R.quat_conj(qr), q), atol=1e-14)


def test_geodesic_continuous_through_gimbal_lock():
    pitches = np.linspace(np.deg2rad(80), np.deg2rad(100), 2001)
    q = np.stack([R.euler_zyx_to_quat([0.3, 0.0, 0.2]) for _ in pitches])
    rot = np.stack([np.array([np.cos(p / 2), 0, np.sin(p / 2), 0]) for p in pitches])
    e = R.geodesic_angle(R.quat_mul(q, rot))
    assert np.max(np.abs(np.diff(e))) < 1e-3
