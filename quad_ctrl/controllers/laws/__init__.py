"""The built-in attitude laws, one module each: its ``Params``, numpy form and compiled form.

* :mod:`.hinf`: ``hinf`` (the paper's eq. 10) and ``composite`` (eq. 14, with the NDO), one
  family with one kernel;
* :mod:`.pid`: ``pid``, per-axis PID on the rotation-vector error;
* :mod:`.geometric`: ``geometric``, Lee, Leok and McClamroch 2010;
* :mod:`.lqr`: ``lqr``, the hover LQR (its gain from the Riccati equation);
* :mod:`.attitude_error`: the rotation-vector error and the reference's body rate that ``pid``
  and ``lqr`` share, numpy and compiled.

In each law module, top to bottom: the ``Params`` class (each field that goes into the compiled
law's parameter row carries its :class:`~quad_ctrl.controllers.packing.Slot`), the rows built
from those declarations (``*_PARAMS``, ``*_STATE``: :mod:`quad_ctrl.controllers.packing`) with
the kernel's offsets, the compiled law (``*_law``, the contract of
:mod:`quad_ctrl.controllers.kernel_api`), then the controller class, whose ``compute`` is the
numpy form and whose ``compiled()`` packs the row. The contract the laws implement is
:mod:`quad_ctrl.controllers.base`; the rotation kernels they share are
:mod:`quad_ctrl.controllers.rotation_kernels`. Importing this package registers the laws.
"""

from quad_ctrl.controllers.laws.attitude_error import error_rotvec_into
from quad_ctrl.controllers.laws.geometric import GeometricController, GeometricParams, geometric_law
from quad_ctrl.controllers.laws.hinf import (
    CompositeController,
    CompositeParams,
    HinfController,
    HinfParams,
    hinf_law,
)
from quad_ctrl.controllers.laws.lqr import LQRController, LQRParams, lqr_law
from quad_ctrl.controllers.laws.pid import PIDController, PIDParams, pid_law

__all__ = [
    "CompositeController",
    "CompositeParams",
    "GeometricController",
    "GeometricParams",
    "HinfController",
    "HinfParams",
    "LQRController",
    "LQRParams",
    "PIDController",
    "PIDParams",
    "error_rotvec_into",
    "geometric_law",
    "hinf_law",
    "lqr_law",
    "pid_law",
]
