"""Every run's parameters, drawn up front from the sweep's seed, and the scenario they make."""

from __future__ import annotations

import copy
import itertools
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial.transform import Rotation

from quad_ctrl.errors import ConfigError, PluginError
from quad_ctrl.scenario import Scenario, scenario_from_data
from quad_ctrl.scenario.keypath import _PART, set_key

if TYPE_CHECKING:
    from quad_ctrl.studies.sweep.schema import Sweep

__all__ = ["PluginFault", "draw", "run_labels", "run_scenarios", "scenario_for"]


class PluginFault(str):
    """:func:`scenario_for`'s message when a plugin's own code raised in its ``Params``.

    The run is then ``controller_error`` (the plugin's bug), not ``invalid_parameters``.
    """


def draw(sweep: Sweep, limit: int | None = None) -> list[dict[str, float]]:
    """Every run's parameter values (in run order), from the sweep's seed.

    ``limit`` stops after that many runs (the first ones of the full draw).
    """
    sf = sweep.file
    rng = np.random.default_rng(sf.seed)
    grids = [p for p in sf.parameters if p.dist == "grid"]
    points = itertools.product(*[p.values or () for p in grids]) if grids else iter([()])
    out: list[dict[str, float]] = []
    for point in points:
        for _ in range(sf.runs):
            if limit is not None and len(out) >= limit:
                return out
            row: dict[str, float] = {p.key: float(v) for p, v in zip(grids, point, strict=True)}
            for p in sf.parameters:
                if p.dist == "uniform":
                    row[p.key] = float(rng.uniform(p.low, p.high))
                elif p.dist == "loguniform":
                    row[p.key] = float(np.exp(rng.uniform(np.log(p.low), np.log(p.high))))
                elif p.dist == "normal":
                    row[p.key] = float(rng.normal(p.mean, p.std))
                elif p.dist == "choice":
                    row[p.key] = float(rng.choice(np.asarray(p.values)))
                elif p.dist == "so3_uniform":
                    rot = Rotation.random(random_state=np.random.default_rng(rng.integers(2**63)))
                    yaw, pitch, roll = rot.as_euler("ZYX")
                    row["initial.yaw"], row["initial.pitch"] = float(yaw), float(pitch)
                    row["initial.roll"] = float(roll)
            out.append(row)
    return out


def run_labels(sweep: Sweep) -> set[str] | None:
    """The controller labels a sweep's runs need, or None for all of the base's.

    The labels it runs (``controllers``) and any a parameter key names
    (``controllers.<label>.``): the others are neither tuned nor validated per run.
    """
    if not sweep.file.controllers:
        return None
    named = {p.key.split(".")[1].split("[")[0] for p in sweep.file.parameters
             if p.key.startswith("controllers.") and p.key.count(".") >= 2}  # fmt: skip
    return set(sweep.file.controllers) | named


def _copy_paths(raw: dict[str, Any], keys: list[str]) -> dict[str, Any]:
    """``raw`` with every table and list on the way to each key path copied, the rest shared.

    What :func:`scenario_for` then changes (``set_key`` on those paths, the top level) is the
    copy's own; ``raw`` stays as it was, and the result equals a deep copy with the same
    changes (the loader never changes its data).
    """
    top = dict(raw)
    for key in keys:
        node: Any = top
        for part in key.split("."):
            m = _PART.fullmatch(part)
            if m is None or not isinstance(node, dict) or m.group(1) not in node:
                break
            name, idx = m.group(1), m.group(2)
            child = node[name]
            if isinstance(child, dict | list):
                child = node[name] = copy.copy(child)
            if idx is not None:
                if not isinstance(child, list) or int(idx) >= len(child):
                    break
                item = child[int(idx)]
                if isinstance(item, dict | list):
                    item = child[int(idx)] = copy.copy(item)
                child = item
            node = child
    return top


def scenario_for(sweep: Sweep, params: dict[str, float]) -> Scenario | str:
    """The base scenario with ``params`` applied, or the validation message if they are invalid.

    Only the controllers of :func:`run_labels` are kept (a sweep of ``composite`` solves no
    LQR Riccati equation); what each costs is computed once per distinct input
    (:mod:`quad_ctrl.scenario.loading`).
    """
    raw = _copy_paths(sweep.base.raw, [*params, "initial"])
    keep = run_labels(sweep)
    ctrls = raw.get("controllers")
    if keep is not None and isinstance(ctrls, dict) and keep & set(ctrls):
        raw["controllers"] = {k: v for k, v in ctrls.items() if k in keep}
    if sweep.file.duration is not None:
        raw["duration"] = sweep.file.duration
    if any(k.startswith("initial.omega_body") for k in params):
        raw.setdefault("initial", {}).pop("euler_rates_zyx", None)  # the sweep sets the body rate
    try:  # a value set_key refuses (a scale that overflows the amplitude) is this run's
        for key, value in params.items():
            if key.startswith("initial.") and key[8:] in ("yaw", "pitch", "roll"):
                continue
            set_key(raw, key, value, src=f"{sweep.source}: parameters")
        if "initial.yaw" in params:
            raw.setdefault("initial", {})["euler_zyx"] = [
                params["initial.yaw"],
                params["initial.pitch"],
                params["initial.roll"],
            ]
        return scenario_from_data(raw, f"{sweep.source}[run]")
    except PluginError as exc:
        return PluginFault(str(exc).split(": ", 1)[-1])
    except ConfigError as exc:
        return str(exc).split(": ", 1)[-1]


def _model_swept(sweep: Sweep) -> bool:
    """Whether a swept key changes the compiled model (then each run's model is checked)."""
    model_tables = ("plant.", "physics.", "rotors.", "sensors.", "vehicle.")
    return any(p.key.startswith(model_tables) for p in sweep.file.parameters)


def run_scenarios(
    sweep: Sweep, idxs: list[int], params: list[dict[str, float]]
) -> tuple[list[Scenario], list[int], dict[int, str]]:
    """The scenarios of runs ``idxs``: (valid scenarios, their run indices, {run: message}).

    Each run's scenario (:func:`scenario_for`), and when a swept key changes the model, what
    MuJoCo's compiler says of it (:func:`quad_ctrl.sim.dryrun.check_model`: a refusal is an
    invalid run, not a crash). Everything a chunk computes before the loop; the vehicle's
    files are read once for all of them (:func:`quad_ctrl.vehicle.inspection.vehicles_read_once`).
    """
    from quad_ctrl.plugin_guard import quiet_stdout
    from quad_ctrl.sim.dryrun import check_model
    from quad_ctrl.vehicle.inspection import vehicles_read_once

    scenarios: list[Scenario] = []
    valid: list[int] = []
    invalid: dict[int, str] = {}
    compile_each = _model_swept(sweep)
    # the chunk's runs fly the vehicle files as read at its start; stdout goes to stderr once
    # for all of them (what each run's plugin code prints does so anyway)
    with vehicles_read_once(), quiet_stdout():
        for i in idxs:
            sc = scenario_for(sweep, params[i])
            if not isinstance(sc, str) and compile_each:
                try:
                    check_model(sc)
                except ConfigError as exc:
                    sc = str(exc).split(": ", 1)[-1]
            if isinstance(sc, str):
                invalid[i] = sc
            else:
                scenarios.append(sc)
                valid.append(i)
    return scenarios, valid, invalid
