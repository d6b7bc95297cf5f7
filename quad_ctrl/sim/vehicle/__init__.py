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
Crazyflie form (one body thrust and three body moments, ``cf2.xml``) is refused naming the
form: the testbed's mixer, saturation, motor lag and rotor faults need four rotors.

Modules, one job each:

=================================================  ==============================================
:mod:`~quad_ctrl.sim.vehicle.constants`            canonical names, shipped vehicles, enum tables
:mod:`~quad_ctrl.sim.vehicle.resolve`              shipped names, paths, SHA-256 of the MJCF text
:mod:`~quad_ctrl.sim.vehicle.mjcf`                 loading and compiling a file; missing assets
:mod:`~quad_ctrl.sim.vehicle.geometry`             site frames, allocation, composite inertia
:mod:`~quad_ctrl.sim.vehicle.checks`               the refusals: names, body, rotors, rank, sensors
:mod:`~quad_ctrl.sim.vehicle.checked`              the first compile of a file, checked and cached
:mod:`~quad_ctrl.sim.vehicle.build`                the MjSpec edits and :func:`build_model`
:mod:`~quad_ctrl.sim.vehicle.quadmodel`            :class:`QuadModel`, :class:`VehicleInfo`
:mod:`~quad_ctrl.sim.vehicle.inspection`           :func:`inspect_vehicle` (load-time numbers)
=================================================  ==============================================

This package is also ``quad_ctrl.vehicle`` and ``quad_ctrl.model`` (the same module object). It
re-exports every name the single module held; assigning one here also sets it in the
submodules that use it.
"""

from quad_ctrl._compat import forward_patches
from quad_ctrl.errors import ConfigError as ConfigError
from quad_ctrl.paths import models_dir as models_dir
from quad_ctrl.sim.vehicle.build import _build as _build
from quad_ctrl.sim.vehicle.build import _compile_final as _compile_final
from quad_ctrl.sim.vehicle.build import _copy_for_inertia as _copy_for_inertia
from quad_ctrl.sim.vehicle.build import _sensor_site_name as _sensor_site_name
from quad_ctrl.sim.vehicle.build import _site_pos as _site_pos
from quad_ctrl.sim.vehicle.build import base_inertia as base_inertia
from quad_ctrl.sim.vehicle.build import build_model as build_model
from quad_ctrl.sim.vehicle.build import build_vehicle as build_vehicle
from quad_ctrl.sim.vehicle.checked import _check_file as _check_file
from quad_ctrl.sim.vehicle.checked import _Checked as _Checked
from quad_ctrl.sim.vehicle.checked import _checked as _checked
from quad_ctrl.sim.vehicle.checks import _check_rotors as _check_rotors
from quad_ctrl.sim.vehicle.checks import _check_sensor as _check_sensor
from quad_ctrl.sim.vehicle.checks import _find_body as _find_body
from quad_ctrl.sim.vehicle.checks import _is_wrench_form as _is_wrench_form
from quad_ctrl.sim.vehicle.checks import _list as _list
from quad_ctrl.sim.vehicle.checks import _names as _names
from quad_ctrl.sim.vehicle.checks import _obj_names as _obj_names
from quad_ctrl.sim.vehicle.checks import _rank_message as _rank_message
from quad_ctrl.sim.vehicle.checks import _thrust_like as _thrust_like
from quad_ctrl.sim.vehicle.constants import _DYN_NAMES as _DYN_NAMES
from quad_ctrl.sim.vehicle.constants import _INTEGRATORS as _INTEGRATORS
from quad_ctrl.sim.vehicle.constants import _META as _META
from quad_ctrl.sim.vehicle.constants import _SENSOR_KIND as _SENSOR_KIND
from quad_ctrl.sim.vehicle.constants import _SENSOR_TYPES as _SENSOR_TYPES
from quad_ctrl.sim.vehicle.constants import DEFAULT_NAMES as DEFAULT_NAMES
from quad_ctrl.sim.vehicle.constants import F64 as F64
from quad_ctrl.sim.vehicle.constants import HOVER_HEIGHT as HOVER_HEIGHT
from quad_ctrl.sim.vehicle.constants import NAME_KEYS as NAME_KEYS
from quad_ctrl.sim.vehicle.constants import ROTORS as ROTORS
from quad_ctrl.sim.vehicle.constants import SENSORS as SENSORS
from quad_ctrl.sim.vehicle.constants import SHIPPED_VEHICLES as SHIPPED_VEHICLES
from quad_ctrl.sim.vehicle.constants import TORQUES as TORQUES
from quad_ctrl.sim.vehicle.constants import Mount as Mount
from quad_ctrl.sim.vehicle.geometry import _allocation as _allocation
from quad_ctrl.sim.vehicle.geometry import _composite as _composite
from quad_ctrl.sim.vehicle.geometry import _in_vehicle as _in_vehicle
from quad_ctrl.sim.vehicle.geometry import _is_ancestor as _is_ancestor
from quad_ctrl.sim.vehicle.geometry import _named as _named
from quad_ctrl.sim.vehicle.geometry import _quat2mat as _quat2mat
from quad_ctrl.sim.vehicle.geometry import _site_in_body as _site_in_body
from quad_ctrl.sim.vehicle.inspection import _inspect as _inspect
from quad_ctrl.sim.vehicle.inspection import inspect_vehicle as inspect_vehicle
from quad_ctrl.sim.vehicle.mjcf import _compile as _compile
from quad_ctrl.sim.vehicle.mjcf import _drop_missing_assets as _drop_missing_assets
from quad_ctrl.sim.vehicle.mjcf import _geom_mass_matters as _geom_mass_matters
from quad_ctrl.sim.vehicle.mjcf import _load_spec as _load_spec
from quad_ctrl.sim.vehicle.mjcf import _oneline as _oneline
from quad_ctrl.sim.vehicle.quadmodel import QuadModel as QuadModel
from quad_ctrl.sim.vehicle.quadmodel import VehicleInfo as VehicleInfo
from quad_ctrl.sim.vehicle.quadmodel import _drag as _drag
from quad_ctrl.sim.vehicle.quadmodel import _k_flap as _k_flap
from quad_ctrl.sim.vehicle.quadmodel import _meta as _meta
from quad_ctrl.sim.vehicle.quadmodel import _numeric as _numeric
from quad_ctrl.sim.vehicle.resolve import _Resolved as _Resolved
from quad_ctrl.sim.vehicle.resolve import model_sha256 as model_sha256
from quad_ctrl.sim.vehicle.resolve import resolve_vehicle as resolve_vehicle
from quad_ctrl.sim.vehicle.resolve import shipped_vehicles as shipped_vehicles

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

forward_patches(__name__)
