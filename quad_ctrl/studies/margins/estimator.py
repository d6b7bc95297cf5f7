"""The complementary attitude estimator as an exact discrete block at the control period.

The loop runs :func:`quad_ctrl.controllers._kernels.cf_update` once per control step on the
readings of that step, and the law flies on the updated estimate (at the first step the
estimate is the attitude reading itself). Linearised by centred finite differences of that same
kernel about the point (estimate = reading = the point's attitude, zero rate, zero bias
estimate), with the estimate's error as the body-frame rotation vector delta,
q_est = q_point exp(delta):

    x_e = [delta_(k-1); b_(k-1)],  x_e+ = Ae x_e + Be y,  theta_est = Ce x_e + De y,

y = [theta_meas; gyro]. The law then reads [theta_est; gyro] (the raw gyro, as in the loop).
Only the attitude-sensor aid (``k_att``) and the bias integral (``k_bias``) are modelled: the
accelerometer tilt aid (``k_acc`` > 0) needs the specific force, whose path is not modelled.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from quad_ctrl.controllers import _kernels as K
from quad_ctrl.controllers import rotation_kernels as R
from quad_ctrl.scenario import Scenario
from quad_ctrl.studies.margins.law import LinearLaw

__all__ = ["EST_EPS", "estimator_block", "with_estimator"]

F64 = NDArray[np.float64]

#: finite-difference step of the estimator's states and readings [rad, rad/s]
EST_EPS = 1e-7


def _step(sc: Scenario, q_point: F64, accel: F64, x: F64, y: F64) -> F64:
    """[delta_k; b_k] after one cf_update from x = [delta; b], readings y = [theta_m; gyro]."""
    s = sc.file.sensors
    q_est = np.empty(4)
    dq = np.empty(4)
    R.rotvec_to_quat(float(x[0]), float(x[1]), float(x[2]), dq)
    R.quat_mul_into(q_point, dq, q_est)
    q_m = np.empty(4)
    R.rotvec_to_quat(float(y[0]), float(y[1]), float(y[2]), dq)
    R.quat_mul_into(q_point, dq, q_m)
    bias = np.array(x[3:6], dtype=np.float64)
    gyro = np.array(y[3:6], dtype=np.float64)
    K.cf_update(
        q_est, gyro, accel.astype(np.float64), q_m, float(sc.file.control.period),
        float(s.k_acc), float(s.k_att), bias, float(s.k_bias),
    )  # fmt: skip
    conj = np.array([q_point[0], -q_point[1], -q_point[2], -q_point[3]])
    qe = np.empty(4)
    R.quat_mul_into(conj, q_est, qe)
    if qe[0] < 0:
        qe = -qe
    sn = float(np.linalg.norm(qe[1:]))
    delta = qe[1:] * (2.0 * np.arctan2(sn, qe[0]) / sn) if sn > 1e-15 else 2.0 * qe[1:]
    return np.concatenate([delta, bias])


def estimator_block(sc: Scenario, q_point: F64, accel: F64) -> tuple[F64, F64, F64, F64] | str:
    """(Ae, Be, Ce, De) of the estimator (module docstring), or why it is not modelled."""
    s = sc.file.sensors
    if s.k_acc > 0.0:
        return (
            f"sensors.k_acc = {s.k_acc}: the estimator's accelerometer tilt aid needs the "
            "specific force, whose path is not modelled"
        )
    z0 = np.zeros(12)

    def f(z: F64) -> F64:
        return _step(sc, q_point, accel, z[:6], z[6:])

    jac = np.zeros((6, 12))
    for j in range(12):
        zp, zm = z0.copy(), z0.copy()
        zp[j] += EST_EPS
        zm[j] -= EST_EPS
        jac[:, j] = (f(zp) - f(zm)) / (2.0 * EST_EPS)
    ae, be = jac[:, :6], jac[:, 6:]
    return ae, be, ae[0:3].copy(), be[0:3].copy()


def with_estimator(law: LinearLaw, est: tuple[F64, F64, F64, F64]) -> LinearLaw:
    """The law flying on the estimate: the cascade readings -> estimator -> law, one block."""
    ae, be, ce, de = est
    # the law's readings: [theta_est; gyro] = c_r x_e + d_r y
    c_r = np.vstack([ce, np.zeros((3, 6))])
    d_r = np.vstack([de, np.hstack([np.zeros((3, 3)), np.eye(3)])])
    ne, nk = ae.shape[0], law.a.shape[0]
    a = np.zeros((ne + nk, ne + nk))
    a[:ne, :ne] = ae
    a[ne:, :ne] = law.b @ c_r
    a[ne:, ne:] = law.a
    b = np.vstack([be, law.b @ d_r])
    c = np.hstack([law.d @ c_r, law.c])
    d = law.d @ d_r
    names = [f"estimate_{a_}" for a_ in "xyz"] + [f"bias_estimate_{a_}" for a_ in "xyz"]
    return LinearLaw(a, b, c, d, names + law.state_names)
