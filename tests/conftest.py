"""Shared fixtures and test-only plugins (registered once, under ``test_`` names)."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import ClassVar, NoReturn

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
    dhat_nan_after: float | None = Field(default=None, ge=0)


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
        if self.params.dhat_nan_after is None:
            return Command(torque_body=tau)
        dhat = np.zeros_like(tau)
        if obs.t >= self.params.dhat_nan_after - 1e-12:
            dhat[:, 2] = np.nan
        return Command(torque_body=tau, dhat_body=dhat)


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


# controller ``c`` of a test scenario: the scripted law with zero torque (the bare plant)
SCRIPTED_ZERO = '[controllers.c]\ncontroller = "test_scripted"\ntorque = [0.0, 0.0, 0.0]\n'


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
    seed: int = 1,
    name: str | None = None,
    physics: str = "",
    sections: str = "",
) -> str:
    """The TOML text of a test scenario: the one header every test builds its scenario from.

    Tables in file order: top-level keys (``name`` if given, ``seed``, ``duration`` [s], then
    ``extra``), ``[physics]`` (``timestep`` [s], then ``physics``: more keys such as
    ``integrator``), ``[control]`` (``period`` [s]), ``[vehicle]`` (``mount``, ``actuation``, then
    ``plant``: more ``[vehicle]`` keys such as ``model``, ``drag``, ``collective_thrust``),
    ``[initial]`` (``initial``'s keys; an empty table is the defaults), then ``sections``
    (whole tables: ``[sensors]``, ``[rotors]``, ``[reference]``, ...), ``disturbances`` and
    ``controllers`` (TOML text, tables included). Every argument is TOML text except the numbers
    and the strings ``mount``, ``actuation`` and ``name``. With the defaults of the newer
    arguments (``seed`` to ``sections``) the text is the one this builder always made.
    """
    head = f'name = "{name}"\n' if name is not None else ""
    physics = f"{physics}\n" if physics else ""
    sections = f"{sections}\n" if sections else ""
    return f"""
{head}seed = {seed}
duration = {duration}
{extra}
[physics]
timestep = {timestep}
{physics}[control]
period = {period}
[vehicle]
mount = "{mount}"
actuation = "{actuation}"
{plant}
[initial]
{initial}
{sections}{disturbances}
{controllers}
"""


SUBPROCESS_TIMEOUT_S = 900.0  # generous: a compile and a simulation under load take minutes


def _text(stream: str | bytes | None) -> str:
    if stream is None:
        return "(not captured)"
    return stream.decode(errors="replace") if isinstance(stream, bytes) else stream


def _timed_out(cmd: object, timeout: float, stdout: object, stderr: object) -> NoReturn:
    pytest.fail(
        f"{cmd!r} did not end within {timeout} s (killed)\n"
        f"--- its stdout ---\n{_text(stdout)}\n--- its stderr ---\n{_text(stderr)}",
        pytrace=False,
    )


def run_cli(
    cmd: list[str], *, timeout: float = SUBPROCESS_TIMEOUT_S, **kwargs: object
) -> subprocess.CompletedProcess:
    """``subprocess.run(cmd)`` with text output captured (unless ``stdout``/``stderr`` are given).

    A process still running after ``timeout`` [s] is killed and the test fails with what it
    wrote, never with a bare ``TimeoutExpired``. For ``quad-ctrl``, ``python -m quad_ctrl.cli``
    or any other command a test starts.
    """
    if "stdout" not in kwargs and "stderr" not in kwargs:
        kwargs.setdefault("capture_output", True)
    kwargs.setdefault("text", True)
    try:
        return subprocess.run(cmd, timeout=timeout, **kwargs)
    except subprocess.TimeoutExpired as e:
        _timed_out(cmd, timeout, e.stdout, e.stderr)


def finish(
    proc: subprocess.Popen, *, timeout: float = SUBPROCESS_TIMEOUT_S
) -> tuple[str | bytes | None, str | bytes | None]:
    """``proc.communicate()`` within ``timeout`` [s]: (stdout, stderr) as captured.

    A process still running then is killed (its whole process group if it leads one, e.g. with
    ffmpeg below it) and the test fails with what it wrote.
    """
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        try:
            if os.getpgid(proc.pid) == proc.pid:
                os.killpg(proc.pid, signal.SIGKILL)
            else:
                proc.kill()
        except ProcessLookupError:
            pass
        out, err = proc.communicate()
        _timed_out(proc.args, timeout, out, err)


def wait_until(
    condition: Callable[[], object], what: str, *, timeout: float = SUBPROCESS_TIMEOUT_S
) -> None:
    """Poll ``condition`` every 10 ms until it is true; fail naming ``what`` after ``timeout`` [s].

    The generous deadline only bounds a test that would otherwise hang: no pass depends on how
    fast the machine is.
    """
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"{what}: not within {timeout} s", pytrace=False)
        time.sleep(0.01)
