"""The tune file of ``quad-ctrl tune`` (gain design): its schema (pydantic, strict) and loading.

A tune file names a base scenario and one of its controllers, the controller keys to design
with their bounds (``[parameters.<key>]``), the Monte Carlo set of plants and disturbances
(``[draws]``, a sweep's distributions), the objective (a statistic of a metric over the draws),
the constraints (acceptance criteria on a share of the draws, optionally the linearised loop's
H-infinity norm) and the search (CMA-ES through ``cma``, or uniform random search).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from quad_ctrl.errors import ConfigError, escape_text
from quad_ctrl.scenario import Scenario, load_scenario
from quad_ctrl.scenario.schema import Acceptance
from quad_ctrl.scenario.schema_common import FOLDER_NAME
from quad_ctrl.studies.sweep.schema import METRICS, Parameter

__all__ = [
    "Constraints",
    "Draws",
    "Objective",
    "Search",
    "Tune",
    "TuneFile",
    "TuneParameter",
    "load_tune",
]

_MAX_TUNE_BYTES = 1_000_000
_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")
#: the metrics an objective can name: a sweep row's metrics (summary.json's metrics of a run)
OBJECTIVE_METRICS = tuple(m for m in METRICS if m not in ("settling_band", "settling_event_time"))
#: most runs of one generation (population x training draws)
MAX_GENERATION_RUNS = 200_000


class _Strict(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True, allow_inf_nan=False)


Bound = float | tuple[float, float, float]


class TuneParameter(_Strict):
    """``[parameters.<key>]``: one controller key to design, its bounds and start."""

    low: Bound = Field(description="lower bound (a number, or one per component of a 3-vector)")
    high: Bound = Field(description="upper bound (a number, or one per component)")
    initial: Bound | None = Field(
        default=None,
        description="start of the search (default: the base scenario's resolved value, clipped "
        "into the bounds)",
    )
    log: bool = Field(default=False, description="search on a log scale (bounds > 0)")
    tie: bool = Field(
        default=False, description="a 3-vector key: one value for all three components"
    )

    def problem(self) -> tuple[str, str] | None:
        """(field, message) of the first inconsistent bound, or None."""
        if self.tie:
            fields = ("low", "high", "initial")
            vec = next((f for f in fields if isinstance(getattr(self, f), tuple)), None)
            if vec is not None:
                return vec, (
                    f"tie = true designs one number for the three components: give one {vec} "
                    f"(got {getattr(self, vec)})"
                )
        lo, hi = _triple(self.low), _triple(self.high)
        if not all(a < b for a, b in zip(lo, hi, strict=True)):
            return "low", f"needs low < high (got {self.low}, {self.high})"
        if self.log and min(lo) <= 0:
            return "low", f"log = true needs low > 0 (got {self.low})"
        spans = [b / a if self.log else b - a for a, b in zip(lo, hi, strict=True)]
        if not all(math.isfinite(x) for x in spans):  # the map u -> value would give inf
            what = "high / low" if self.log else "high - low"
            return "high", f"{what} overflows a float (got {self.low}, {self.high})"
        if self.initial is not None:
            ini = _triple(self.initial)
            if not all(a <= x <= b for a, x, b in zip(lo, ini, hi, strict=True)):
                return "initial", f"{self.initial} is outside [low, high]"
        return None


def _triple(v: Bound) -> tuple[float, float, float]:
    return (v, v, v) if isinstance(v, float) else v


class Draws(_Strict):
    """``[draws]``: the Monte Carlo set, in a sweep's ``[[parameters]]`` syntax."""

    n_train: Annotated[int, Field(ge=1, le=100_000)] = Field(
        description="training draws (the search sees only these)"
    )
    n_test: Annotated[int, Field(ge=1, le=100_000)] = Field(
        description="held-out test draws (independent seed; never seen by the search)"
    )
    parameters: tuple[Parameter, ...] = Field(
        default=(), description="[[draws.parameters]]: key, dist and its numbers, as in sweeps"
    )

    @model_validator(mode="after")
    def _no_grid(self) -> Draws:
        for i, p in enumerate(self.parameters):
            if p.dist == "grid":
                raise ValueError(
                    f"@draws.parameters: parameters[{i}] ({p.key}): dist = 'grid' multiplies the "
                    "draws; use 'choice' (one value per draw)"
                )
        return self


class Objective(_Strict):
    """``[objective]``: a statistic over the training draws of a per-draw cost.

    The cost of draw j is ``metric_j + second_weight * second_metric_j``; a draw that did not
    complete, or whose metric is missing or not finite, costs ``fail_value``.
    """

    metric: Literal[OBJECTIVE_METRICS] = Field(description="a run metric (summary.json's names)")  # type: ignore[valid-type]
    statistic: Literal["mean", "quantile", "cvar", "max"] = Field(
        default="mean", description="statistic over the draws"
    )
    q: Annotated[float, Field(gt=0, lt=1)] | None = Field(
        default=None, description="quantile's level (statistic = 'quantile') [-]"
    )
    alpha: Annotated[float, Field(gt=0, lt=1)] | None = Field(
        default=None, description="CVaR level: the mean of the worst 1 - alpha share [-]"
    )
    second_metric: Literal[OBJECTIVE_METRICS] | None = Field(  # type: ignore[valid-type]
        default=None, description="optional second term of the cost (e.g. control_energy)"
    )
    second_weight: Annotated[float, Field(ge=0)] = Field(
        default=0.0, description="weight of the second term [cost unit / metric unit]"
    )
    fail_value: Annotated[float, Field(gt=0)] = Field(
        default=1e3, description="cost of a draw that did not complete (above any real cost)"
    )

    @model_validator(mode="after")
    def _levels(self) -> Objective:
        if self.statistic == "quantile" and self.q is None:
            raise ValueError("@objective.q: statistic = 'quantile' needs q (e.g. 0.95)")
        if self.statistic == "cvar" and self.alpha is None:
            raise ValueError("@objective.alpha: statistic = 'cvar' needs alpha (e.g. 0.9)")
        if self.statistic != "quantile" and self.q is not None:
            raise ValueError(
                f"@objective.q: q applies to statistic = 'quantile' (got {self.statistic!r})"
            )
        if self.statistic != "cvar" and self.alpha is not None:
            raise ValueError(
                f"@objective.alpha: alpha applies to statistic = 'cvar' (got {self.statistic!r})"
            )
        if (self.second_metric is None) != (self.second_weight == 0.0):
            raise ValueError(
                "@objective.second_weight: second_metric and a second_weight > 0 go together"
            )
        return self


class Constraints(_Strict):
    """``[constraints]``: what a feasible candidate must achieve."""

    min_success: Annotated[float, Field(ge=0, le=1)] = Field(
        default=1.0,
        description="share of training draws that must complete and meet every acceptance "
        "criterion [-]",
    )
    acceptance: Acceptance = Field(
        default=Acceptance(),
        description="[constraints.acceptance]: the scenario's acceptance criteria syntax "
        "(max_overshoot, max_settling_time, ...), judged per draw",
    )
    max_linear_hinf_norm: Annotated[float, Field(gt=0)] | Literal["gamma"] | None = Field(
        default=None,
        description="bound on the H-infinity norm d -> z of the loop linearised about hover at "
        "the nominal plant (analyze's linear_hinf_norm); 'gamma': the controller's gamma",
    )
    final_worst_case: bool = Field(
        default=True,
        description="with max_linear_hinf_norm: run analyze's full worst-case L2-gain search on "
        "the tuned gains at the nominal plant and report it (tune.json best_worst_case_l2)",
    )
    penalty: Annotated[float, Field(gt=0)] = Field(
        default=1e6,
        description="score of an infeasible candidate: objective + penalty x (1 + violation)",
    )


class Search(_Strict):
    """``[search]``: the optimiser and its budget."""

    method: Literal["cmaes", "random"] = Field(default="cmaes", description="search method")
    population: Annotated[int, Field(ge=2, le=4096)] = Field(
        default=8, description="candidates per generation"
    )
    generations: Annotated[int, Field(ge=1, le=10_000)] = Field(
        default=10, description="generations (the search stops after this many)"
    )
    sigma: Annotated[float, Field(gt=0, le=1)] = Field(
        default=0.25, description="CMA-ES initial step size, in units of each parameter's range"
    )
    budget_s: Annotated[float, Field(gt=0)] | None = Field(
        default=None,
        description="wall-clock budget [s]: the wall time of the generations one invocation "
        "runs, checked at generation boundaries only (generations --resume replays from the "
        "folder are not charged, so a stopped tune continues); the stopping generation is "
        "recorded; results are deterministic for a given number of generations, not for a "
        "given budget",
    )
    chunk: Annotated[int, Field(ge=1, le=100_000)] = Field(
        default=1024, description="runs per batch (a generation is split into batches of this)"
    )


class TuneFile(_Strict):
    """A tune file."""

    name: str = Field(
        max_length=64,
        pattern=FOLDER_NAME,
        description="tune name",
    )
    base: str = Field(min_length=1, description="base scenario: a shipped name or a path")
    controller: str = Field(min_length=1, description="label of the controller to design")
    vehicle: str | None = Field(
        default=None,
        description="fly the base scenario on this vehicle (a shipped name or an MJCF path, "
        "as run --vehicle; default: the scenario's)",
    )
    seed: int = Field(ge=0, le=2**63 - 1, description="seed of the draws and of the search")
    parameters: dict[str, TuneParameter] = Field(
        min_length=1, max_length=64, description="[parameters.<key>]: the keys to design"
    )
    draws: Draws
    objective: Objective
    constraints: Constraints = Constraints()
    search: Search = Search()

    @model_validator(mode="after")
    def _size(self) -> TuneFile:
        for key, p in self.parameters.items():
            if not _KEY.fullmatch(key):
                raise ValueError(
                    f"@parameters: {key!r} is not a controller key (letters, digits and _)"
                )
            bad = p.problem()
            if bad is not None:
                raise ValueError(f"@parameters.{key}.{bad[0]}: {bad[1]}")
        n = self.search.population * self.draws.n_train
        if n > MAX_GENERATION_RUNS:
            raise ValueError(
                f"@search.population: population x n_train = {n} runs per generation, over "
                f"the cap of {MAX_GENERATION_RUNS}"
            )
        return self


@dataclass(frozen=True)
class Tune:
    """A validated tune: its file, the base scenario as written, and the source path."""

    file: TuneFile
    base: Scenario
    source: str


def load_tune(path: str | Path, *, overrides: tuple[str, ...] | list[str] = ()) -> Tune:
    """Read and validate a tune file (ConfigError naming the file, key and value)."""
    from quad_ctrl.paths import resolve_shipped
    from quad_ctrl.studies.studyfile import base_scenario_path, read_study_file

    p = resolve_shipped(path, "tunes")  # a path, or a shipped tune's name
    tf, src = read_study_file(p, "tune file", _MAX_TUNE_BYTES, TuneFile, "tunes")
    base_path = base_scenario_path(p, tf.base, src)
    vehicle = tf.vehicle
    if vehicle is not None and vehicle.endswith(".xml") and not Path(vehicle).is_absolute():
        vehicle = str(p.parent / vehicle)  # a path beside the tune file
    base = load_scenario(base_path, vehicle=vehicle, overrides=overrides)
    labels = [c.label for c in base.controllers]
    if tf.controller not in labels:
        raise ConfigError(
            f"{src}: controller: {escape_text(tf.controller)!r} is not a controller of "
            f"{escape_text(base.source)}; its labels: {', '.join(labels)}"
        )
    return Tune(tf, base, src)
