"""Attitude controllers: the contract, the registry and the built-ins (``hinf``, ``composite``)."""

from quad_ctrl.controllers import baselines as _baselines  # noqa: F401  (registers built-ins)
from quad_ctrl.controllers import hinf as _hinf  # noqa: F401
from quad_ctrl.controllers.base import Command, Controller, ControllerParams, Observation
from quad_ctrl.controllers.hinf import CompositeController, HinfController
from quad_ctrl.controllers.registry import CONTROLLERS

__all__ = [
    "CONTROLLERS",
    "Command",
    "CompositeController",
    "Controller",
    "ControllerParams",
    "HinfController",
    "Observation",
]
