"""quad_ctrl: a MuJoCo quadrotor testbed for robust attitude control.

Python API::

    from quad_ctrl import load_scenario, run
    scenario = load_scenario("paper")     # a shipped name, or a path such as "my.toml"
    result = run(scenario, "composite")   # RunResult
    print(result.termination, result.metrics.iae)

The version is ``quad_ctrl.__version__``, the one place it is kept (pyproject.toml reads it).
"""

import os as _os

# Headless by default: MuJoCo picks its GL backend when first imported (EGL works without a
# display, on Mesa's CPU renderer too). A user's own MUJOCO_GL wins.
_os.environ.setdefault("MUJOCO_GL", "egl")

from quad_ctrl.controllers import CONTROLLERS, Command, Controller, ControllerParams, Observation
from quad_ctrl.disturbances import DISTURBANCES, Disturbance, DisturbanceParams
from quad_ctrl.errors import ConfigError, QuadCtrlError, UnknownPluginError
from quad_ctrl.metrics import Metrics
from quad_ctrl.mixer import Mixer
from quad_ctrl.model import QuadModel, build_model
from quad_ctrl.runner import RunResult, Simulation, run, run_scenario
from quad_ctrl.scenario import Scenario, load_scenario, parse_scenario

__version__ = "0.3.0"

__all__ = [
    "CONTROLLERS",
    "DISTURBANCES",
    "Command",
    "ConfigError",
    "Controller",
    "ControllerParams",
    "Disturbance",
    "DisturbanceParams",
    "Metrics",
    "Mixer",
    "Observation",
    "QuadCtrlError",
    "QuadModel",
    "RunResult",
    "Scenario",
    "Simulation",
    "UnknownPluginError",
    "__version__",
    "build_model",
    "load_scenario",
    "parse_scenario",
    "run",
    "run_scenario",
]
