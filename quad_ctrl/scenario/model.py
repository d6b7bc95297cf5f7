"""The validated scenario (:class:`Scenario`) and its controller and disturbance entries."""

from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Iterator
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

    def controller(self, label: str) -> ControllerSpec:
        """The entry labelled ``label`` (ConfigError listing the labels otherwise)."""
        for c in self.controllers:
            if c.label == label:
                return c
        raise UnknownPluginError(
            f"controller {label!r} is not in scenario {self.source}; "
            f"valid: {', '.join(c.label for c in self.controllers)}"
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
        from quad_ctrl.disturbances import wrench_tracks

        with self._guard_plugins("evaluated"):
            return wrench_tracks(self.disturbance_models(rng), t)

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
