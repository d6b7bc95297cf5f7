"""The sweep file: its schema (pydantic, strict), loading and validation, the run count."""

from __future__ import annotations

import copy
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from quad_ctrl.errors import ConfigError, ResourceLimitError, escape_text
from quad_ctrl.scenario import Scenario, load_scenario, scenario_from_data
from quad_ctrl.scenario.schema_common import FOLDER_NAME
from quad_ctrl.studies.sweep.draws import draw, scenario_for

__all__ = [
    "MAX_RUNS",
    "METRICS",
    "Parameter",
    "Success",
    "Sweep",
    "SweepFile",
    "load_sweep",
    "total_runs",
]


#: most runs per controller of one sweep (runs x grid points)
MAX_RUNS = 1_000_000
_MAX_SWEEP_BYTES = 1_000_000
METRICS = ["iae", "ise", "itae", "peak_error", "settling_time", "peak_torque", "control_energy",
           "observer_rms", "l2_ratio", "final_error", "settling_band", "settling_event_time",
           "overshoot", "rise_time", "tracking_rms_att", "tracking_rms_att_cmd",
           "tracking_rms_pos", "position_peak_error", "position_settling_time",
           "position_overshoot", "position_rise_time"]  # fmt: skip


class _Strict(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True, allow_inf_nan=False)


class Parameter(_Strict):
    """One ``[[parameters]]`` entry."""

    key: str = Field(
        min_length=1, max_length=200,
        description="scenario key path (e.g. plant.inertia_scale[2], disturbances[0].scale, "
        "initial.attitude, initial.omega_body[0], rotors.time_constant)",
    )  # fmt: skip
    dist: Literal["uniform", "normal", "loguniform", "choice", "grid", "so3_uniform"] = Field(
        description="distribution"
    )
    low: float | None = Field(default=None, description="uniform/loguniform lower bound")
    high: float | None = Field(default=None, description="uniform/loguniform upper bound")
    mean: float | None = Field(default=None, description="normal mean")
    std: Annotated[float, Field(gt=0)] | None = Field(default=None, description="normal std")
    values: tuple[float, ...] | None = Field(default=None, description="choice/grid values")

    @model_validator(mode="after")
    def _check(self) -> Parameter:
        d = self.dist
        if d == "so3_uniform" and self.key != "initial.attitude":
            raise ValueError("@key: so3_uniform applies to key 'initial.attitude'")
        if self.key == "initial.attitude" and d != "so3_uniform":
            raise ValueError("@dist: initial.attitude takes dist = 'so3_uniform'")
        if d in ("uniform", "loguniform"):
            if self.low is None or self.high is None or not self.low < self.high:
                raise ValueError(f"@low: {d} needs low < high (got {self.low}, {self.high})")
            if d == "loguniform" and self.low <= 0:
                raise ValueError(f"@low: loguniform needs low > 0 (got {self.low})")
            if not math.isfinite(self.high - self.low):  # numpy draws low + (high - low) u
                raise ValueError(
                    f"@high: {d} needs a finite range high - low (got {self.low}, {self.high})"
                )
        if d == "normal" and (self.mean is None or self.std is None):
            raise ValueError("@mean: normal needs mean and std")
        if d in ("choice", "grid") and not self.values:
            raise ValueError(f"@values: {d} needs a non-empty values list")
        if not re.fullmatch(r"[A-Za-z_][\w]*(\[\d+\])?(\.[A-Za-z_]\w*(\[\d+\])?)*", self.key):
            raise ValueError(f"@key: not a key path: {self.key!r}")
        return self


class Success(_Strict):
    """``[success]``: what counts as a successful run."""

    rule: Literal["settled", "completed"] = Field(
        default="settled", description="'settled': completed and final error inside the band"
    )
    band: Annotated[float, Field(gt=0)] | None = Field(
        default=None, description="band [rad] (default: the base scenario's settling band)"
    )


class SweepFile(_Strict):
    """A sweep file."""

    name: str = Field(
        max_length=64,
        pattern=FOLDER_NAME,
        description="sweep name",
    )
    base: str = Field(min_length=1, description="base scenario: a shipped name or a path")
    seed: int = Field(ge=0, le=2**63 - 1, description="seed of the parameter draws")
    runs: Annotated[int, Field(ge=1, le=1_000_000)] = Field(
        description="random draws (per grid point when grid parameters are given)"
    )
    controllers: tuple[str, ...] | None = Field(default=None, description="labels (default: all)")
    chunk: Annotated[int, Field(ge=1, le=4096)] = Field(default=256, description="runs per batch")
    duration: Annotated[float, Field(gt=0, le=1e5)] | None = Field(
        default=None, description="override the base scenario's duration [s] (at most 1e5)"
    )
    success: Success = Success()
    parameters: tuple[Parameter, ...] = Field(default=(), description="[[parameters]]")


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: its file, base scenario and source path."""

    file: SweepFile
    base: Scenario
    source: str


def load_sweep(path: str | Path, *, overrides: tuple[str, ...] | list[str] = ()) -> Sweep:
    """Read and validate a sweep file (ConfigError on any problem).

    ``overrides``: ``--set KEY=VALUE`` texts applied to the base scenario before it is
    validated (the sweep's identity then holds the changed base).
    """
    from quad_ctrl.paths import resolve_shipped
    from quad_ctrl.studies.studyfile import base_scenario_path, read_study_file

    p = resolve_shipped(path, "sweeps")  # a path, or a shipped name (``paper_mc``)
    sf, src = read_study_file(p, "sweep file", _MAX_SWEEP_BYTES, SweepFile, "sweeps")
    base_path = base_scenario_path(p, sf.base, src)
    base = load_scenario(base_path, overrides=overrides)
    seen: set[str] = set()
    for lab in sf.controllers or ():
        if lab in seen:  # refused before any run: each label's runs are one table's rows
            raise ConfigError(f"{src}: controllers: {escape_text(lab)} is listed twice")
        seen.add(lab)
        base.controller(lab)
    _check_delay_parameters(sf, base, src)
    total = total_runs(sf)  # counted from the grid sizes, before anything is materialised
    if total > MAX_RUNS:
        grids = [len(q.values or ()) for q in sf.parameters if q.dist == "grid"]
        raise ResourceLimitError(
            f"{src}: runs x grid points = {sf.runs} x {' x '.join(map(str, grids))} = "
            f"{total:.3g} runs, over the cap of {MAX_RUNS:.0e} runs per controller"
        )
    sweep = Sweep(sf, base, src)
    # a parameter key the scenario schema does not know is a sweep-file error, not a failed run
    sample = draw(sweep, limit=16)
    tried = [scenario_for(sweep, row) for row in sample]
    first = tried[0]
    if isinstance(first, str) and "unknown key" in first:
        raise ConfigError(f"{src}: parameters: {first}")
    if all(isinstance(t, str) for t in tried):
        raise ConfigError(
            f"{src}: every one of the first {len(tried)} runs has invalid parameters, e.g. "
            f"{tried[0]}"
        )
    from quad_ctrl.sim.dryrun import check_model

    check_model(base if sf.duration is None else _with_duration(base, sf.duration, src))
    return sweep


#: keys the loop applies in whole physics steps (a draw between two steps is refused)
WHOLE_STEP_KEYS = ("rotors.delay", "sensors.delay")


def _check_delay_parameters(sf: SweepFile, base: Scenario, src: str) -> None:
    """A swept delay must be a grid (or choice) of whole physics steps of the base scenario."""
    from quad_ctrl.timesteps import whole_steps_error

    h = base.file.physics.timestep
    for i, q in enumerate(sf.parameters):
        if q.key not in WHOLE_STEP_KEYS:
            continue
        where = f"{src}: parameters[{i}] ({q.key})"
        if q.dist not in ("grid", "choice"):
            raise ConfigError(
                f"{where}: dist = {q.dist!r} draws delays between whole physics steps "
                f"(physics.timestep = {h:.12g} s), which the loop cannot apply; give "
                "dist = 'grid' with values that are whole multiples of the timestep"
            )
        for v in q.values or ():
            msg = whole_steps_error(v, h)
            if msg is not None:
                raise ConfigError(f"{where}: values: {msg}")


def _with_duration(base: Scenario, duration: float, src: str) -> Scenario:
    raw = copy.deepcopy(base.raw)
    raw["duration"] = duration
    return scenario_from_data(raw, f"{src}[duration]")


def total_runs(sf: SweepFile) -> int:
    """Runs per controller: ``runs`` times the product of the grid sizes (no materialising)."""
    return sf.runs * math.prod(len(q.values or ()) for q in sf.parameters if q.dist == "grid")
