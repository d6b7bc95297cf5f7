"""``pid``: per-axis PD/PID on the rotation-vector attitude error, numpy and compiled forms.

tau = -(kp e + ki int(e) dt + kd e_omega), e = the rotation vector of q_e = q_ref^-1 q (shortest
way, |e| <= pi) [rad], e_omega = omega - R_e^T omega_ref (the rate error to the reference's
rate; omega for a constant reference); the integral is clamped to |ki int e| <= i_limit
(anti-windup). The parameter row is declared by the fields' ``Slot`` s (:data:`PID_PARAMS`),
the state row (the integral) by :data:`PID_STATE`.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import Field

from quad_ctrl.controllers.base import Command, Controller, ControllerParams, Observation
from quad_ctrl.controllers.jit import kernel, stack_empty
from quad_ctrl.controllers.kernel_api import (
    OBS_DT,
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

__all__ = ["PID_PARAMS", "PID_STATE", "PIDController", "PIDParams", "pid_law"]

Positive = Annotated[float, Field(gt=0)]
NonNeg = Annotated[float, Field(ge=0)]
Vec3Pos = tuple[Positive, Positive, Positive]
Vec3NonNeg = tuple[NonNeg, NonNeg, NonNeg]


class PIDParams(ControllerParams):
    """Per-axis PID gains on the rotation-vector error."""

    kp: Annotated[Vec3Pos, Slot(0, 3)] = Field(description="proportional gain (x, y, z) [N m/rad]")
    ki: Annotated[Vec3NonNeg, Slot(3, 3)] = Field(
        default=(0.0, 0.0, 0.0), description="integral gain [N m/(rad s)]"
    )
    kd: Annotated[Vec3Pos, Slot(6, 3)] = Field(description="rate gain (x, y, z) [N m s/rad]")
    i_limit: Annotated[Positive, Slot(9)] = Field(
        default=0.2, description="bound on each integral torque [N m]"
    )


#: pid's parameter row: kp (3), ki (3), kd (3), i_limit, as the fields declare
PID_PARAMS = param_row(PIDParams, "pid params")
P_KP, P_KI, P_KD, P_ILIM = PID_PARAMS.offsets("kp", "ki", "kd", "i_limit")
#: pid's state row: the integral of the attitude error [rad s] per axis
PID_STATE = Row("pid state", {"integral": Slot(0, 3)})
(S_INT,) = PID_STATE.offsets("integral")


@kernel
def pid_law(obs: np.ndarray, params: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """Tau = -(kp e + ki int(e) + kd omega), integral clamped to |ki int e| <= i_limit."""
    e = stack_empty(3)
    error_rotvec_into(obs[OBS_QUAT : OBS_QUAT + 4], obs[OBS_QUAT_REF : OBS_QUAT_REF + 4], e)
    wr = stack_empty(3)
    ref_rate_body_into(obs, wr)
    dt = obs[OBS_DT]
    for j in range(3):
        kp, ki, kd = params[P_KP + j], params[P_KI + j], params[P_KD + j]
        state[S_INT + j] += e[j] * dt
        lim = params[P_ILIM] / ki if ki > 0.0 else 0.0
        state[S_INT + j] = min(max(state[S_INT + j], -lim), lim)
        out[OUT_TORQUE + j] = -(
            kp * e[j] + ki * state[S_INT + j] + kd * (obs[OBS_GYRO + j] - wr[j])
        )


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
        self._int = np.zeros((batch_size, PID_STATE.size))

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
        e_w = obs.gyro_body - ref_rate_body(obs)
        tau = -(np.asarray(p.kp) * e + ki * self._int + np.asarray(p.kd) * e_w)
        return Command(torque_body=tau)

    def compiled(self) -> CompiledLaw:
        """The same law as :meth:`compute` (:func:`pid_law`)."""
        return CompiledLaw(pid_law, PID_PARAMS.pack(self.params), PID_STATE.size)
