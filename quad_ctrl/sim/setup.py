"""Set-up of the loop's runs: the model keywords, grouping into batches, initial state, tracks."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from quad_ctrl import rotations
from quad_ctrl.controllers import Controller
from quad_ctrl.controllers import kernel_api as KA
from quad_ctrl.model import QuadModel, build_model
from quad_ctrl.scenario import Scenario

__all__ = [
    "Member",
    "inertia_of",
    "initial_state",
    "member",
    "mjcf_rotor_time_constant",
    "model_kwargs",
    "structure",
]

F64 = NDArray[np.float64]


def initial_state(scenario: Scenario) -> tuple[F64, F64]:
    """(quat_wxyz (4,), omega_body (3,) [rad/s]) from the scenario's ``[initial]`` table."""
    ini = scenario.file.initial
    q0 = rotations.euler_zyx_to_quat(ini.euler_zyx)
    if ini.omega_body is not None:
        w0 = np.array(ini.omega_body, dtype=float)
    elif ini.euler_rates_zyx is not None:
        w0 = rotations.euler_rates_to_omega_body(ini.euler_zyx, ini.euler_rates_zyx)
    else:
        w0 = np.zeros(3)
    return q0, w0


# --------------------------------------------------------------------------------------------
# grouping


@dataclass
class Member:
    """One run of a group: its scenario, controller label, a B = 1 controller and its kernel."""

    scenario: Scenario
    label: str
    controller: Controller  # a B = 1 instance (compiled laws; the group builds its own for Python)
    law: KA.CompiledLaw | None


def plant_inertia(sc: Scenario) -> tuple[float, float, float] | None:
    return sc.file.plant.inertia


def model_kwargs(sc: Scenario) -> dict[str, Any]:
    """build_model keywords of the scenario; the loop steps lag, delays and noise itself."""
    sf = sc.file
    kw: dict[str, Any] = dict(
        vehicle=getattr(sc, "vehicle_info", None),
        timestep=sf.physics.timestep,
        integrator=sf.physics.integrator,
        rotor_time_constant=0.0,
        rotor_delay=0.0,
        sensor_delay=0.0,
        payload_mass=sf.plant.payload_mass,
        payload_offset=sf.plant.payload_offset,
    )
    if sf.plant.inertia is not None:
        kw["inertia"] = sf.plant.inertia
    else:
        kw["inertia_scale"] = sf.plant.scale3()
    return kw


def structure(m: Member) -> tuple[Any, ...]:
    """Key of the runs that can share one batch: model structure, control period and law.

    Plant inertia is not in it (batches carry it per run); a compiled law's parameters are not
    either (per-vehicle arrays); a Python law's parameters are (one instance per batch).
    """
    sf = m.scenario.file
    kw = model_kwargs(m.scenario)
    kw.pop("inertia", None)
    kw.pop("inertia_scale", None)
    law = m.law
    if law is not None:
        lkey: tuple[Any, ...] = ("kernel", id(law.update), law.params.shape, law.state_size)
    else:
        spec = m.scenario.controller(m.label)
        lkey = ("python", spec.name, spec.params.model_dump_json(by_alias=True))
    return (
        sf.vehicle.mount,
        sf.vehicle.actuation,
        tuple(sorted((k, repr(v)) for k, v in kw.items())),
        m.scenario.n_sub,
        lkey,
    )


def member(sc: Scenario, label: str, force_python: bool) -> Member:
    """The run of controller ``label`` of ``sc`` (its compiled form unless ``force_python``)."""
    spec = sc.controller(label)
    inst = spec.cls(spec.params, dt=sc.file.control.period, batch_size=1)
    law = None if force_python else inst.compiled()
    if law is not None and not isinstance(law, KA.CompiledLaw):
        raise TypeError(
            f"controller {spec.name!r}: compiled() must return a CompiledLaw or None, "
            f"got {type(law).__name__}"
        )
    return Member(sc, label, inst, law)


def mjcf_rotor_time_constant(sc: Scenario) -> float:
    """The MJCF's own first-order rotor lag [s] (dynprm of filter/filterexact rotors; 0: none)."""
    m = build_model(
        sc.file.vehicle.mount,
        timestep=sc.file.physics.timestep,
        vehicle=getattr(sc, "vehicle_info", None),
    )
    q = QuadModel.from_model(m)
    taus = []
    for aid in q.rotor_ids:
        if m.actuator_dyntype[aid] in (mujoco.mjtDyn.mjDYN_FILTER, mujoco.mjtDyn.mjDYN_FILTEREXACT):
            taus.append(float(m.actuator_dynprm[aid, 0]))
        else:
            taus.append(0.0)
    return max(taus)


def inertia_of(sc: Scenario) -> F64:
    """The plant's diagonal inertia [kg m^2] of the scenario's compiled model."""
    m = build_model(sc.file.vehicle.mount, **model_kwargs(sc))
    return QuadModel.from_model(m).inertia.copy()
