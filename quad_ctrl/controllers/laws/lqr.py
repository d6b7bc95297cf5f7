"""``lqr``: the hover LQR on the rotation-vector attitude error, numpy and compiled forms.

About hover, state x = [theta; omega] (theta the rotation vector of q_e = q_ref^-1 q), linearised
dynamics theta' = omega, J omega' = u; u = -K x with K = R^-1 B^T P from the continuous
algebraic Riccati equation A^T P + P A - P B R^-1 B^T P + Q = 0 (scipy), Q = diag(q_att,
q_rate), R = diag(r). With a moving reference omega is the rate error omega - R_e^T omega_ref.
The parameter row is the gain K (:data:`LQR_PARAMS`: computed from the fields, not a field);
the law is stateless.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from quad_ctrl.controllers.base import Command, Controller, ControllerParams, Observation
from quad_ctrl.controllers.gain_checks import care_gain
from quad_ctrl.controllers.jit import kernel, stack_empty
from quad_ctrl.controllers.kernel_api import (
    OBS_GYRO,
    OBS_QUAT,
    OBS_QUAT_REF,
    OUT_TORQUE,
    CompiledLaw,
)
from quad_ctrl.controllers.laws.attitude_error import (
    error_rotvec,
    error_rotvec_into,
    ref_rate_body,
    ref_rate_body_into,
)
from quad_ctrl.controllers.packing import Row, Slot, param_row
from quad_ctrl.controllers.registry import CONTROLLERS

__all__ = [
    "LQR_PARAMS",
    "LQR_STATE",
    "LQRController",
    "LQRParams",
    "lqr_gain",
    "lqr_law",
    "lqr_system",
]

Positive = Annotated[float, Field(gt=0)]
Vec3Pos = tuple[Positive, Positive, Positive]
F64 = NDArray[np.float64]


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


#: lqr's parameter row: the gain K (3 x 6, row-major) [N m/rad, N m s/rad], from the fields
LQR_PARAMS = param_row(LQRParams, "lqr params", gain=Slot(0, 18))
(P_K,) = LQR_PARAMS.offsets("gain")
#: stateless
LQR_STATE = Row("lqr state", {})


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


@kernel
def lqr_law(obs: np.ndarray, params: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """U = -K [theta; omega], theta the rotation-vector attitude error."""
    x = stack_empty(6)
    error_rotvec_into(obs[OBS_QUAT : OBS_QUAT + 4], obs[OBS_QUAT_REF : OBS_QUAT_REF + 4], x[:3])
    wr = stack_empty(3)
    ref_rate_body_into(obs, wr)
    for j in range(3):
        x[3 + j] = obs[OBS_GYRO + j] - wr[j]
    for r in range(3):
        s = 0.0
        for c in range(6):
            s += params[P_K + 6 * r + c] * x[c]
        out[OUT_TORQUE + r] = -s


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
        e_w = obs.gyro_body - ref_rate_body(obs)
        x = np.hstack([error_rotvec(obs.quat_wxyz, obs.quat_ref_wxyz), e_w])
        # row-wise products (not BLAS) so a vehicle's result does not depend on the batch size
        return Command(torque_body=-np.sum(x[:, None, :] * self.K[None, :, :], axis=2))

    def compiled(self) -> CompiledLaw:
        """The same law as :meth:`compute` (:func:`lqr_law`)."""
        return CompiledLaw(lqr_law, LQR_PARAMS.pack(self.params, gain=self.K), LQR_STATE.size)

    def nominal_inertia(self) -> F64:
        """Nominal J [kg m^2]."""
        return np.array(self.params.inertia_nominal)
