"""What a scenario states relative to its vehicle, made numbers; the plant's checks.

The vehicle is loaded (:func:`quad_ctrl.vehicle.inspect_vehicle`), and controller gains,
inertias and disturbances given relative to it are resolved (:mod:`quad_ctrl.controllers.tuning`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from quad_ctrl.errors import ConfigError
from quad_ctrl.scenario.messages import _where
from quad_ctrl.scenario.schema import ScenarioFile


def _looks_like_path(name: str) -> bool:
    from quad_ctrl.vehicle import shipped_vehicles

    return name not in shipped_vehicles() or "/" in name or name.endswith(".xml")


def _resolve_vehicle(
    top: ScenarioFile, source: str, text: str, override: str | None
) -> tuple[ScenarioFile, Any]:
    """Load the vehicle; make the payload fraction and the rate loop's inertia numbers."""
    from quad_ctrl.controllers.tuning import QUADROTOR_RATE_INERTIA
    from quad_ctrl.vehicle import inspect_vehicle

    veh = top.vehicle
    src = Path(source)
    base = src.parent if source not in ("<string>", "<data>") and src.is_file() else None
    names = veh.names.model_dump(exclude_none=True) if veh.names is not None else None
    where = (
        f"--vehicle {override}"
        if override is not None
        else f"{_where(source, text, ('vehicle', 'model'))}: vehicle.model"
    )
    try:
        info = inspect_vehicle(veh.model, names, base_dir=base, mount=veh.mount)
    except ConfigError as exc:
        raise ConfigError.from_messages([f"{where}: {m}" for m in exc.messages]) from None
    form_error = _form_error(veh.actuation, info.form)
    if form_error is not None:
        raise ConfigError(f"{_where(source, text, ('vehicle', 'actuation'))}: {form_error}")
    plant = top.plant
    if plant.payload_mass_fraction is not None:
        plant = plant.model_copy(update={"payload_mass": plant.payload_mass_fraction * info.mass})
    if plant.payload_offset_unit == "arm":
        off = tuple(float(v * info.arm) for v in plant.payload_offset)
        plant = plant.model_copy(update={"payload_offset": off, "payload_offset_unit": "m"})
    rate = top.rate_loop
    if rate.inertia is None or rate.inertia == "vehicle":
        j = (
            QUADROTOR_RATE_INERTIA
            if rate.inertia is None and info.model == "quadrotor"
            else info.inertia
        )
        rate = rate.model_copy(update={"inertia": tuple(j)})
    return top.model_copy(update={"plant": plant, "rate_loop": rate}), info


def _form_error(actuation: str, form: str) -> str | None:
    """Why ``[vehicle] actuation`` cannot drive a vehicle of this actuator form (None: it can)."""
    if actuation == "wrench" and form != "wrench":
        return (
            "vehicle.actuation = 'wrench' needs a file whose actuators are one body thrust and "
            "three body moments (gear 0 0 1 0 0 0, 0 0 0 1 0 0, ...); this vehicle has four "
            "rotors: use actuation = 'rotors'"
        )
    if actuation == "rotors" and form == "wrench":
        return (
            "vehicle.actuation = 'rotors': this vehicle's actuators are one body thrust and "
            "three body moments (the wrench form of Menagerie's Crazyflie cf2.xml), not four "
            "rotors: use actuation = 'wrench'"
        )
    return None


def _plant_inertia(top: ScenarioFile, vinfo: Any) -> tuple[float, float, float]:
    from quad_ctrl.vehicle import base_inertia

    if top.plant.inertia is not None:
        return tuple(top.plant.inertia)  # type: ignore[return-value]
    base = vinfo.inertia if vinfo is not None else base_inertia()
    a, b, c = (float(x * f) for x, f in zip(base, top.plant.scale3(), strict=True))
    return (a, b, c)


def _tune_controller(
    name: str,
    body: dict[str, Any],
    label: str,
    top: ScenarioFile | None,
    vinfo: Any,
    source: str,
    text: str,
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    from quad_ctrl.controllers.tuning import resolve_controller

    def where(key: str) -> str:
        return f"{_where(source, text, ('controllers', label, key))}: controllers.{label}.{key}"

    if top is None:
        return resolve_controller(name, body, None, None, 1.0, where)
    return resolve_controller(
        name,
        body,
        vinfo,
        _plant_inertia(top, vinfo) if vinfo is not None else None,
        top.control.period,
        where,
    )


def _relative_disturbance(
    kind: str, params: Any, i: int, vinfo: Any, source: str, text: str
) -> tuple[Any, dict[str, Any] | None]:
    from quad_ctrl.disturbances.relative import resolve_disturbance

    def where(key: str) -> str:
        return f"{_where(source, text, ('disturbances', key))}: disturbances[{i}].{key}"

    return resolve_disturbance(kind, params, vinfo, where)


def _check_plant(top: ScenarioFile, source: str, text: str, vinfo: Any = None) -> None:
    """The plant inertia must be a physical rigid body (MuJoCo refuses A + B < C)."""
    plant = top.plant
    j = _plant_inertia(top, vinfo)
    key = "plant.inertia" if plant.inertia is not None else "plant.inertia_scale"
    a, b, c = j
    if a + b < c or a + c < b or b + c < a:
        raise ConfigError(
            f"{_where(source, text, tuple(key.split('.')))}: {key}: the plant inertia "
            f"{[round(x, 9) for x in j]} kg m^2 is not a rigid body (needs Jx + Jy >= Jz and "
            "every other pairing; MuJoCo refuses it)"
        )


def _check_limits(top: ScenarioFile, source: str, text: str, vinfo: Any = None) -> None:
    """Bounds MuJoCo's compiler and the step cap impose (see quad_ctrl.resources)."""
    from quad_ctrl.resources import MJ_MAXVAL, MJ_MINVAL, check_steps

    plant = top.plant
    j = _plant_inertia(top, vinfo)
    key = "plant.inertia" if plant.inertia is not None else "plant.inertia_scale"
    if min(j) < MJ_MINVAL:
        raise ConfigError(
            f"{_where(source, text, tuple(key.split('.')))}: {key}: plant inertia {list(j)} "
            f"kg m^2 has a component below MuJoCo's mjMINVAL = {MJ_MINVAL:g} kg m^2 (the "
            "compiler refuses it)"
        )
    if max(j) > MJ_MAXVAL:
        raise ConfigError(
            f"{_where(source, text, tuple(key.split('.')))}: {key}: plant inertia {list(j)} "
            f"kg m^2 has a component above MuJoCo's mjMAXVAL = {MJ_MAXVAL:g} (values beyond it "
            "are MuJoCo's sign of a diverged simulation)"
        )
    n_ctrl = math.floor(top.duration / top.control.period + 1e-9)
    n_steps = n_ctrl * round(top.control.period / top.physics.timestep)
    check_steps(n_steps, _where(source, text, ("duration",)))
