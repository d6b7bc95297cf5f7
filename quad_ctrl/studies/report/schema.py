"""The suite file of ``quad-ctrl report``: its schema (pydantic, strict), loading and cells.

A suite file names groups of scenarios x vehicles x controllers (a full product per group, so
explicit cells are groups of one), the studies to include (the runs, the margins of the
engine's linearisation, sweeps of a shipped or own sweep file with their run count) and, for
the tables, the headline number of each scenario.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from quad_ctrl.errors import ConfigError, escape_text
from quad_ctrl.scenario import Scenario, load_scenario

__all__ = [
    "Group",
    "Suite",
    "SuiteFile",
    "SweepEntry",
    "load_suite",
    "shipped_reports",
    "shipped_sweeps",
]

_MAX_SUITE_BYTES = 1_000_000
_NAME = r"^[A-Za-z0-9_.-]{1,64}$"
#: most cells (scenario x vehicle x controller) a suite may list
MAX_CELLS = 10_000


class _Strict(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True, allow_inf_nan=False)


Names = Annotated[
    tuple[Annotated[str, Field(min_length=1, max_length=4096)], ...], Field(min_length=1)
]


class GroupFile(_Strict):
    """``[[groups]]``: every scenario on every vehicle with every controller listed."""

    scenarios: Names = Field(description="scenario files (relative to the suite) or shipped names")
    vehicles: Names | None = Field(
        default=None, description="vehicles (shipped names or MJCF paths; default: the file's)"
    )
    controllers: Names | None = Field(
        default=None, description="controller labels (default: every label of the scenario)"
    )


class SweepEntry(_Strict):
    """``[[sweeps]]``: a sweep file run on each vehicle, with its run count."""

    sweep: str = Field(
        min_length=1, description="a sweep file (relative to the suite) or a shipped name"
    )
    runs: Annotated[int, Field(ge=1, le=1_000_000)] | None = Field(
        default=None, description="runs (default: the sweep file's)"
    )
    vehicles: Names | None = Field(default=None, description="vehicles (default: the base's)")


class Studies(_Strict):
    """``[studies]``: what each cell gets."""

    runs: bool = Field(default=True, description="run every cell (metrics, acceptance, CSVs)")
    margins: bool = Field(default=True, description="margins of the engine's linearisation")
    plots: bool = Field(default=True, description="the figures of each scenario x vehicle")
    figures: tuple[str, ...] | None = Field(
        default=None,
        description="which figures (run figures of quad-ctrl run --plots, bode.png, nyquist.png; "
        "default: attitude, rotors, position and path where they apply, and bode)",
    )


class SuiteFile(_Strict):
    """A suite file."""

    name: str = Field(
        pattern=_NAME, description="report name (default folder runs/reports/<name>/)"
    )
    description: str = Field(
        default="", max_length=4096, description="one line for the report header"
    )
    studies: Studies = Studies()
    groups: tuple[GroupFile, ...] = Field(default=(), description="[[groups]]")
    sweeps: tuple[SweepEntry, ...] = Field(default=(), description="[[sweeps]]")
    headline: dict[str, str] = Field(
        default_factory=dict,
        description="scenario name -> the acceptance criterion (max_...) or metric shown in the "
        "tables (default: the first failed criterion, else the first criterion)",
    )


@dataclass(frozen=True)
class Group:
    """One scenario on one vehicle with its controllers: one run folder of the report."""

    key: str  # folder name: <scenario>@<vehicle>
    scenario: Scenario
    labels: tuple[str, ...]
    vehicle: str  # the name shown (the vehicle's model name or the file's)

    def identity(self) -> str:
        """sha256 of what the group's results depend on (its resume key)."""
        import json

        from quad_ctrl import __version__

        blob = json.dumps(
            {
                "scenario": self.scenario.to_json(),
                "vehicle": self.scenario.vehicle_summary(),
                "labels": list(self.labels),
                "version": __version__,
            },
            sort_keys=True,
            default=str,
        )
        return hashlib.sha256(blob.encode()).hexdigest()


@dataclass(frozen=True)
class SweepCell:
    """One sweep on one vehicle."""

    key: str  # folder name: <sweep>@<vehicle>
    sweep: object  # quad_ctrl.studies.sweep.schema.Sweep
    vehicle: str
    base_name: str


@dataclass(frozen=True)
class Suite:
    """A validated suite: its file, groups, sweeps and source."""

    file: SuiteFile
    figures: tuple[str, ...]
    groups: tuple[Group, ...]
    sweeps: tuple[SweepCell, ...]
    source: str
    path: Path


def shipped_sweeps() -> dict[str, Path]:
    """Shipped sweeps by file stem."""
    from quad_ctrl.paths import _data_dir

    try:
        return {p.stem: p for p in sorted(_data_dir("sweeps").glob("*.toml"))}
    except FileNotFoundError:
        return {}


#: the figures a group gets by default (those that apply to its runs)
DEFAULT_FIGURES = ("attitude.png", "rotors.png", "position.png", "path.png", "bode.png")
MARGIN_FIGURES = ("bode.png", "nyquist.png")


def figure_names(sf: SuiteFile, src: str) -> tuple[str, ...]:
    """The figures the suite asks for (ConfigError naming an unknown one)."""
    from quad_ctrl.outputs.plots import FIGURES

    known = (*FIGURES, *MARGIN_FIGURES)
    if sf.studies.figures is None:
        return tuple(f for f in DEFAULT_FIGURES if f in known)
    for f in sf.studies.figures:
        if f not in known:
            raise ConfigError(
                f"{src}: studies.figures: {escape_text(f)!r} is not a figure ({', '.join(known)})"
            )
    return sf.studies.figures


def _vehicle_name(sc: Scenario) -> str:
    info = sc.vehicle_info
    return str(info.model) if info is not None else str(sc.file.vehicle.model)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)[:64] or "_"


def _groups(sf: SuiteFile, path: Path, src: str) -> list[Group]:
    from quad_ctrl.studies.studyfile import base_scenario_path

    out: list[Group] = []
    seen: dict[str, int] = {}
    for gi, g in enumerate(sf.groups):
        for name in g.scenarios:
            scen_path = base_scenario_path(path, name, src, key=f"groups[{gi}].scenarios")
            for vehicle in g.vehicles or (None,):
                try:
                    sc = load_scenario(scen_path, vehicle=vehicle)
                except ConfigError as exc:
                    if vehicle is None:
                        raise
                    raise ConfigError(f"{src}: groups[{gi}].vehicles: {exc}") from None
                labels = g.controllers or tuple(c.label for c in sc.controllers)
                for lab in labels:
                    try:
                        sc.controller(lab)
                    except ConfigError as exc:
                        raise ConfigError(f"{src}: groups[{gi}].controllers: {exc}") from None
                if len(set(labels)) != len(labels):
                    raise ConfigError(f"{src}: groups[{gi}].controllers: a label is listed twice")
                vname = _vehicle_name(sc)
                key = f"{_slug(sc.name)}@{_slug(vname)}"
                if key in seen:
                    raise ConfigError(
                        f"{src}: groups[{gi}]: scenario {escape_text(sc.name)} on vehicle "
                        f"{escape_text(vname)} is already in groups[{seen[key]}]"
                    )
                seen[key] = gi
                out.append(Group(key=key, scenario=sc, labels=tuple(labels), vehicle=vname))
    return out


def _sweeps(sf: SuiteFile, path: Path, src: str) -> list[SweepCell]:
    from quad_ctrl.studies.studyfile import base_scenario_path
    from quad_ctrl.studies.sweep.schema import Sweep, load_sweep

    out: list[SweepCell] = []
    seen: set[str] = set()
    for si, e in enumerate(sf.sweeps):
        near = (path.parent / e.sweep, Path(e.sweep))
        found = next((c for c in near if c.is_file()), None)
        if found is None:
            shipped = shipped_sweeps()
            if e.sweep not in shipped:
                raise ConfigError(
                    f"{src}: sweeps[{si}].sweep: {escape_text(e.sweep)!r} is neither a file nor "
                    f"a shipped sweep ({', '.join(shipped)})"
                )
            found = shipped[e.sweep]
        base = load_sweep(found)  # validated as `quad-ctrl sweep` would
        sfile = base.file if e.runs is None else base.file.model_copy(update={"runs": e.runs})
        base_path = base_scenario_path(found, base.file.base, escape_text(found))
        for vehicle in e.vehicles or (None,):
            try:
                sc = base.base if vehicle is None else load_scenario(base_path, vehicle=vehicle)
            except ConfigError as exc:
                raise ConfigError(f"{src}: sweeps[{si}].vehicles: {exc}") from None
            vname = _vehicle_name(sc)
            key = f"{_slug(sfile.name)}@{_slug(vname)}"
            if key in seen:
                raise ConfigError(f"{src}: sweeps[{si}]: {key} is listed twice")
            seen.add(key)
            out.append(SweepCell(key, Sweep(sfile, sc, base.source), vname, sc.name))
    return out


def load_suite(path: str | Path) -> Suite:
    """Read and validate a suite file (ConfigError on any problem, naming file and key)."""
    from quad_ctrl.paths import resolve_shipped
    from quad_ctrl.studies.studyfile import read_study_file

    p = resolve_shipped(path, "reports")  # a path, or a shipped suite's name
    sf, src = read_study_file(p, "suite file", _MAX_SUITE_BYTES, SuiteFile, "reports")
    if not sf.groups and not sf.sweeps:
        raise ConfigError(f"{src}: lists no [[groups]] and no [[sweeps]]: nothing to report")
    groups = _groups(sf, p, src)
    cells = sum(len(g.labels) for g in groups)
    if cells > MAX_CELLS:
        raise ConfigError(f"{src}: {cells} cells, over the cap of {MAX_CELLS}")
    names = {g.scenario.name for g in groups}
    for scen, what in sf.headline.items():
        if scen not in names:
            raise ConfigError(
                f"{src}: headline.{escape_text(scen)}: no such scenario in the groups "
                f"({', '.join(sorted(names))})"
            )
        if not re.fullmatch(r"[a-z_][a-z0-9_]{0,63}", what):
            raise ConfigError(
                f"{src}: headline.{escape_text(scen)}: {escape_text(what)!r} is not a name"
            )
    figures = figure_names(sf, src)
    return Suite(sf, figures, tuple(groups), tuple(_sweeps(sf, p, src)), src, p)


def shipped_reports() -> dict[str, Path]:
    """Shipped suite files (``reports/*.toml``) by file stem."""
    from quad_ctrl.paths import _data_dir

    try:
        return {p.stem: p for p in sorted(_data_dir("reports").glob("*.toml"))}
    except FileNotFoundError:
        return {}
