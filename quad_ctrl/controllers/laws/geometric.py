"""``geometric``: the SO(3) law of Lee, Leok and McClamroch (2010), numpy and compiled forms.

T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor UAV on SE(3)",
CDC 2010, eq. (11) for a constant reference: M = -k_R e_R - k_Omega Omega + Omega x J Omega,
e_R = vee(R_d^T R - R^T R_d) / 2. With R_d = I, e_R = -Y / 2, so
M = (k_R / 2) Y - k_Omega Omega + Omega x J Omega: ``hinf`` with b = k_R / 2 and a = k_Omega,
plus the gyroscopic term; with a moving reference, eq. (16)'s feed-forward. The parameter row
is declared by the fields' ``Slot`` s (:data:`GEOMETRIC_PARAMS`); the law is stateless.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from quad_ctrl.controllers.base import Command, Controller, ControllerParams, Observation
from quad_ctrl.controllers.jit import kernel, stack_empty, stack_empty2
from quad_ctrl.controllers.kernel_api import (
    OBS_ALPHA_REF,
    OBS_GYRO,
    OBS_OMEGA_REF,
    OBS_QUAT,
    OBS_QUAT_REF,
    OUT_TORQUE,
    CompiledLaw,
)
from quad_ctrl.controllers.packing import Row, Slot, param_row
from quad_ctrl.controllers.registry import CONTROLLERS
from quad_ctrl.controllers.rotation_kernels import error_quat, quat_to_mat
from quad_ctrl.rotations import quat_conj, quat_mul, quat_to_matrix

__all__ = [
    "GEOMETRIC_PARAMS",
    "GEOMETRIC_STATE",
    "GeometricController",
    "GeometricParams",
    "geometric_law",
]

Positive = Annotated[float, Field(gt=0)]
Vec3Pos = tuple[Positive, Positive, Positive]
F64 = NDArray[np.float64]


class GeometricParams(ControllerParams):
    """Gains of the geometric SO(3) law (Lee et al. 2010)."""

    k_R: Annotated[Positive, Slot(0)] = Field(description="attitude gain k_R [N m/rad]")
    k_Omega: Annotated[Positive, Slot(1)] = Field(description="rate gain k_Omega [N m s/rad]")
    inertia_nominal: Annotated[Vec3Pos, Slot(2, 3)] = Field(
        default=(0.0042, 0.0042, 0.0084), description="nominal diagonal inertia J [kg m^2]"
    )


#: geometric's parameter row: k_R, k_Omega, J (3), as the fields declare
GEOMETRIC_PARAMS = param_row(GeometricParams, "geometric params")
P_KR, P_KW, P_J = GEOMETRIC_PARAMS.offsets("k_R", "k_Omega", "inertia_nominal")
#: stateless
GEOMETRIC_STATE = Row("geometric state", {})


@kernel
def geometric_law(obs: np.ndarray, params: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """Lee et al. 2010 eq. (16) with e_R = 2 w v of q_e and the reference's feed-forward.

    M = -k_R e_R - k_Omega (Omega - R_e^T Omega_d) + Omega x J Omega
        - J (Omega x R_e^T Omega_d - R_e^T Omega_d').
    """
    qe = stack_empty(4)
    error_quat(obs[OBS_QUAT : OBS_QUAT + 4], obs[OBS_QUAT_REF : OBS_QUAT_REF + 4], qe)
    re = stack_empty2(3, 3)
    quat_to_mat(qe, re)
    wd = stack_empty(3)
    ad = stack_empty(3)
    for i in range(3):
        wd[i] = (
            re[0, i] * obs[OBS_OMEGA_REF]
            + re[1, i] * obs[OBS_OMEGA_REF + 1]
            + re[2, i] * obs[OBS_OMEGA_REF + 2]
        )
        ad[i] = (
            re[0, i] * obs[OBS_ALPHA_REF]
            + re[1, i] * obs[OBS_ALPHA_REF + 1]
            + re[2, i] * obs[OBS_ALPHA_REF + 2]
        )
    kr, kw = params[P_KR], params[P_KW]
    w0, w1, w2 = obs[OBS_GYRO], obs[OBS_GYRO + 1], obs[OBS_GYRO + 2]
    h0, h1, h2 = params[P_J] * w0, params[P_J + 1] * w1, params[P_J + 2] * w2
    g = (w1 * h2 - w2 * h1, w2 * h0 - w0 * h2, w0 * h1 - w1 * h0)
    c = (w1 * wd[2] - w2 * wd[1], w2 * wd[0] - w0 * wd[2], w0 * wd[1] - w1 * wd[0])
    for j in range(3):
        e_r = 2.0 * qe[0] * qe[1 + j]
        e_w = obs[OBS_GYRO + j] - wd[j]
        ff = -params[P_J + j] * (c[j] - ad[j])
        out[OUT_TORQUE + j] = -kr * e_r - kw * e_w + g[j] + ff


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
        """The same law as :meth:`compute` (:func:`geometric_law`)."""
        return CompiledLaw(geometric_law, GEOMETRIC_PARAMS.pack(self.params), GEOMETRIC_STATE.size)

    def nominal_inertia(self) -> F64:
        """Nominal J [kg m^2]."""
        return np.array(self.params.inertia_nominal)
