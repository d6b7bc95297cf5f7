"""An example quad_ctrl controller plugin: quaternion PD, u = -kp sgn(q_w) q_vec - kd omega.

Installed with ``pip install examples/quad_ctrl_example_plugin`` it appears in
``quad-ctrl list`` as ``example_qpd`` and its parameters (kp, kd) are validated by the scenario
check like any built-in's.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from quad_ctrl import Command, Controller, ControllerParams, Observation


class QuaternionPDParams(ControllerParams):
    """Gains of the quaternion PD law."""

    kp: float = Field(gt=0, description="attitude gain [N m] per unit quaternion vector part")
    kd: float = Field(gt=0, description="rate gain [N m s/rad]")


class QuaternionPD(Controller):
    """u = -kp sgn(q_w) q_vec - kd omega, q the attitude error to the reference."""

    Params = QuaternionPDParams
    params: QuaternionPDParams

    def reset(self) -> None:
        """Stateless."""

    def compute(self, obs: Observation) -> Command:
        """Evaluate for every vehicle of the batch."""
        q = obs.quat_wxyz
        r = obs.quat_ref_wxyz
        # q_err = conj(r) * q (w, x, y, z), batched
        w = r[:, 0] * q[:, 0] + np.sum(r[:, 1:] * q[:, 1:], axis=1)
        v = r[:, :1] * q[:, 1:] - q[:, :1] * r[:, 1:] - np.cross(r[:, 1:], q[:, 1:])
        sign = np.where(w < 0, -1.0, 1.0)[:, None]
        tau = -self.params.kp * sign * v - self.params.kd * obs.gyro_body
        return Command(torque_body=tau)
