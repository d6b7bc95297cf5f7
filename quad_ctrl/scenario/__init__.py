"""Scenario files (TOML): the strict schema, loading, and error messages with file, key and line.

A scenario is data: it is parsed with :mod:`tomllib` and validated by pydantic in strict mode
(no coercion of ``"0.002"`` or ``true`` into numbers, no unknown keys, no NaN/inf). Nothing in it
is evaluated or unpickled. Every error is a :class:`~quad_ctrl.errors.ConfigError` whose message
names the file, the key path, the bad value and, where it can be found, the line.

Modules, one job each:

=================================================  ==============================================
:mod:`~quad_ctrl.scenario.schema_common`           strict base model, constrained numbers
:mod:`~quad_ctrl.scenario.schema_vehicle`          vehicle and hardware tables (physics, control,
                                                   vehicle, plant, initial, rotors, faults,
                                                   sensors)
:mod:`~quad_ctrl.scenario.schema_flight`           reference, altitude, position, rate_loop
:mod:`~quad_ctrl.scenario.schema`                  the top level ``ScenarioFile``; acceptance,
                                                   limits, metrics
:mod:`~quad_ctrl.scenario.model`                   the validated ``Scenario`` and its entries
:mod:`~quad_ctrl.scenario.messages`                error messages with file, key path and line
:mod:`~quad_ctrl.scenario.resolve`                 vehicle-relative terms made numbers; plant checks
:mod:`~quad_ctrl.scenario.loading`                 ``load_scenario``, ``parse_scenario``,
                                                   ``scenario_from_data``
:mod:`~quad_ctrl.scenario.keyref`                  the README's key reference (also
                                                   ``python -m quad_ctrl.schema_doc``)
=================================================  ==============================================

This package re-exports every name the single module ``quad_ctrl.scenario`` held; assigning one
here (``monkeypatch.setattr(quad_ctrl.scenario, "scenario_from_data", ...)``) also sets it in the
submodules that use it.
"""

from quad_ctrl._compat import forward_patches
from quad_ctrl.controllers import CONTROLLERS as CONTROLLERS
from quad_ctrl.controllers import ControllerParams as ControllerParams
from quad_ctrl.disturbances import DISTURBANCES as DISTURBANCES
from quad_ctrl.disturbances import DisturbanceParams as DisturbanceParams
from quad_ctrl.errors import ConfigError as ConfigError
from quad_ctrl.errors import UnknownPluginError as UnknownPluginError
from quad_ctrl.paths import resolve_scenario as resolve_scenario
from quad_ctrl.paths import shipped_scenarios as shipped_scenarios
from quad_ctrl.scenario.loading import _MAX_BYTES as _MAX_BYTES
from quad_ctrl.scenario.loading import load_scenario as load_scenario
from quad_ctrl.scenario.loading import parse_scenario as parse_scenario
from quad_ctrl.scenario.loading import scenario_from_data as scenario_from_data
from quad_ctrl.scenario.messages import _HEADER as _HEADER
from quad_ctrl.scenario.messages import _clean_loc as _clean_loc
from quad_ctrl.scenario.messages import _fmt_loc as _fmt_loc
from quad_ctrl.scenario.messages import _raise_validation as _raise_validation
from quad_ctrl.scenario.messages import _short as _short
from quad_ctrl.scenario.messages import _tuplify as _tuplify
from quad_ctrl.scenario.messages import _where as _where
from quad_ctrl.scenario.messages import find_line as find_line
from quad_ctrl.scenario.messages import validation_messages as validation_messages
from quad_ctrl.scenario.model import ControllerSpec as ControllerSpec
from quad_ctrl.scenario.model import DisturbanceSpec as DisturbanceSpec
from quad_ctrl.scenario.model import Scenario as Scenario
from quad_ctrl.scenario.resolve import _check_limits as _check_limits
from quad_ctrl.scenario.resolve import _check_plant as _check_plant
from quad_ctrl.scenario.resolve import _looks_like_path as _looks_like_path
from quad_ctrl.scenario.resolve import _plant_inertia as _plant_inertia
from quad_ctrl.scenario.resolve import _relative_disturbance as _relative_disturbance
from quad_ctrl.scenario.resolve import _resolve_vehicle as _resolve_vehicle
from quad_ctrl.scenario.resolve import _tune_controller as _tune_controller
from quad_ctrl.scenario.schema import Acceptance as Acceptance
from quad_ctrl.scenario.schema import Limits as Limits
from quad_ctrl.scenario.schema import MetricsCfg as MetricsCfg
from quad_ctrl.scenario.schema import ScenarioFile as ScenarioFile
from quad_ctrl.scenario.schema_common import NonNeg as NonNeg
from quad_ctrl.scenario.schema_common import Positive as Positive
from quad_ctrl.scenario.schema_common import Vec3 as Vec3
from quad_ctrl.scenario.schema_common import _Strict as _Strict
from quad_ctrl.scenario.schema_flight import _REFERENCE_KEYS as _REFERENCE_KEYS
from quad_ctrl.scenario.schema_flight import POSITION_REFERENCES as POSITION_REFERENCES
from quad_ctrl.scenario.schema_flight import Altitude as Altitude
from quad_ctrl.scenario.schema_flight import Position as Position
from quad_ctrl.scenario.schema_flight import RateLoop as RateLoop
from quad_ctrl.scenario.schema_flight import Reference as Reference
from quad_ctrl.scenario.schema_flight import ReferenceType as ReferenceType
from quad_ctrl.scenario.schema_vehicle import Control as Control
from quad_ctrl.scenario.schema_vehicle import Fault as Fault
from quad_ctrl.scenario.schema_vehicle import Initial as Initial
from quad_ctrl.scenario.schema_vehicle import Physics as Physics
from quad_ctrl.scenario.schema_vehicle import Plant as Plant
from quad_ctrl.scenario.schema_vehicle import Rotors as Rotors
from quad_ctrl.scenario.schema_vehicle import Sensors as Sensors
from quad_ctrl.scenario.schema_vehicle import Vehicle as Vehicle
from quad_ctrl.scenario.schema_vehicle import VehicleNames as VehicleNames

__all__ = ["Scenario", "ScenarioFile", "load_scenario", "parse_scenario", "scenario_from_data"]

forward_patches(__name__)
