"""Shared fixtures and test-only plugins (registered once, under ``test_`` names)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from pydantic import Field, ValidationError, model_validator

os.environ.setdefault("MUJOCO_GL", "egl")

from quad_ctrl import CONTROLLERS, DISTURBANCES, Command, Controller, ControllerParams
from quad_ctrl.disturbances.base import Disturbance, DisturbanceParams

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
PAPER = SCENARIOS / "paper.toml"


class ScriptedParams(ControllerParams):
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    nan_after: float | None = Field(default=None, ge=0)
    raise_after: float | None = Field(default=None, ge=0)


class ScriptedController(Controller):
    """Constant torque; NaN after ``nan_after`` s; records every observation it sees."""

    Params = ScriptedParams
    params: ScriptedParams
    seen: ClassVar[list] = []

    def reset(self) -> None:
        ScriptedController.seen = []

    def compute(self, obs):
        ScriptedController.seen.append(obs)
        if self.params.raise_after is not None and obs.t >= self.params.raise_after - 1e-12:
            raise RuntimeError("plugin bug")
        tau = np.tile(np.asarray(self.params.torque, float), (obs.gyro_body.shape[0], 1))
        if self.params.nan_after is not None and obs.t >= self.params.nan_after - 1e-12:
            tau[:, 1] = np.nan
        return Command(torque_body=tau)


class NanAfterParams(DisturbanceParams):
    after: float = Field(ge=0)


class NanAfter(Disturbance):
    Params = NanAfterParams
    params: NanAfterParams

    def profile(self, tau):
        out = np.zeros((tau.shape[0], 3))
        out[tau + self.params.t_start >= self.params.after - 1e-12, 2] = np.nan
        return out


class RateParams(ControllerParams):
    k_att: float = Field(default=8.0, gt=0)
    thrust: float | None = Field(default=None, gt=0)


class RateController(Controller):
    """Cascade: body-rate command = -k_att e (rotation vector), for the runner's rate loop."""

    Params = RateParams
    params: RateParams

    def reset(self) -> None:
        pass

    def compute(self, obs):
        from quad_ctrl.controllers.laws.attitude_error import error_rotvec

        rate = -self.params.k_att * error_rotvec(obs.quat_wxyz, obs.quat_ref_wxyz)
        thrust = (
            None
            if self.params.thrust is None
            else np.full(obs.gyro_body.shape[0], self.params.thrust)
        )
        return Command(rate_body=rate, thrust=thrust)


class GainParams(ControllerParams):
    """A PD law with scalar gains; refuses k > 5 (Params), raises in compute for c > 0.5."""

    k: float = Field(default=0.2, gt=0)
    c: float = Field(default=0.02, gt=0)

    @model_validator(mode="after")
    def _cap(self) -> GainParams:
        if self.k > 5.0:
            raise ValueError("@k: k above 5 refused by the test law")
        return self


class GainController(Controller):
    """tau = -k theta - c omega (rotation-vector error); a bug for c > 0.5."""

    Params = GainParams
    params: GainParams

    def reset(self) -> None:
        pass

    def compute(self, obs):
        from quad_ctrl.controllers.laws.attitude_error import error_rotvec

        if self.params.c > 0.5:
            raise RuntimeError("test law bug for c > 0.5")
        e = error_rotvec(obs.quat_wxyz, obs.quat_ref_wxyz)
        return Command(torque_body=-self.params.k * e - self.params.c * obs.gyro_body)


if "test_rate" not in CONTROLLERS:
    CONTROLLERS.add("test_rate", RateController, origin="tests")
if "test_gain" not in CONTROLLERS:  # tests/test_tune.py: gains it refuses or raises for
    CONTROLLERS.add("test_gain", GainController, origin="tests")
if "test_scripted" not in CONTROLLERS:
    CONTROLLERS.add("test_scripted", ScriptedController, origin="tests")
if "test_nan_after" not in DISTURBANCES:
    DISTURBANCES.add("test_nan_after", NanAfter, origin="tests")


_OURS = ("quad_ctrl", "tests")


def example_params(name: str) -> dict:
    """The parameters a registered controller declares for generic tests (``{}`` if none)."""
    return dict(CONTROLLERS.get(name).example_params or {})


def _buildable(name: str) -> bool:
    cls = CONTROLLERS.get(name)
    try:
        cls.Params.model_validate(example_params(name))
    except ValidationError:
        return False
    return True


def contract_controllers(builtin_params: dict[str, dict]) -> list:
    """Controllers for the generic contract tests, as ``pytest.param`` s.

    quad_ctrl's own and the test plugins are built with ``builtin_params`` (or their defaults);
    a third-party plugin installed beside quad_ctrl is built with the ``example_params`` it
    declares, or skipped, with the reason shown, if it declares none and has required parameters.
    So the suite passes in a user's environment whatever plugins it holds.
    """
    cases = []
    for name in CONTROLLERS.names():
        if CONTROLLERS.origin(name) in _OURS or name in builtin_params or _buildable(name):
            cases.append(pytest.param(name, id=name))
        else:
            reason = (
                f"plugin controller {name!r} ({CONTROLLERS.origin(name)}) declares no "
                "example_params and needs parameters"
            )
            cases.append(pytest.param(name, id=name, marks=pytest.mark.skip(reason=reason)))
    return cases


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    """Run every test in its own folder (MuJoCo may write MUJOCO_LOG.TXT to the cwd)."""
    monkeypatch.chdir(tmp_path)


def scenario_text(
    *,
    controllers: str,
    disturbances: str = "",
    duration: float = 1.0,
    timestep: float = 0.001,
    period: float = 0.001,
    mount: str = "stand",
    actuation: str = "torque",
    initial: str = "",
    plant: str = "",
    extra: str = "",
) -> str:
    return f"""
seed = 1
duration = {duration}
{extra}
[physics]
timestep = {timestep}
[control]
period = {period}
[vehicle]
mount = "{mount}"
actuation = "{actuation}"
{plant}
[initial]
{initial}
{disturbances}
{controllers}
"""
