"""Baseline attitude controllers: ``pid``, ``geometric`` (Lee et al. 2010) and ``lqr``.

All take the attitude error q_e = q_ref^-1 q (body attitude relative to the reference) and are
batched over a leading axis. They run through the Python contract path of the runner.

* ``pid``: tau = -(kp e + ki int(e) dt + kd omega), e = the rotation vector of q_e (shortest
  way, |e| <= pi) [rad]; the integral is clamped to |ki int e| <= i_limit (anti-windup).
* ``geometric``: T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor
  UAV on SE(3)", CDC 2010, eq. (11) for a constant reference:
  M = -k_R e_R - k_Omega Omega + Omega x J Omega, e_R = vee(R_d^T R - R^T R_d) / 2. With
  R_d = I, e_R = -Y / 2, so M = (k_R / 2) Y - k_Omega Omega + Omega x J Omega: ``hinf`` with
  b = k_R / 2 and a = k_Omega, plus the gyroscopic term.
* ``lqr``: about hover, state x = [theta; omega] (theta the rotation vector of q_e), linearised
  dynamics theta' = omega, J omega' = u; u = -K x with K = R^-1 B^T P from the continuous
  algebraic Riccati equation A^T P + P A - P B R^-1 B^T P + Q = 0 (scipy), Q = diag(q_att,
  q_rate), R = diag(r).
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from quad_ctrl.controllers.base import Command, Controller, ControllerParams, Observation
from quad_ctrl.controllers.gain_checks import care_gain
from quad_ctrl.controllers.kernel_api import CompiledLaw
from quad_ctrl.controllers.laws import geometric_law, lqr_law, pid_law
from quad_ctrl.controllers.registry import CONTROLLERS
from quad_ctrl.rotations import quat_conj, quat_mul, quat_to_matrix

__all__ = ["GeometricController", "LQRController", "PIDController", "error_rotvec", "lqr_gain"]

Positive = Annotated[float, Field(gt=0)]
NonNeg = Annotated[float, Field(ge=0)]
Vec3Pos = tuple[Positive, Positive, Positive]
Vec3NonNeg = tuple[NonNeg, NonNeg, NonNeg]
F64 = NDArray[np.float64]


def error_rotvec(quat_wxyz: F64, quat_ref_wxyz: F64) -> F64:
    """Rotation vector (B, 3) [rad] of q_ref^-1 q, the shortest way (|e| <= pi)."""
    qe = quat_mul(quat_conj(quat_ref_wxyz), quat_wxyz)
    qe = qe * np.where(qe[:, :1] < 0, -1.0, 1.0)  # same rotation, w >= 0
    v = qe[:, 1:]
    s = np.linalg.norm(v, axis=1, keepdims=True)
    ang = 2.0 * np.arctan2(s[:, 0], qe[:, 0])[:, None]
    scale = np.where(s > 1e-12, ang / np.maximum(s, 1e-300), 2.0)
    return v * scale


def _ref_rate_body(obs: Observation) -> F64:
    """The reference's body rate in the body frame, R_e^T omega_ref (zeros without one)."""
    n = obs.gyro_body.shape[0]
    if obs.omega_ref_body is None:
        return np.zeros((n, 3))
    re = quat_to_matrix(quat_mul(quat_conj(obs.quat_ref_wxyz), obs.quat_wxyz))
    return np.einsum("nji,nj->ni", re, obs.omega_ref_body)


class PIDParams(ControllerParams):
    """Per-axis PID gains on the rotation-vector error."""

    kp: Vec3Pos = Field(description="proportional gain (x, y, z) [N m/rad]")
    ki: Vec3NonNeg = Field(default=(0.0, 0.0, 0.0), description="integral gain [N m/(rad s)]")
    kd: Vec3Pos = Field(description="rate gain (x, y, z) [N m s/rad]")
    i_limit: Positive = Field(default=0.2, description="bound on each integral torque [N m]")


@CONTROLLERS.register("pid")
class PIDController(Controller):
    """PD/PID attitude law: tau = -(kp e + ki int e + kd e_omega), e the rotation-vector error.

    e_omega = omega - R_e^T omega_ref, the rate error to the reference's rate (omega for a
    constant reference).
    """

    Params = PIDParams
    params: PIDParams

    def __init__(self, params: PIDParams, *, dt: float, batch_size: int = 1) -> None:
        super().__init__(params, dt=dt, batch_size=batch_size)
        self._int = np.zeros((batch_size, 3))

    def reset(self) -> None:
        """Zero the integrators."""
        self._int[:] = 0.0

    def compute(self, obs: Observation) -> Command:
        """One PID update for every vehicle."""
        p = self.params
        e = error_rotvec(obs.quat_wxyz, obs.quat_ref_wxyz)
        ki = np.asarray(p.ki)
        self._int += e * obs.dt
        with np.errstate(divide="ignore", invalid="ignore"):
            lim = np.where(ki > 0, p.i_limit / np.where(ki > 0, ki, 1.0), 0.0)
        np.clip(self._int, -lim, lim, out=self._int)
        e_w = obs.gyro_body - _ref_rate_body(obs)
        tau = -(np.asarray(p.kp) * e + ki * self._int + np.asarray(p.kd) * e_w)
        return Command(torque_body=tau)

    def compiled(self) -> CompiledLaw:
        """The same law as :meth:`compute` (:func:`~quad_ctrl.controllers.laws.pid_law`)."""
        p = self.params
        return CompiledLaw(pid_law, np.array([*p.kp, *p.ki, *p.kd, p.i_limit]), 3)


class GeometricParams(ControllerParams):
    """Gains of the geometric SO(3) law (Lee et al. 2010)."""

    k_R: Positive = Field(description="attitude gain k_R [N m/rad]")
    k_Omega: Positive = Field(description="rate gain k_Omega [N m s/rad]")
    inertia_nominal: Vec3Pos = Field(
        default=(0.0042, 0.0042, 0.0084), description="nominal diagonal inertia J [kg m^2]"
    )


@CONTROLLERS.register("geometric")
class GeometricController(Controller):
    """Lee-Leok-McClamroch 2010: M = -k_R e_R - k_Omega e_Omega + Omega x J Omega + feed-forward."""

    Params = GeometricParams
    params: GeometricParams

    def reset(self) -> None:
        """Stateless."""

    def compute(self, obs: Observation) -> Command:
        """M for every vehicle, with the reference's rate and acceleration feed-forward.

        Lee et al. 2010, eq. (16): e_Omega = Omega - R_e^T Omega_d and
        M = -k_R e_R - k_Omega e_Omega + Omega x J Omega - J (Omega x R_e^T Omega_d - R_e^T
        Omega_d'), R_e = R_d^T R; Omega_d, Omega_d' are the observation's ``omega_ref_body``
        and ``alpha_ref_body`` (zero for a constant reference).
        """
        p = self.params
        qe = quat_mul(quat_conj(obs.quat_ref_wxyz), obs.quat_wxyz)
        # e_R = vee(R_e - R_e^T) / 2 with R_e = R_d^T R; for q_e = (w, v) this is 2 w v (= -Y / 2)
        e_r = 2.0 * qe[:, :1] * qe[:, 1:]
        j = np.asarray(p.inertia_nominal)
        om = obs.gyro_body
        n = om.shape[0]
        w_d = np.zeros((n, 3)) if obs.omega_ref_body is None else obs.omega_ref_body
        a_d = np.zeros((n, 3)) if obs.alpha_ref_body is None else obs.alpha_ref_body
        re = quat_to_matrix(qe)
        w_d_body = np.einsum("nji,nj->ni", re, w_d)  # R_e^T Omega_d
        a_d_body = np.einsum("nji,nj->ni", re, a_d)
        e_w = om - w_d_body
        gyro = np.cross(om, om * j)
        ff = -j * (np.cross(om, w_d_body) - a_d_body)
        return Command(torque_body=-p.k_R * e_r - p.k_Omega * e_w + gyro + ff)

    def compiled(self) -> CompiledLaw:
        """The same law as :meth:`compute` (:func:`~quad_ctrl.controllers.laws.geometric_law`)."""
        p = self.params
        return CompiledLaw(geometric_law, np.array([p.k_R, p.k_Omega, *p.inertia_nominal]), 0)

    def nominal_inertia(self) -> F64:
        """Nominal J [kg m^2]."""
        return np.array(self.params.inertia_nominal)


class LQRParams(ControllerParams):
    """Weights of the hover LQR."""

    q_att: Vec3Pos = Field(description="state weight on attitude error (x, y, z) [1/rad^2]")
    q_rate: Vec3Pos = Field(description="state weight on body rate [s^2/rad^2]")
    r: Vec3Pos = Field(description="input weight on torque (x, y, z) [1/(N m)^2]")
    inertia_nominal: Vec3Pos = Field(
        default=(0.0042, 0.0042, 0.0084), description="nominal diagonal inertia J [kg m^2]"
    )

    @model_validator(mode="after")
    def _finite_gain(self) -> LQRParams:
        k = lqr_gain(self)
        if not np.all(np.isfinite(k)):
            raise ValueError("@q_att: the Riccati equation has no stabilising solution")
        return self


def lqr_system(p: LQRParams) -> tuple[F64, F64, F64, F64]:
    """(A, B, Q, R) of the hover linearisation."""
    j = np.asarray(p.inertia_nominal)
    a = np.zeros((6, 6))
    a[0:3, 3:6] = np.eye(3)
    b = np.zeros((6, 3))
    b[3:6, :] = np.diag(1.0 / j)
    return a, b, np.diag([*p.q_att, *p.q_rate]), np.diag(p.r)


def lqr_gain(p: LQRParams) -> F64:
    """K (3 x 6) = R^-1 B^T P with P from scipy's CARE solver (the system of :func:`lqr_system`).

    Solved once per distinct problem (:func:`quad_ctrl.controllers.gain_checks.care_gain`).
    """
    return care_gain(p.inertia_nominal, p.q_att, p.q_rate, p.r)


@CONTROLLERS.register("lqr")
class LQRController(Controller):
    """LQR about hover: u = -K [theta; omega], K from the Riccati equation."""

    Params = LQRParams
    params: LQRParams

    def __init__(self, params: LQRParams, *, dt: float, batch_size: int = 1) -> None:
        super().__init__(params, dt=dt, batch_size=batch_size)
        self.K = lqr_gain(params)

    def reset(self) -> None:
        """Stateless."""

    def compute(self, obs: Observation) -> Command:
        """Compute u = -K x for every vehicle."""
        e_w = obs.gyro_body - _ref_rate_body(obs)
        x = np.hstack([error_rotvec(obs.quat_wxyz, obs.quat_ref_wxyz), e_w])
        # row-wise products (not BLAS) so a vehicle's result does not depend on the batch size
        return Command(torque_body=-np.sum(x[:, None, :] * self.K[None, :, :], axis=2))

    def compiled(self) -> CompiledLaw:
        """The same law as :meth:`compute` (:func:`~quad_ctrl.controllers.laws.lqr_law`)."""
        return CompiledLaw(lqr_law, self.K.reshape(-1).copy(), 0)

    def nominal_inertia(self) -> F64:
        """Nominal J [kg m^2]."""
        return np.array(self.params.inertia_nominal)
