"""The compiled controller contract: a numba kernel the closed loop calls with no Python per step.

A controller may give the loop its law as a numba ``@njit`` function

    law(obs: float64[:], params: float64[:], state: float64[:], out: float64[:]) -> None

by returning a :class:`CompiledLaw` from :meth:`Controller.compiled`. The loop calls it at every
control step of every vehicle, single run or batch, inside its own compiled code:

* ``obs`` (read only, :data:`OBS_LEN` values) is what the flight computer knows, laid out by the
  ``OBS_*`` offsets below (the same quantities as :class:`~quad_ctrl.controllers.Observation`);
* ``params`` is the controller's parameter vector (the ``params`` of its CompiledLaw, one copy
  per vehicle, never written);
* ``state`` is the controller's own memory (``state_size`` values per vehicle, zero at the start
  of every run; e.g. an observer or an integrator);
* ``out`` (:data:`OUT_LEN` values, then one per extra signal) receives the command, laid out by
  the ``OUT_*`` offsets. The loop zeroes its ``OUT_LEN`` values before every call (and sets
  each extra signal to NaN, so one the law does not write ends the run as
  ``controller_nonfinite``, naming it), so a law that only writes
  ``OUT_TORQUE`` commands a torque with no disturbance estimate and the scenario's collective
  thrust. A controller that declares extra signals (``Controller.extra_signals``, n names)
  gets ``out`` of ``OUT_LEN + n`` values and writes signal j to ``out[OUT_EXTRA + j]`` (in the
  order of the names); the loop logs them per control step (a non-finite one ends the run as
  ``controller_nonfinite``, naming it) and never reads them otherwise. A law with none gets
  ``OUT_LEN`` values, as before, and pays nothing for the feature. numba does not check
  bounds: writing past the declared signals corrupts the loop's memory.

The numpy form (:meth:`Controller.compute`) and the compiled form of a controller must give the
same command; the built-ins and the example plugin test that they do.

Speed: decorate the law with :func:`quad_ctrl.controllers.jit.kernel` (``numba.njit(cache=True)``
without numba's runtime, as the loop's own kernels) and take temporaries from its
``stack_empty(n)``; a plain ``@numba.njit`` law also works, paying an atomic reference count per
array argument and view and a heap allocation per ``np.empty``. In a batch the law runs on the
batch's threads, several vehicles at once: it must not write anything but ``state`` and ``out``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quad_ctrl.slots import Slot, offsets

__all__ = ["KIND_RATE", "KIND_TORQUE", "OBS", "OUT", "OUT_EXTRA", "CompiledLaw"]

# fmt: off
# --- obs: what the controller sees at one control step (field: the Observation field) -------
OBS: tuple[Slot, ...] = (
    Slot("OBS_GYRO", 3, "gyro reading, body frame [rad/s] (noise and bias included)",
         "gyro_body"),
    Slot("OBS_QUAT", 4, "attitude it sees (sensor or estimator), body to world, (w, x, y, z)",
         "quat_wxyz"),
    Slot("OBS_ACCEL", 3, "accelerometer reading (specific force), body frame [m/s^2]",
         "accel_body"),
    Slot("OBS_TAU_PREV", 3, "torque actually applied over the previous control period [N m]",
         "torque_applied_body"),
    Slot("OBS_QUAT_REF", 4, "attitude reference, body to world, (w, x, y, z)", "quat_ref_wxyz"),
    Slot("OBS_OMEGA_REF", 3, "body-rate feed-forward of the reference [rad/s] (zeros: none)",
         "omega_ref_body"),
    Slot("OBS_ALPHA_REF", 3, "angular-acceleration feed-forward, body frame [rad/s^2]",
         "alpha_ref_body"),
    Slot("OBS_T", 1, "simulation time of this control step [s] (Observation.t, a scalar)"),
    Slot("OBS_DT", 1, "control period [s] (Observation.dt, a scalar)"),
)

# --- out: the command -------------------------------------------------------------------------
OUT: tuple[Slot, ...] = (
    Slot("OUT_TORQUE", 3, "requested body torque [N m] (used when OUT_KIND = KIND_TORQUE)"),
    Slot("OUT_DHAT", 3, "disturbance estimate, body frame [N m] (logged; zeros without an "
                        "observer)"),
    Slot("OUT_RATE", 3, "body-rate command [rad/s] (used when OUT_KIND = KIND_RATE)"),
    Slot("OUT_THRUST", 1, "collective thrust [N] (used when OUT_HAS_THRUST = 1)"),
    Slot("OUT_KIND", 1, "KIND_TORQUE (0) or KIND_RATE (1)"),
    Slot("OUT_HAS_THRUST", 1, "1 to override the scenario's collective thrust, else 0"),
)
# fmt: on

#: the slots' offsets and ``OBS_LEN``/``OUT_LEN``, made from the tables and bound as this
#: module's constants: OBS_GYRO 0, OBS_QUAT 3, OBS_ACCEL 7, OBS_TAU_PREV 10, OBS_QUAT_REF 13,
#: OBS_OMEGA_REF 17, OBS_ALPHA_REF 20, OBS_T 23, OBS_DT 24, OBS_LEN 25; OUT_TORQUE 0,
#: OUT_DHAT 3, OUT_RATE 6, OUT_THRUST 9, OUT_KIND 10, OUT_HAS_THRUST 11, OUT_LEN 12
#: (tests/test_layout.py checks these numbers)
OFFSETS: dict[str, int] = {**offsets("OBS", OBS), **offsets("OUT", OUT)}
globals().update(OFFSETS)
__all__ += sorted(OFFSETS)  # the generated names: OBS_GYRO, ..., OUT_LEN
#: (n) the controller's extra signals, in the order of its extra_signals
OUT_EXTRA = OFFSETS["OUT_LEN"]

KIND_TORQUE = 0.0
KIND_RATE = 1.0


@dataclass(frozen=True)
class CompiledLaw:
    """A controller's law as a numba kernel, with its parameters and state size.

    Attributes:
        update: an ``@numba.njit`` function ``(obs, params, state, out) -> None`` (see module
            docstring); pass ``cache=True`` so it is compiled once per machine.
        params: (P,) float64 parameter vector given to every call (copied per vehicle).
        state_size: number of float64 state values per vehicle (>= 0), zero at each start.
    """

    update: Callable[..., Any]
    params: NDArray[np.float64]
    state_size: int

    def __post_init__(self) -> None:
        p = np.ascontiguousarray(self.params, dtype=np.float64)
        if p.ndim != 1:
            raise ValueError(f"CompiledLaw.params must be 1-D, got shape {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError("CompiledLaw.params must be finite")
        if not isinstance(self.state_size, int) or self.state_size < 0:
            raise ValueError(f"CompiledLaw.state_size must be an int >= 0, got {self.state_size!r}")
        if not hasattr(self.update, "py_func"):
            raise TypeError("CompiledLaw.update must be a numba @njit function")
        object.__setattr__(self, "params", p)
