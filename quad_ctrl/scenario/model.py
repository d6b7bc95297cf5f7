"""The validated scenario (:class:`Scenario`) and its controller and disturbance entries."""

from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quad_ctrl.controllers import ControllerParams
from quad_ctrl.disturbances import DisturbanceParams
from quad_ctrl.errors import UnknownPluginError
from quad_ctrl.scenario.schema import ScenarioFile

if TYPE_CHECKING:
    from quad_ctrl.vehicle.aero import DragModel
    from quad_ctrl.vehicle.quadmodel import VehicleInfo


@dataclass(frozen=True)
class ControllerSpec:
    """One controller entry: its label, registered name, class and validated params."""

    label: str
    name: str
    cls: type
    params: ControllerParams
    tuning: dict[str, Any] | None = None


@dataclass(frozen=True)
class DisturbanceSpec:
    """One disturbance entry: registered name, class and validated params."""

    name: str
    cls: type
    params: DisturbanceParams
    relative: dict[str, Any] | None = None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes:
        file: the validated top-level tables.
        controllers: controller entries in file order.
        disturbances: disturbance entries in file order.
        source: the file path ("<string>" when parsed from text).
        text: the file's text.
        overrides: the ``--set KEY=VALUE`` texts applied to the file, in order (none: ``()``).
        vehicle_info: the vehicle as loaded (:class:`quad_ctrl.vehicle.VehicleInfo`): its
            file, mass, inertia, authority; pass it to ``build_model(vehicle=...)``.
    """

    file: ScenarioFile
    controllers: tuple[ControllerSpec, ...]
    disturbances: tuple[DisturbanceSpec, ...]
    source: str = "<string>"
    text: str = ""
    raw: dict[str, Any] = field(default_factory=dict)
    overrides: tuple[str, ...] = ()
    vehicle_info: VehicleInfo | None = None

    def __post_init__(self) -> None:
        self.drag  # noqa: B018  (a drag the vehicle cannot fly is refused at load)

    @functools.cached_property
    def drag(self) -> DragModel:
        """The run's aerodynamic drag (:class:`quad_ctrl.vehicle.aero.DragModel`), made once."""
        from quad_ctrl.vehicle.aero import resolve_drag

        gusts = [
            getattr(d.params, "drag_coeff", None) for d in self.disturbances if d.cls.moves_air
        ]
        return resolve_drag(
            getattr(self.file.vehicle, "drag", None),
            self.vehicle_info,
            gusts,
            self.source,
            self.file.vehicle.mount,
        )

    def vehicle_summary(self) -> dict[str, Any] | None:
        """``summary.json``'s ``vehicle``: {model, sha256, mass, inertia, added, drag}."""
        if self.vehicle_info is None:
            return None
        return {**self.vehicle_info.summary(), "drag": self.drag.summary()}

    @property
    def name(self) -> str:
        """Scenario name (the file's ``name`` or its stem)."""
        if self.file.name:
            return self.file.name
        return Path(self.source).stem if self.source != "<string>" else "scenario"

    @property
    def n_sub(self) -> int:
        """Physics steps per control period."""
        return round(self.file.control.period / self.file.physics.timestep)

    @property
    def n_steps(self) -> int:
        """Physics steps in the run (duration rounded down to whole control periods)."""
        n_ctrl = math.floor(self.file.duration / self.file.control.period + 1e-9)
        return n_ctrl * self.n_sub

    def duration_note(self) -> str | None:
        """One line when ``duration`` is not a whole number of control periods, else None.

        The run then covers the whole periods only (:attr:`n_steps`), shorter than the file says.
        """
        period, duration = self.file.control.period, self.file.duration
        covered = math.floor(duration / period + 1e-9) * period
        if abs(duration - covered) <= 1e-9 * max(duration, period):
            return None
        return (
            f"duration = {duration:.12g} s is not a whole number of control periods "
            f"(control.period = {period:.12g} s): the run covers {covered:.12g} s "
            f"({round(covered / period)} periods)"
        )

    def controller(self, label: str) -> ControllerSpec:
        """The entry labelled ``label`` (ConfigError listing the labels otherwise)."""
        for c in self.controllers:
            if c.label == label:
                return c
        raise UnknownPluginError(
            f"controller {label!r} is not in scenario {self.source}; "
            f"valid: {', '.join(c.label for c in self.controllers)}"
        )

    def replace(self, changes: Mapping[str, Any]) -> Scenario:
        """A validated variant with each dotted key set to its value, in the given order.

        The keys are the scenario file's (``plant.inertia_scale``, ``plant.inertia_scale[2]``,
        ``controllers.hinf.a``, ``disturbances[0].scale``): the same key paths, set the same
        way, as ``--set KEY=VALUE`` and sweep parameters (:mod:`quad_ctrl.scenario.keypath`).
        The variant is validated like a file, and records the changes after this scenario's
        own under ``overrides`` (as ``KEY=VALUE``, so a run's ``summary.json`` lists them).

        Example: ``load_scenario("paper").replace({"plant.inertia_scale": 1.2})``.

        Raises:
            ConfigError: a key that is not a key path or cannot be set (naming the key), or a
                value the file's validation refuses (naming the key and the value).
        """
        import copy
        import dataclasses

        from quad_ctrl.errors import ConfigError, escape_text
        from quad_ctrl.scenario.keypath import KEY_PATH, set_key
        from quad_ctrl.scenario.loading import scenario_from_data

        if not isinstance(changes, Mapping):
            raise ConfigError(
                f"{self.source}: replace: give a mapping of key paths to values, e.g. "
                f"{{'plant.inertia_scale': 1.2}}, got {type(changes).__name__}"
            )
        raw = copy.deepcopy(self.raw)
        texts = []
        for key, value in changes.items():
            if not isinstance(key, str) or not KEY_PATH.fullmatch(key):
                raise ConfigError(
                    f"{self.source}: replace: key {escape_text(str(key))!r} is not a dotted "
                    "scenario key (e.g. plant.inertia_scale, controllers.hinf.a)"
                )
            plain = _plain(value)
            set_key(raw, key, plain, src=f"{self.source}: replace {key}")
            texts.append(f"{key}={_toml_value(plain)}")
        sc = scenario_from_data(raw, f"{self.source} (with replace)")
        return dataclasses.replace(
            sc, source=self.source, text=self.text, overrides=(*self.overrides, *texts)
        )

    def disturbance_tracks(self, t: Any, rng: Any) -> tuple[Any, Any]:
        """The summed disturbance torques at times ``t`` [s]: (body (N, 3), world (N, 3)) [N m].

        The torque part of :meth:`wrench_tracks` (so the moment r x f of a body-frame force
        applied off the centre of mass is included, as the loop applies it).
        """
        w = self.wrench_tracks(t, rng)
        return w.torque_body, w.torque_world

    def wrench_tracks(self, t: Any, rng: Any) -> Any:
        """The summed disturbance wrench at times ``t`` [s] (a WrenchTracks).

        Torques, forces, wind and drag coefficients: :func:`quad_ctrl.disturbances.wrench_tracks`.

        Each model is built fresh and draws its random parameters from ``rng`` in file order,
        (the same draws for the same generator state).
        """
        return self.evaluate_tracks(self.disturbance_models(rng), t)

    def evaluate_tracks(self, models: list[Any], t: Any) -> Any:
        """The summed disturbance wrench of built ``models`` (:meth:`disturbance_models`) at ``t``.

        A model's torque, force and wind are functions of time once it is reset (the
        Disturbance contract), so the loop builds each track's models once and evaluates them
        window by window.
        """
        from quad_ctrl.disturbances import wrench_tracks

        with self._guard_plugins("evaluated"):
            return wrench_tracks(models, t)

    def disturbance_models(self, rng: Any) -> list[Any]:
        """The disturbance models, built and reset from ``rng`` in file order.

        A disturbance plugin whose code raises is refused naming it
        (:class:`~quad_ctrl.errors.PluginError`, exit 2), not a traceback.
        """
        with self._guard_plugins("built or reset"):
            dists = [d.cls(d.params) for d in self.disturbances]
            for d in dists:
                d.reset(rng)
        return dists

    @contextlib.contextmanager
    def _guard_plugins(self, what: str) -> Iterator[None]:
        """Stdout to stderr; an error of a disturbance plugin's code becomes a PluginError."""
        from quad_ctrl.disturbances import DISTURBANCES
        from quad_ctrl.errors import PluginError
        from quad_ctrl.plugin_guard import error_text, quiet_stdout

        try:
            with quiet_stdout():
                yield
        except (Exception, SystemExit) as exc:
            if isinstance(exc, PluginError):
                raise
            foreign = sorted(
                {d.name for d in self.disturbances if DISTURBANCES.origin(d.name) != "quad_ctrl"}
            )
            if not foreign:
                raise  # quad_ctrl's own models: not a plugin's error
            raise PluginError(
                f"{self.source}: disturbances: plugin disturbance(s) "
                f"{', '.join(map(repr, foreign))} raised when {what}: {error_text(exc)}"
            ) from exc

    def to_json(self) -> dict[str, Any]:
        """The parsed scenario as JSON-ready data (for summary.json)."""
        data = self.file.model_dump(mode="json")
        data["controllers"] = {
            c.label: {
                "controller": c.name,
                **c.params.model_dump(mode="json", by_alias=True),
                **({"tuning": c.tuning} if c.tuning is not None else {}),
            }
            for c in self.controllers
        }
        data["disturbances"] = [
            {**d.params.model_dump(mode="json"), **({"relative": d.relative} if d.relative else {})}
            for d in self.disturbances
        ]
        data["name"] = self.name
        return data


def _plain(value: Any) -> Any:
    """A value as parsed TOML holds it: lists for sequences, Python numbers for numpy's."""
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return _plain(value.tolist())  # a numpy array or scalar
    return value


def _toml_value(value: Any) -> str:
    """``value`` written as TOML (the VALUE of a recorded ``KEY=VALUE``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        if math.isfinite(value):
            return repr(value)
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        import json

        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    return repr(value)
