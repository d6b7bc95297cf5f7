"""The paper's laws: nonlinear H-infinity (eq. 10) and the composite law with an NDO (eq. 14).

Both use Y = vee(Re^T - Re) with Re = R_ref^T R (body to world):

* ``hinf``: u = b Y - a omega. This is a geometric PD law on SO(3) (k_R = 2 b, k_Omega = a);
  it does not use J.
* ``composite``: u = b Y - a omega - dhat with the nonlinear disturbance observer of
  eqs. (11)-(12), corrected (paper-notes): p = lambda J omega,
  zdot = -lambda z - lambda (lambda J omega - omega x (J omega) + u_applied),
  dhat = z + lambda J omega, z(0) = -lambda J omega(0). J is the controller's nominal inertia.

Gain conditions: a > 0, b > 0, lambda > 0, gamma > 1 and a c > b^2 J_max with the storage
weight c of eq. (9); when c is not given, c* = kappa a b / 2 with kappa = 1 - 1/gamma^2 (the
choice that cancels the Y-omega cross term of the HJI at hover).
"""

from __future__ import annotations

from typing import Annotated, ClassVar

import numpy as np
from pydantic import Field, model_validator

from quad_ctrl.controllers import _kernels as K
from quad_ctrl.controllers.base import Command, Controller, ControllerParams, Observation
from quad_ctrl.controllers.kernel_api import CompiledLaw
from quad_ctrl.controllers.laws import HINF_STATE, hinf_law
from quad_ctrl.controllers.registry import CONTROLLERS

__all__ = ["CompositeController", "CompositeParams", "HinfController", "HinfParams"]

PAPER_INERTIA = (0.004, 0.004, 0.0084)

Positive = Annotated[float, Field(gt=0)]


class HinfParams(ControllerParams):
    """Gains of the nonlinear H-infinity law (eq. 10)."""

    a: Positive = Field(description="rate gain a [N m s/rad] (k_Omega)")
    b: Positive = Field(description="attitude gain b [N m] (k_R = 2 b)")
    gamma: Annotated[float, Field(gt=1)] = Field(
        default=2.0**0.5, description="L2-gain bound gamma [-] of eq. (6); > 1"
    )
    c: Positive | None = Field(
        default=None,
        description="storage weight c of eq. (9) [1/s]; default c* = (1 - 1/gamma^2) a b / 2",
    )
    inertia_nominal: tuple[Positive, Positive, Positive] = Field(
        default=PAPER_INERTIA,
        description="controller's nominal diagonal inertia J (x, y, z) [kg m^2]",
    )

    @model_validator(mode="after")
    def _check_gains(self) -> HinfParams:
        j_max = max(self.inertia_nominal)
        c = self.c_effective
        if not self.a * c > self.b**2 * j_max:
            raise ValueError(
                f"@a: gain condition a c > b^2 J_max fails: a={self.a}, c={c:.6g}, b={self.b}, "
                f"J_max={j_max} ({self.a * c:.6g} <= {self.b**2 * j_max:.6g})"
            )
        return self

    @property
    def c_effective(self) -> float:
        """The c used in the gain check [1/s] (given, or c*)."""
        if self.c is not None:
            return self.c
        kappa = 1.0 - 1.0 / self.gamma**2
        return kappa * self.a * self.b / 2.0


class CompositeParams(HinfParams):
    """Gains of the composite law (eq. 14): the H-infinity gains plus the observer gain."""

    lambda_: Positive = Field(alias="lambda", description="observer gain lambda [1/s] (NDO pole)")


class _HinfFamily(Controller):
    _observer: ClassVar[float] = 0.0
    params: HinfParams

    def __init__(self, params: HinfParams, *, dt: float, batch_size: int = 1) -> None:
        super().__init__(params, dt=dt, batch_size=batch_size)
        lam = getattr(params, "lambda_", 0.0)
        p = np.zeros(K.P_LEN)
        p[K.P_A], p[K.P_B], p[K.P_LAM] = params.a, params.b, lam
        p[K.P_J0 : K.P_J0 + 3] = params.inertia_nominal
        p[K.P_OBS] = self._observer
        p[K.P_DT] = self.dt
        self._kparams = p
        self._state = np.zeros((self.batch_size, K.S_LEN))

    def reset(self) -> None:
        """Zero the observer state (re-initialised from the first gyro reading)."""
        self._state[:] = 0.0

    def compute(self, obs: Observation) -> Command:
        """U = b Y - a omega (- dhat) for every vehicle of the batch."""
        gyro = np.ascontiguousarray(obs.gyro_body, dtype=np.float64)
        quat = np.ascontiguousarray(obs.quat_wxyz, dtype=np.float64)
        tau_prev = np.ascontiguousarray(obs.torque_applied_body, dtype=np.float64)
        if gyro.shape != (self.batch_size, 3):
            raise ValueError(f"gyro_body must be ({self.batch_size}, 3), got {gyro.shape}")
        qref = np.ascontiguousarray(obs.quat_ref_wxyz, dtype=np.float64)
        out = np.empty((self.batch_size, 3))
        K.hinf_family_batch(gyro, quat, qref, tau_prev, self._kparams, self._state, out)
        dhat = self._state[:, K.S_DHAT0 : K.S_DHAT0 + 3].copy() if self.has_observer else None
        return Command(torque_body=out, dhat_body=dhat)

    def nominal_inertia(self) -> np.ndarray:
        """The nominal J the gains were checked against [kg m^2]."""
        return np.array(self.params.inertia_nominal)

    def compiled(self) -> CompiledLaw:
        """The same law as :meth:`compute`, as the loop's compiled kernel."""
        return CompiledLaw(hinf_law, self._kparams.copy(), HINF_STATE)


@CONTROLLERS.register("hinf")
class HinfController(_HinfFamily):
    """Nonlinear H-infinity attitude law, eq. (10): u = b Y - a omega (a geometric PD law)."""

    Params = HinfParams


@CONTROLLERS.register("composite")
class CompositeController(_HinfFamily):
    """Composite law, eq. (14): u = b Y - a omega - dhat, with the corrected NDO (11)-(12)."""

    Params = CompositeParams
    has_observer = True
    _observer = 1.0
