"""summary.json: what a run folder holds, its metrics, the scenario and the versions used."""

from __future__ import annotations

import platform
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from quad_ctrl.outputs import strictjson
from quad_ctrl.scenario import Scenario
from quad_ctrl.sim.engine import engine_record
from quad_ctrl.sim.runner import RunResult
from quad_ctrl.sim.setup import base_model

if TYPE_CHECKING:
    from quad_ctrl.outputs.folder import OutputDir

__all__ = ["SCHEMA_VERSION", "summary_dict", "versions", "write_summary"]

SCHEMA_VERSION = 1


def versions() -> dict[str, str]:
    """Versions that determine a run's numbers."""
    from quad_ctrl import __version__

    return {
        "quad_ctrl": __version__,
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


def _jsonable(x: Any) -> Any:
    """Arrays as lists; a non-finite number stays, for strictjson to write as null + reason."""
    if isinstance(x, np.ndarray):
        return [float(v) for v in x]
    return x


def summary_dict(
    scenario: Scenario, results: dict[str, RunResult], files: list[str]
) -> dict[str, Any]:
    """The content of summary.json."""
    runs = {}
    for label, r in results.items():
        runs[label] = {
            "controller": r.controller,
            "metrics": {k: _jsonable(v) for k, v in r.metrics.to_json().items()},
            "termination": r.termination,
            "termination_time": r.termination_time,
            "message": r.message,
            "plant_inertia": _jsonable(r.plant_inertia),
            "controller_inertia": None
            if r.controller_inertia is None
            else _jsonable(r.controller_inertia),
            "csv": f"{label}.csv",
            "rows": len(r.t),
            "wall_time_s": r.wall_time_s,
        }
        if r.extra_units:  # the controller's own signals: CSV columns extra_<name>, units
            runs[label]["extra_signals"] = dict(r.extra_units)
    return {
        "schema_version": SCHEMA_VERSION,
        "scenario": {"source": scenario.source, "parsed": scenario.to_json()},
        **({"overrides": list(scenario.overrides)} if scenario.overrides else {}),
        "seed": scenario.file.seed,
        "vehicle": scenario.vehicle_summary(),
        "engine": engine_record(base_model(scenario)),  # the MuJoCo stages the loop switched off
        "versions": versions(),
        "runs": runs,
        "files": files,
    }


def write_summary(
    out: OutputDir,
    scenario: Scenario,
    results: dict[str, RunResult],
    written: list[str],
    artifacts: dict[str, Any] | None = None,
    staging: Any = None,
    extra: dict[str, Any] | None = None,
) -> list[str]:
    """Stage summary.json last and commit every staged output of ``out`` (manifest last).

    Args:
        out: the run folder; everything staged in it is renamed into place, summary.json last.
        scenario: the scenario run.
        results: the runs, by label.
        written: names (relative to ``out``) the summary lists as the run's files.
        artifacts: ``authority``/``acceptance`` become top-level keys, the rest ``artifacts``.
        staging: ignored (compatibility).
        extra: more top-level keys of summary.json (e.g. ``mujoco_warnings``).
    """
    names = [*written, "summary.json"]
    summary = summary_dict(scenario, results, names)
    if artifacts:
        artifacts = dict(artifacts)
        for key in ("authority", "acceptance"):  # top-level keys of summary.json
            if key in artifacts:
                summary[key] = artifacts.pop(key)
        if artifacts:
            summary["artifacts"] = artifacts
    if extra:
        summary.update(extra)
    text = strictjson.dumps(summary, indent=2) + "\n"  # null + <key>_reason, never NaN
    out.stage_text("summary.json", text)  # staged last, so renamed last
    out.commit()
    return names
