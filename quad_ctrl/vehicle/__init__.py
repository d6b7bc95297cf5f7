"""Any quadrotor MJCF as the testbed's vehicle: load, check, complete with MjSpec, and read back.

A vehicle is one MJCF file (a shipped name such as ``x2_class`` or a path). :func:`build_model`
loads it, checks that it is a quadrotor the testbed can fly, and adds with MjSpec what the
testbed needs and the file lacks:

* position and velocity sensors on the IMU site (``pos``, ``vel``);
* three ideal body-torque actuators at the centre of mass (``torque_x/y/z``);
* for the test stand, a ball joint **at the body's centre of mass** (whatever the body origin);
* a tracking camera ``track`` and a 1280x720 offscreen framebuffer;
* the ``hover`` keyframe (level, body at 1 m, rotors at hover thrust).

The compiled model always uses the canonical names (actuators ``rotor1..4`` and
``torque_x/y/z``; sensors ``gyro``, ``accel``, ``quat``, ``pos``, ``vel``): rotor actuators and
sensors the file names otherwise (``[vehicle.names]``) are renamed. The body keeps its name.
What was added, the file's names and its own rotor time constant are stored in the compiled
model (a custom text ``quad_ctrl``, JSON), so :meth:`QuadModel.from_model` recovers them.

Files are refused with a :class:`~quad_ctrl.errors.ConfigError` that names the file, the
element and the fix: not found or not parsable, no free-floating body, other joints, not four
rotor actuators, a rotor that is not a site-transmission thrust motor, a ctrlrange allowing
negative thrust, an allocation of rank < 4 (which rotors carry which yaw sign), missing or
misnamed elements (the ``[vehicle.names]`` key and the names the file has). Menagerie's
Crazyflie form (one body thrust and three body moments, ``cf2.xml``) is read as the wrench
form (:mod:`~quad_ctrl.vehicle.wrench`, flown with ``actuation = "wrench"``): its actuators are
named ``thrust``, ``moment_x/y/z`` and stand where the rotors would (``QuadModel.rotor_ids``).

Modules, one job each:

=================================================  ==============================================
:mod:`~quad_ctrl.vehicle.constants`                canonical names, shipped vehicles, enum tables
:mod:`~quad_ctrl.vehicle.resolve`                  shipped names, paths, SHA-256 of the MJCF text
:mod:`~quad_ctrl.vehicle.mjcf_files`               the MJCF and the files it names, read bounded
:mod:`~quad_ctrl.vehicle.mjcf`                     loading and compiling a file; missing assets
:mod:`~quad_ctrl.vehicle.geometry`                 site frames, allocation, composite inertia
:mod:`~quad_ctrl.vehicle.checks`                   the refusals: names, body, rotors, rank, sensors
:mod:`~quad_ctrl.vehicle.wrench`                   the wrench form: thrust and moments, limits
:mod:`~quad_ctrl.vehicle.checked`                  the first compile of a file, checked and cached
:mod:`~quad_ctrl.vehicle.build`                    the MjSpec edits and :func:`build_model`
:mod:`~quad_ctrl.vehicle.model_cache`              compiled models kept as MJB, by exact inputs
:mod:`~quad_ctrl.vehicle.quadmodel`                :class:`QuadModel`, :class:`VehicleInfo`
:mod:`~quad_ctrl.vehicle.inspection`               :func:`inspect_vehicle` (load-time numbers)
:mod:`~quad_ctrl.vehicle.aero`                     the drag a run flies with (``[vehicle] drag``)
:mod:`~quad_ctrl.vehicle.authority`                torque authority per axis (a linear programme)
=================================================  ==============================================

The names in ``__all__`` are the package's public API; everything else is imported from the
module that defines it.
"""

from quad_ctrl.vehicle.build import base_inertia, build_model, build_vehicle
from quad_ctrl.vehicle.constants import (
    DEFAULT_NAMES,
    NAME_KEYS,
    ROTORS,
    SHIPPED_VEHICLES,
    TORQUES,
)
from quad_ctrl.vehicle.inspection import inspect_vehicle
from quad_ctrl.vehicle.quadmodel import QuadModel, VehicleInfo
from quad_ctrl.vehicle.resolve import resolve_vehicle, shipped_vehicles

__all__ = [
    "DEFAULT_NAMES",
    "NAME_KEYS",
    "ROTORS",
    "SHIPPED_VEHICLES",
    "TORQUES",
    "QuadModel",
    "VehicleInfo",
    "base_inertia",
    "build_model",
    "build_vehicle",
    "inspect_vehicle",
    "resolve_vehicle",
    "shipped_vehicles",
]
