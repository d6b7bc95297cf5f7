"""quad_ctrl: a MuJoCo quadrotor testbed for robust attitude control.

Python API::

    from quad_ctrl import load_scenario, run
    scenario = load_scenario("paper")     # a shipped name, or a path such as "my.toml"
    result = run(scenario, "composite")   # RunResult
    print(result.termination, result.metrics.iae)

The version is ``quad_ctrl.__version__``, the one place it is kept (pyproject.toml reads it).
"""

import os as _os
import sys as _sys

# MUJOCO_GL is not set here: EGL loaded beside CUDA torch's triton segfaults (issue 24). What
# renders selects EGL right before its first renderer (quad_ctrl.headless_gl); a user's own
# MUJOCO_GL wins.


def _launched_as_cli() -> bool:
    """Whether this process is the ``quad-ctrl`` console script or ``python -m quad_ctrl.cli``."""
    argv = getattr(_sys, "orig_argv", [])
    pairs = zip(argv, [*argv[1:], ""], strict=True)
    as_module = any(a == "-mquad_ctrl.cli" or (a, b) == ("-m", "quad_ctrl.cli") for a, b in pairs)
    return as_module or _os.path.basename(_sys.argv[0] if _sys.argv else "") == "quad-ctrl"


def _default_action(signum: int, frame: object) -> None:
    """The operating system's default action for ``signum`` (the process ends by it)."""
    _signal.signal(signum, _signal.SIG_DFL)
    _os.kill(_os.getpid(), signum)


if _launched_as_cli():
    # Until quad-ctrl installs its handlers (quad_ctrl.signals), SIGINT has the operating
    # system's default action (the process ends, no traceback, nothing made) instead of
    # Python's KeyboardInterrupt, which would surface as a traceback from whatever import runs.
    # A Python handler, not SIG_DFL itself: a SIGINT that arrived just before this line and is
    # still pending in the interpreter would be dropped silently by SIG_DFL; this one kills.
    import signal as _signal

    _signal.signal(_signal.SIGINT, _default_action)

from quad_ctrl.errors import ConfigError, QuadCtrlError, UnknownPluginError  # noqa: E402

# Everything heavy (mujoco, numpy, numba) is imported on first use (PEP 562), so that
# ``quad-ctrl`` installs its signal handlers before those imports: a Ctrl-C during start-up
# then ends with 130 and no traceback (README "Reliability").
_LAZY = {
    "CONTROLLERS": "quad_ctrl.controllers",
    "Command": "quad_ctrl.controllers",
    "Controller": "quad_ctrl.controllers",
    "ControllerParams": "quad_ctrl.controllers",
    "Observation": "quad_ctrl.controllers",
    "DISTURBANCES": "quad_ctrl.disturbances",
    "Disturbance": "quad_ctrl.disturbances",
    "DisturbanceParams": "quad_ctrl.disturbances",
    "Metrics": "quad_ctrl.metrics",
    "Mixer": "quad_ctrl.sim.mixer",
    "QuadModel": "quad_ctrl.vehicle",
    "build_model": "quad_ctrl.vehicle",
    "RunResult": "quad_ctrl.sim.runner",
    "Simulation": "quad_ctrl.sim.runner",
    "run": "quad_ctrl.sim.runner",
    "run_scenario": "quad_ctrl.sim.runner",
    "run_many": "quad_ctrl.batch",
    "Scenario": "quad_ctrl.scenario",
    "load_scenario": "quad_ctrl.scenario",
    "parse_scenario": "quad_ctrl.scenario",
    "TuneResult": "quad_ctrl.studies.tune",
    "load_tune": "quad_ctrl.studies.tune",
    "tune": "quad_ctrl.studies.tune",
    "LinearLoop": "quad_ctrl.studies.margins",
    "linearize": "quad_ctrl.studies.margins.public",
    "ReportResult": "quad_ctrl.studies.report",
    "report": "quad_ctrl.studies.report",
}


def __getattr__(name: str) -> object:
    import importlib

    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'quad_ctrl' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__version__ = "0.9.0"

__all__ = [
    "CONTROLLERS",
    "DISTURBANCES",
    "Command",
    "ConfigError",
    "Controller",
    "ControllerParams",
    "Disturbance",
    "DisturbanceParams",
    "LinearLoop",
    "Metrics",
    "Mixer",
    "Observation",
    "QuadCtrlError",
    "QuadModel",
    "ReportResult",
    "RunResult",
    "Scenario",
    "Simulation",
    "TuneResult",
    "UnknownPluginError",
    "__version__",
    "build_model",
    "linearize",
    "load_scenario",
    "load_tune",
    "parse_scenario",
    "report",
    "run",
    "run_many",
    "run_scenario",
    "tune",
]
