"""Reading and validating a scenario: load_scenario, parse_scenario, scenario_from_data.

Every error is collected into one :class:`~quad_ctrl.errors.ConfigError`.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from quad_ctrl.controllers import CONTROLLERS
from quad_ctrl.disturbances import DISTURBANCES
from quad_ctrl.errors import ConfigError, PluginError, UnknownPluginError, escape_text
from quad_ctrl.paths import broken_link, resolve_scenario, shipped_scenarios
from quad_ctrl.plugin_guard import error_text, quiet_stdout
from quad_ctrl.scenario.messages import (
    SET_KEYS,
    _short,
    _tuplify,
    _where,
    validation_messages,
)
from quad_ctrl.scenario.model import ControllerSpec, DisturbanceSpec, Scenario
from quad_ctrl.scenario.resolve import (
    _check_limits,
    _check_plant,
    _looks_like_path,
    _relative_disturbance,
    _resolve_vehicle,
    _tune_controller,
)
from quad_ctrl.scenario.schema import ScenarioFile

_MAX_BYTES = 1_000_000
#: exceptions of a built-in parameter check that broke on a value (refused as a bad value)
_VALUE_ERRORS = (ArithmeticError, TypeError, ValueError, RecursionError)


def parse_scenario(
    text: str,
    source: str = "<string>",
    *,
    vehicle: str | None = None,
    overrides: tuple[str, ...] | list[str] = (),
) -> Scenario:
    """Validate scenario ``text``; ``source`` names it in error messages.

    Args:
        text: the TOML text.
        source: its file path (relative vehicle paths are taken from its folder).
        vehicle: fly it on this vehicle instead (see :func:`scenario_from_data`).
        overrides: ``KEY=VALUE`` texts (the CLI's ``--set``) applied to the parsed file in
            order before it is validated (:func:`quad_ctrl.scenario.keypath.apply_overrides`).
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: TOML syntax error: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{source}: TOML nesting too deep") from None
    except ValueError as exc:  # e.g. integers longer than Python's int-string limit
        raise ConfigError(f"{source}: TOML value rejected: {exc}") from None
    if not raw:
        raise ConfigError(f"{source}: scenario file is empty")
    if overrides:
        from dataclasses import replace

        from quad_ctrl.scenario.keypath import apply_overrides, key_parts, parse_override

        raw = apply_overrides(raw, overrides, source)
        token = SET_KEYS.set(tuple(key_parts(parse_override(o)[0]) for o in overrides))
        try:  # a message about a key --set gave says so, not a line of the file
            sc = scenario_from_data(raw, f"{source} (with --set)", text, vehicle=vehicle)
        finally:
            SET_KEYS.reset(token)
        return replace(sc, source=source, overrides=tuple(overrides))
    return scenario_from_data(raw, source, text, vehicle=vehicle)


def scenario_from_data(
    raw: dict[str, Any], source: str = "<data>", text: str = "", *, vehicle: str | None = None
) -> Scenario:
    """Validate parsed scenario data (what tomllib returns); ``text``, if given, gives lines.

    The vehicle is loaded here (:func:`quad_ctrl.vehicle.inspect_vehicle`) and everything
    stated relative to it is resolved into numbers (:mod:`quad_ctrl.controllers.tuning`): controller
    gains given as bandwidth and damping, ``"vehicle"`` inertias, ``scale_to = "authority"``
    disturbances, gust coefficients, ``plant.payload_mass_fraction``.

    ``vehicle`` (a shipped name or a path, relative to the working directory) replaces
    ``[vehicle] model`` and drops ``[vehicle.names]`` (they name another file's elements); a
    path takes the names its folder carries in ``<stem>.names.toml``
    (:mod:`quad_ctrl.scenario.names_file`).

    Every error is collected (top level, each controller table, each disturbance table) and
    raised as one :class:`ConfigError` whose ``messages`` list them all.

    Sweeps and analyses build their variants this way, with no TOML round trip.
    """
    if vehicle is not None:  # the data as flown: Scenario.raw (variants, sweeps) carries it
        veh = dict(raw.get("vehicle", {})) if isinstance(raw.get("vehicle"), dict) else {}
        veh.pop("names", None)
        veh["model"] = str(Path(vehicle).resolve()) if _looks_like_path(vehicle) else vehicle
        if _looks_like_path(vehicle):  # the file's own names, if its folder carries them
            from quad_ctrl.scenario.names_file import sidecar_names

            own = sidecar_names(Path(veh["model"]))
            if own is not None:
                veh["names"] = own
        raw = {**raw, "vehicle": veh}
    data = _tuplify(raw)
    errors: list[str] = []
    top: ScenarioFile | None = None
    vinfo: Any = None
    try:
        top = ScenarioFile.model_validate(data)
    except ValidationError as exc:
        errors += validation_messages(exc, source, text, data=data, model=ScenarioFile)
    if top is not None:
        try:
            top, vinfo = _resolve_vehicle(top, source, text, vehicle)
        except ConfigError as exc:
            errors += exc.messages
    if top is not None:
        try:
            _check_plant(top, source, text, vinfo)
            _check_limits(top, source, text, vinfo)
        except ConfigError as exc:
            errors += exc.messages
    # the tables are checked also when the top level failed, so that every error is listed
    tables = top.controllers if top is not None else data.get("controllers")
    ctrls = []
    plugin_errors: list[str] = []  # a plugin's Params raised (not a validation error)
    for label, table in tables.items() if isinstance(tables, dict) else ():
        if not isinstance(table, dict):
            continue  # reported by the top level
        if not re.fullmatch(r"[A-Za-z0-9_-]{1,40}", str(label)):
            errors.append(
                f"{_where(source, text, ('controllers', label))}: controllers.{label}: "
                "label must be 1-40 letters, digits, '_' or '-'"
            )
            continue
        body = dict(table)
        name = body.pop("controller", label)
        if not isinstance(name, str):
            errors.append(
                f"{_where(source, text, ('controllers', label, 'controller'))}: "
                f"controllers.{label}.controller: must be a string (got {_short(name)})"
            )
            continue
        try:
            cls = CONTROLLERS.get(name)
        except UnknownPluginError as exc:
            errors.append(
                f"{_where(source, text, ('controllers', label))}: controllers.{label}: {exc}"
            )
            continue
        try:
            body, tuning = _tune_controller(name, body, label, top, vinfo, source, text)
        except ConfigError as exc:
            errors += exc.messages
            continue
        key = _params_key(name, cls, body, tuning)
        hit = _PARAMS.get(key) if key is not None else None
        if hit is not None and hit[0] is cls and hit[2] is tuning:
            ctrls.append(ControllerSpec(label, name, cls, hit[1], tuning))
            continue
        try:
            with quiet_stdout():  # a plugin's validators are plugin code
                params = cls.Params.model_validate(body)
        except ValidationError as exc:
            errors += validation_messages(
                exc, source, text, ("controllers", label), data=body, model=cls.Params
            )
            continue
        except Exception as exc:
            if CONTROLLERS.origin(name) == "quad_ctrl" and isinstance(exc, _VALUE_ERRORS):
                # a built-in parameter check that broke on a value: the value is refused
                errors.append(
                    f"{_where(source, text, ('controllers', label))}: controllers.{label}: the "
                    f"parameters are refused ({type(exc).__name__}: {_short(str(exc))}); check "
                    "the magnitudes of the gains"
                )
                continue
            plugin_errors.append(  # the plugin's own bug, named: not a traceback
                f"{_where(source, text, ('controllers', label))}: controllers.{label}: "
                f"controller {name!r} ({escape_text(CONTROLLERS.origin(name))}) raised in its "
                f"Params: {error_text(exc)}"
            )
            continue
        if key is not None:
            if len(_PARAMS) >= _PARAMS_MAX:
                _PARAMS.clear()
            _PARAMS[key] = (cls, params, tuning)  # kept: their id()s stay their own
        ctrls.append(ControllerSpec(label, name, cls, params, tuning))
    d_tables = top.disturbances if top is not None else data.get("disturbances", ())
    dists = []
    for i, table in enumerate(d_tables if isinstance(d_tables, tuple) else ()):
        if not isinstance(table, dict):
            continue  # reported by the top level
        kind = table.get("type")
        if not isinstance(kind, str):
            errors.append(
                f"{_where(source, text, ('disturbances',))}: disturbances[{i}].type: required "
                f"string naming the disturbance; valid: {', '.join(DISTURBANCES.names())}"
            )
            continue
        try:
            cls = DISTURBANCES.get(kind)
        except UnknownPluginError as exc:
            errors.append(
                f"{_where(source, text, ('disturbances', 'type'))}: disturbances[{i}].type: {exc}"
            )
            continue
        try:
            with quiet_stdout():
                params = cls.Params.model_validate(dict(table))
        except ValidationError as exc:
            errors += validation_messages(
                exc, source, text, ("disturbances", i), data=dict(table), model=cls.Params
            )
            continue
        except Exception as exc:
            if DISTURBANCES.origin(kind) == "quad_ctrl" and isinstance(exc, _VALUE_ERRORS):
                errors.append(
                    f"{_where(source, text, ('disturbances',))}: disturbances[{i}]: the "
                    f"parameters are refused ({type(exc).__name__}: {_short(str(exc))})"
                )
                continue
            plugin_errors.append(  # the plugin's own bug, named
                f"{_where(source, text, ('disturbances', 'type'))}: disturbances[{i}]: disturbance "
                f"{kind!r} ({escape_text(DISTURBANCES.origin(kind))}) raised in its Params: "
                f"{error_text(exc)}"
            )
            continue
        if params.t_end is not None and params.t_end <= params.t_start:
            errors.append(
                f"{_where(source, text, ('disturbances', 't_end'))}: disturbances[{i}].t_end: "
                f"must be after t_start = {params.t_start} (got {params.t_end})"
            )
            continue
        try:
            params, relative = _relative_disturbance(kind, params, i, vinfo, source, text)
        except ConfigError as exc:
            errors += exc.messages
            continue
        dists.append(DisturbanceSpec(kind, cls, params, relative))
    if plugin_errors and not errors and top is not None:
        raise PluginError.from_messages(plugin_errors)
    errors += plugin_errors
    if errors or top is None:
        raise ConfigError.from_messages(errors or [f"{source}: invalid scenario"])
    return Scenario(
        top, tuple(ctrls), tuple(dists), source=source, text=text, raw=raw, vehicle_info=vinfo
    )


#: built-in controllers' validated parameters by the exact table they were validated from
_PARAMS: dict[tuple[Any, ...], tuple[type, Any, Any]] = {}
_PARAMS_MAX = 1024


def _params_key(
    name: str, cls: type, body: dict[str, Any], tuning: dict[str, Any] | None
) -> tuple[Any, ...] | None:
    """What a built-in controller's ``Params`` depend on, or None (not kept).

    Built-in parameter classes are frozen and a function of the table (exact items, so
    ``1`` and ``1.0`` differ). A resolved table is named by its tuning record: the one object
    :func:`quad_ctrl.controllers.tuning.resolve_controller` returns for the same input (kept
    with the answer, so that its ``id`` stays its own). A plugin's validators are its own code,
    run every time, and refusals are never kept (their messages name the file).
    """
    if CONTROLLERS.origin(name) != "quad_ctrl":
        return None
    if tuning is not None:
        return (name, id(cls), "record", id(tuning))
    try:
        return (name, id(cls), repr(sorted(body.items())))
    except TypeError:
        return None


def load_scenario(
    path: str | Path, *, vehicle: str | None = None, overrides: tuple[str, ...] | list[str] = ()
) -> Scenario:
    """Read and validate a scenario file (ConfigError on any problem, nothing else).

    Args:
        path: a scenario file, or the name of a shipped scenario (``"paper"``), resolved as the
            CLI does (:func:`quad_ctrl.paths.resolve_scenario`).
        vehicle: fly it on this vehicle instead of its ``[vehicle] model`` (a shipped name or
            a path relative to the working directory).
        overrides: ``KEY=VALUE`` texts (``--set``), applied before validation; the scenario
            records them (``Scenario.overrides``, summary.json ``overrides``).
    """
    p = resolve_scenario(path)
    src = str(p)
    if not p.exists():
        link = broken_link(p)
        if link is not None:
            raise ConfigError(f"{src}: {link}")
        hint = ""
        if p.suffix != ".toml" and "/" not in src:
            hint = f" (nor a shipped scenario: {', '.join(shipped_scenarios())})"
        elif p.suffix in ("", ".toml") and p.stem in shipped_scenarios():  # a checkout's path
            hint = f"; the shipped scenario `{p.stem}` can be run as `quad-ctrl run {p.stem}`"
        raise ConfigError(f"{src}: scenario file not found{hint}")
    if p.is_dir():
        raise ConfigError(f"{src}: is a folder, not a scenario file")
    from quad_ctrl.resources import read_regular

    blob = read_regular(p, "scenario file", _MAX_BYTES)  # regular files only: no FIFO, /dev/zero
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{src}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    if not text.strip():
        raise ConfigError(f"{src}: scenario file is empty")
    return parse_scenario(text, src, vehicle=vehicle, overrides=overrides)
