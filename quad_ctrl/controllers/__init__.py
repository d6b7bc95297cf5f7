"""Attitude controllers: the contract, the registry and the built-in laws (:mod:`.laws`)."""

from quad_ctrl.controllers.base import Command, Controller, ControllerParams, Observation
from quad_ctrl.controllers.laws import CompositeController, HinfController  # registers them all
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
