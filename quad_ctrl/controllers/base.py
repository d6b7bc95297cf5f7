"""The controller contract: typed parameters, batched observations in, body torque out.

A controller sees only what a flight computer would: the IMU's gyro and accelerometer, the
attitude quaternion sensor, the torque actually applied over the previous control period, the
attitude reference and the control period. It never reads MuJoCo's qpos/qvel.

Every array carries a leading batch axis ``B`` (``B = 1`` for a single run) so the same code
can be evaluated for many vehicles at once.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict

from quad_ctrl.controllers.kernel_api import CompiledLaw

__all__ = ["Command", "CompiledLaw", "Controller", "ControllerParams", "Observation"]

F64 = NDArray[np.float64]


class ControllerParams(BaseModel):
    """Base of every controller's parameter schema (strict: no coercion, no unknown keys).

    Subclasses declare fields with units in their descriptions; the scenario loader validates
    the scenario's ``[controllers.<label>]`` table against it.
    """

    model_config = ConfigDict(
        strict=True, extra="forbid", frozen=True, allow_inf_nan=False, populate_by_name=False
    )


@dataclass(frozen=True, slots=True)
class Observation:
    """What a controller receives at one control step (arrays with leading batch axis B).

    Attributes:
        gyro_body: (B, 3) body angular rate from the gyro [rad/s].
        quat_wxyz: (B, 4) attitude from the quaternion sensor, body to world.
        accel_body: (B, 3) specific force from the accelerometer [m/s^2].
        torque_applied_body: (B, 3) torque actually applied over the previous control period
            (after saturation) [N m]; zeros at the first step.
        quat_ref_wxyz: (B, 4) attitude reference (identity by default).
        dt: control period [s].
        t: simulation time of this control step [s].
        omega_ref_body: (B, 3) body-rate feed-forward of the reference [rad/s] (zeros for a
            constant reference).
        alpha_ref_body: (B, 3) angular-acceleration feed-forward [rad/s^2] (zeros likewise).
    """

    gyro_body: F64
    quat_wxyz: F64
    accel_body: F64
    torque_applied_body: F64
    quat_ref_wxyz: F64
    dt: float
    t: float
    omega_ref_body: F64 | None = None
    alpha_ref_body: F64 | None = None


@dataclass(frozen=True, slots=True)
class Command:
    """A controller's output: a body torque, or body rates for the runner's inner rate loop.

    Attributes:
        torque_body: (B, 3) requested body torque [N m] (None when ``rate_body`` is given).
        dhat_body: (B, 3) disturbance estimate [N m], or None without an observer.
        rate_body: (B, 3) body-rate command [rad/s]; the runner's inner rate loop turns it into
            torque, tau = J_rate k_rate (rate_body - gyro) (``[rate_loop]`` of the scenario).
        thrust: (B,) collective thrust [N] overriding the scenario's (fixed or altitude-hold)
            collective for rotor actuation, or None.
    """

    torque_body: F64 | None = None
    dhat_body: F64 | None = None
    rate_body: F64 | None = None
    thrust: F64 | None = None

    def __post_init__(self) -> None:
        if (self.torque_body is None) == (self.rate_body is None):
            raise ValueError("a Command needs exactly one of torque_body and rate_body")


class Controller(ABC):
    """Base class of attitude controllers.

    Subclasses set ``Params`` (a :class:`ControllerParams` subclass) and implement
    :meth:`reset` and :meth:`compute`. Register with
    ``@CONTROLLERS.register("name")`` or the ``quad_ctrl.controllers`` entry-point group.

    Args:
        params: validated parameters.
        dt: control period [s].
        batch_size: number of vehicles evaluated together.
    """

    Params: ClassVar[type[ControllerParams]] = ControllerParams
    #: True if the controller estimates the disturbance (``Command.dhat_body`` is set).
    has_observer: ClassVar[bool] = False
    #: Parameters a generic test (or a user trying the plugin) can build the controller with,
    #: e.g. ``{"kp": 0.8, "kd": 0.1}``; a plugin whose ``Params`` has required keys should declare
    #: them. ``None``: none declared (quad_ctrl's own test suite then skips generic plugin tests).
    example_params: ClassVar[dict[str, Any] | None] = None

    def __init__(self, params: ControllerParams, *, dt: float, batch_size: int = 1) -> None:
        if not isinstance(params, self.Params):
            raise TypeError(f"{type(self).__name__} needs {self.Params.__name__}")
        self.params = params
        self.dt = float(dt)
        self.batch_size = int(batch_size)

    @abstractmethod
    def reset(self) -> None:
        """Forget all internal state (called before every run)."""

    @abstractmethod
    def compute(self, obs: Observation) -> Command:
        """The command for one control step."""

    def nominal_inertia(self) -> F64 | None:
        """The controller's model of the diagonal inertia [kg m^2] (x, y, z), if it has one."""
        return None

    def compiled(self) -> CompiledLaw | None:
        """The law as a numba kernel (:mod:`quad_ctrl.controllers.kernel_api`), or None.

        With a kernel the closed loop runs the law inside its compiled code (no Python per
        step); without one it calls :meth:`compute` once per control step for the whole batch.
        """
        return None
