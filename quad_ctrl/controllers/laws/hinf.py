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

One kernel, :func:`hinf_family_update`, is the law: the numpy form (:meth:`compute`, over the
batch through :func:`hinf_family_batch`) and the compiled form (:func:`hinf_law`) both call it.
Its parameter row is declared by the ``Slot`` s of the fields below plus :data:`HINF_PARAMS`'s
extra slots; its state row is :data:`HINF_STATE`.
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar

import numpy as np
from pydantic import Field, model_validator

from quad_ctrl.controllers.base import Command, Controller, ControllerParams, Observation
from quad_ctrl.controllers.jit import kernel, stack_empty, stack_empty2
from quad_ctrl.controllers.kernel_api import (
    OBS_GYRO,
    OBS_QUAT,
    OBS_QUAT_REF,
    OBS_TAU_PREV,
    OUT_DHAT,
    OUT_TORQUE,
    CompiledLaw,
)
from quad_ctrl.controllers.packing import Row, Slot, param_row
from quad_ctrl.controllers.registry import CONTROLLERS
from quad_ctrl.controllers.rotation_kernels import error_quat, quat_to_mat

__all__ = [
    "HINF_PARAMS",
    "HINF_STATE",
    "CompositeController",
    "CompositeParams",
    "HinfController",
    "HinfParams",
    "hinf_family_batch",
    "hinf_family_update",
    "hinf_law",
]

PAPER_INERTIA = (0.004, 0.004, 0.0084)

Positive = Annotated[float, Field(gt=0)]


class HinfParams(ControllerParams):
    """Gains of the nonlinear H-infinity law (eq. 10)."""

    a: Annotated[Positive, Slot(0)] = Field(description="rate gain a [N m s/rad] (k_Omega)")
    b: Annotated[Positive, Slot(1)] = Field(description="attitude gain b [N m] (k_R = 2 b)")
    gamma: Annotated[float, Field(gt=1)] = Field(
        default=2.0**0.5, description="L2-gain bound gamma [-] of eq. (6); > 1"
    )
    c: Positive | None = Field(
        default=None,
        description="storage weight c of eq. (9) [1/s]; default c* = (1 - 1/gamma^2) a b / 2",
    )
    inertia_nominal: Annotated[tuple[Positive, Positive, Positive], Slot(3, 3)] = Field(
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

    lambda_: Annotated[Positive, Slot(2)] = Field(
        alias="lambda", description="observer gain lambda [1/s] (NDO pole)"
    )


#: the family's parameter row: a, b, lambda (0 for ``hinf``), J (3), observer flag (1 for
#: ``composite``), control period dt [s]
HINF_PARAMS = param_row(CompositeParams, "hinf/composite params", observer=Slot(6), dt=Slot(7))
P_A, P_B, P_LAM, P_J, P_OBS, P_DT = HINF_PARAMS.offsets(
    "a", "b", "lambda_", "inertia_nominal", "observer", "dt"
)
#: the family's state row: observer state z [N m], previous omega [rad/s], init flag, dhat [N m]
HINF_STATE = Row(
    "hinf/composite state",
    {"z": Slot(0, 3), "omega_prev": Slot(3, 3), "init": Slot(6), "dhat": Slot(7, 3)},
)
S_Z, S_WPREV, S_INIT, S_DHAT = HINF_STATE.offsets("z", "omega_prev", "init", "dhat")


@kernel
def hinf_family_update(
    gyro: np.ndarray,
    quat: np.ndarray,
    qref: np.ndarray,
    tau_prev: np.ndarray,
    params: np.ndarray,
    state: np.ndarray,
    out_tau: np.ndarray,
) -> None:
    """One control update of ``hinf`` (eq. 10) or ``composite`` (eq. 14 + observer 11-12).

    u_r = b Y - a omega with Y = vee(Re^T - Re), Re = R_ref^T R. With the observer
    (params[P_OBS] = 1): p = lambda J omega, dhat = z + lambda J omega and
    zdot = -lambda z - lambda (lambda J omega - omega x (J omega) + u_applied), discretised
    exactly over the control period for the linear pole; z(0) = -lambda J omega(0) so dhat(0) = 0.
    u = u_r - dhat. ``tau_prev`` is the torque actually applied over the previous period.

    Args:
        gyro: (3,) body rate [rad/s].
        quat: (4,) attitude (w, x, y, z).
        qref: (4,) attitude reference (w, x, y, z).
        tau_prev: (3,) applied body torque of the previous period [N m].
        params: (HINF_PARAMS.size,) the row of :data:`HINF_PARAMS`.
        state: (HINF_STATE.size,) the row of :data:`HINF_STATE` (read and written).
        out_tau: (3,) commanded body torque [N m] (written).
    """
    a, b, lam = params[P_A], params[P_B], params[P_LAM]
    qe = stack_empty(4)
    error_quat(quat, qref, qe)
    r = stack_empty2(3, 3)
    quat_to_mat(qe, r)
    y0 = r[1, 2] - r[2, 1]
    y1 = r[2, 0] - r[0, 2]
    y2 = r[0, 1] - r[1, 0]
    dh0 = 0.0
    dh1 = 0.0
    dh2 = 0.0
    if params[P_OBS] != 0.0:
        j0, j1, j2 = params[P_J], params[P_J + 1], params[P_J + 2]
        if state[S_INIT] == 0.0:
            state[S_Z] = -lam * j0 * gyro[0]
            state[S_Z + 1] = -lam * j1 * gyro[1]
            state[S_Z + 2] = -lam * j2 * gyro[2]
            state[S_INIT] = 1.0
        else:
            w0, w1, w2 = state[S_WPREV], state[S_WPREV + 1], state[S_WPREV + 2]
            hw0, hw1, hw2 = j0 * w0, j1 * w1, j2 * w2  # J omega
            # omega x (J omega)
            c0 = w1 * hw2 - w2 * hw1
            c1 = w2 * hw0 - w0 * hw2
            c2 = w0 * hw1 - w1 * hw0
            e = math.exp(-lam * params[P_DT])
            g = 1.0 - e
            # zdot = -lam (z + f), f = lam J w - w x Jw + u  =>  z+ = e z - (1 - e) f
            state[S_Z] = e * state[S_Z] - g * (lam * hw0 - c0 + tau_prev[0])
            state[S_Z + 1] = e * state[S_Z + 1] - g * (lam * hw1 - c1 + tau_prev[1])
            state[S_Z + 2] = e * state[S_Z + 2] - g * (lam * hw2 - c2 + tau_prev[2])
        dh0 = state[S_Z] + lam * j0 * gyro[0]
        dh1 = state[S_Z + 1] + lam * j1 * gyro[1]
        dh2 = state[S_Z + 2] + lam * j2 * gyro[2]
        state[S_WPREV] = gyro[0]
        state[S_WPREV + 1] = gyro[1]
        state[S_WPREV + 2] = gyro[2]
    state[S_DHAT] = dh0
    state[S_DHAT + 1] = dh1
    state[S_DHAT + 2] = dh2
    out_tau[0] = b * y0 - a * gyro[0] - dh0
    out_tau[1] = b * y1 - a * gyro[1] - dh1
    out_tau[2] = b * y2 - a * gyro[2] - dh2


@kernel
def hinf_family_batch(
    gyro: np.ndarray,
    quat: np.ndarray,
    qref: np.ndarray,
    tau_prev: np.ndarray,
    params: np.ndarray,
    state: np.ndarray,
    out_tau: np.ndarray,
) -> None:
    """:func:`hinf_family_update` over a leading batch axis (arrays (B, ...))."""
    for k in range(gyro.shape[0]):
        hinf_family_update(gyro[k], quat[k], qref[k], tau_prev[k], params, state[k], out_tau[k])


@kernel
def hinf_law(obs: np.ndarray, params: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """``hinf`` (eq. 10) or ``composite`` (eq. 14) as a compiled law; rows as declared above."""
    tau = stack_empty(3)
    hinf_family_update(
        obs[OBS_GYRO : OBS_GYRO + 3],
        obs[OBS_QUAT : OBS_QUAT + 4],
        obs[OBS_QUAT_REF : OBS_QUAT_REF + 4],
        obs[OBS_TAU_PREV : OBS_TAU_PREV + 3],
        params,
        state,
        tau,
    )
    for j in range(3):
        out[OUT_TORQUE + j] = tau[j]
        out[OUT_DHAT + j] = state[S_DHAT + j]


class _HinfFamily(Controller):
    #: the parameter-row slots the class fills itself (not fields of its Params)
    _fill: ClassVar[dict[str, float]] = {}
    params: HinfParams

    def __init__(self, params: HinfParams, *, dt: float, batch_size: int = 1) -> None:
        super().__init__(params, dt=dt, batch_size=batch_size)
        self._kparams = HINF_PARAMS.pack(params, dt=self.dt, **self._fill)
        self._state = np.zeros((self.batch_size, HINF_STATE.size))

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
        hinf_family_batch(gyro, quat, qref, tau_prev, self._kparams, self._state, out)
        dhat = self._state[:, S_DHAT : S_DHAT + 3].copy() if self.has_observer else None
        return Command(torque_body=out, dhat_body=dhat)

    def nominal_inertia(self) -> np.ndarray:
        """The nominal J the gains were checked against [kg m^2]."""
        return np.array(self.params.inertia_nominal)

    def compiled(self) -> CompiledLaw:
        """The same law as :meth:`compute`, as the loop's compiled kernel."""
        return CompiledLaw(hinf_law, self._kparams.copy(), HINF_STATE.size)


@CONTROLLERS.register("hinf")
class HinfController(_HinfFamily):
    """Nonlinear H-infinity attitude law, eq. (10): u = b Y - a omega (a geometric PD law)."""

    Params = HinfParams
    _fill: ClassVar[dict[str, float]] = {"lambda_": 0.0, "observer": 0.0}


@CONTROLLERS.register("composite")
class CompositeController(_HinfFamily):
    """Composite law, eq. (14): u = b Y - a omega - dhat, with the corrected NDO (11)-(12)."""

    Params = CompositeParams
    has_observer = True
    _fill: ClassVar[dict[str, float]] = {"observer": 1.0}
