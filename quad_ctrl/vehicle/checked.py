"""What the first compile of a file tells (checked once per file, names and content hash)."""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from quad_ctrl.errors import ConfigError
from quad_ctrl.vehicle.checks import (
    _check_finite,
    _check_rotors,
    _check_sensor,
    _find_body,
    _names,
    _rank_message,
)
from quad_ctrl.vehicle.constants import (
    _DYN_NAMES,
    _SENSOR_KIND,
    F64,
    ROTORS,
    SENSORS,
    TORQUES,
    WRENCH,
)
from quad_ctrl.vehicle.geometry import _allocation, _composite, _site_in_body
from quad_ctrl.vehicle.mjcf import _compile_cached, _drop_missing_assets, _load_spec_files
from quad_ctrl.vehicle.quadmodel import VehicleInfo
from quad_ctrl.vehicle.resolve import _Resolved, model_sha256, resolve_vehicle
from quad_ctrl.vehicle.wrench import is_wrench_form, wrench_actuators


@dataclass(frozen=True)
class _Checked:
    """What the first compile of a file tells (used to edit its spec)."""

    label: str
    path: Path
    sha256: str
    body: str
    rotor_names: tuple[str, ...]
    sensor_names: dict[str, str | None]
    com: F64
    mass: float
    hover_ctrl: F64
    torques_present: bool
    tau_mjcf: tuple[float, ...]
    dyn_mjcf: str
    warnings: tuple[str, ...]
    size: float
    form: str = "rotors"
    wrench_limits: tuple[tuple[float, float, str], ...] = ()


@functools.lru_cache(maxsize=32)
def _check_file(label: str, path: Path, sha: str, names_json: str) -> _Checked:
    nm = _names(json.loads(names_json), str(path))
    nm["_given"] = set(json.loads(names_json).keys())
    spec, files_sha256 = _load_spec_files(path)
    warnings = _drop_missing_assets(spec, path)
    for key in list(spec.keys):  # the testbed makes its own hover keyframe
        spec.delete(key)
    m = _compile_cached(spec, path, files_sha256)
    _check_finite(m, path)
    body = _find_body(spec, m, nm, path)
    bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
    # the wrench form (Menagerie's cf2.xml): recognised by the gears when no rotors are named
    wrench = (
        "rotors" not in nm["_given"]
        and mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, ROTORS[0]) < 0
        and is_wrench_form(m)
    )
    limits: tuple[tuple[float, float, str], ...] = ()
    if wrench:
        ids, limits = wrench_actuators(m, bid, path)
        nm["rotors"] = tuple(
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or "" for a in ids
        )
    else:
        ids = _check_rotors(m, nm, bid, path)
    canon = WRENCH if wrench else ROTORS
    mass, com, _ = _composite(m, bid)
    if mass <= 0:
        raise ConfigError(f"{path}: body {body!r} has no mass")
    alloc = _allocation(m, ids, com)
    if np.linalg.matrix_rank(alloc) < 4:
        raise ConfigError(_rank_message(m, ids, list(nm["rotors"]), alloc, path))
    sensors: dict[str, str | None] = {}
    for key in SENSORS:
        sid = _check_sensor(m, key, nm[key], bid, nm, path)
        sensors[key] = None if sid is None else nm[key]
    # canonical names must not be taken by other elements of the file
    mapping = {nm["rotors"][i]: canon[i] for i in range(4)}
    for new in mapping.values():
        other = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, new)
        if other >= 0 and (
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, other) not in mapping
        ):
            raise ConfigError(
                f"{path}: actuator {new!r} is not one of the rotors ([vehicle.names] rotors = "
                f"{list(nm['rotors'])}), but the testbed names "
                f"{'rotor ' + new[-1] if not wrench else 'a wrench actuator'} so; rename it"
            )
    for key, old in sensors.items():
        other = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, key)
        if other >= 0 and old != key and key not in [v for v in sensors.values() if v]:
            raise ConfigError(
                f"{path}: sensor {key!r} is not the vehicle's {_SENSOR_KIND[key]} "
                f"([vehicle.names] {key} = {old!r}), but the testbed uses that name; rename it"
            )
    torques = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in TORQUES]
    torques_present = all(t >= 0 for t in torques)
    if any(t >= 0 for t in torques):
        for j, t in enumerate(torques):
            g = np.asarray(m.actuator_gear[t]) if t >= 0 else None
            ok = (
                g is not None
                and m.actuator_trntype[t] == mujoco.mjtTrn.mjTRN_SITE
                and np.allclose(g[:3], 0)
                and np.allclose(np.delete(g[3:], j), 0)
                and g[3 + j] == 1
            )
            if ok:
                site = int(m.actuator_trnid[t, 0])
                _, rot = _site_in_body(m, site)
                ok = np.allclose(rot, np.eye(3), atol=1e-9)
            if not ok:
                raise ConfigError(
                    f"{path}: actuators named {', '.join(TORQUES)} must be the three ideal unit "
                    "body torques on a site aligned with the body (or absent: the testbed adds "
                    "them)"
                )
    # hover thrusts: least-norm allocation of [m g, 0, 0, 0], within the limits
    g = float(np.linalg.norm(m.opt.gravity))
    f = np.linalg.pinv(alloc) @ np.array([mass * g, 0.0, 0.0, 0.0])
    if wrench:
        lo, hi = np.array([v[0] for v in limits]), np.array([v[1] for v in limits])
    else:
        lo = np.array([m.actuator_ctrlrange[a, 0] for a in ids])
        hi = np.array([m.actuator_ctrlrange[a, 1] for a in ids])
    if np.any(f > hi + 1e-9):
        warnings.append(
            f"the rotors cannot hover the vehicle: hover needs {np.max(f):.4g} N on a rotor, the "
            f"limit is {np.min(hi):.4g} N"
        )
    taus = []
    dyns = set()
    for a in ids:
        dyn = int(m.actuator_dyntype[a])
        dyns.add(_DYN_NAMES[dyn])
        taus.append(float(m.actuator_dynprm[a, 0]) if dyn != mujoco.mjtDyn.mjDYN_NONE else 0.0)
    pos = np.array([_site_in_body(m, int(m.actuator_trnid[a, 0]))[0] for a in ids])
    size = float(np.max(np.linalg.norm(pos[:, :2] - com[:2], axis=1)))
    return _Checked(
        label=label,
        path=path,
        sha256=sha,
        body=body,
        rotor_names=tuple(nm["rotors"]),
        sensor_names=sensors,
        com=com,
        mass=mass,
        hover_ctrl=np.clip(f, lo, hi),
        torques_present=torques_present,
        tau_mjcf=tuple(taus),
        dyn_mjcf="/".join(sorted(dyns)),
        warnings=tuple(warnings),
        size=size,
        form="wrench" if wrench else "rotors",
        wrench_limits=limits,
    )


def _checked(vehicle: Any, names: Mapping[str, Any] | None) -> _Checked:
    if isinstance(vehicle, VehicleInfo):
        label, path = vehicle.model, Path(vehicle.path)
        names = vehicle.names_given if names is None else names
    elif isinstance(vehicle, _Resolved):
        label, path = vehicle.model, vehicle.path
    else:
        label, path = resolve_vehicle(vehicle)
    given = {
        k: (list(v) if k == "rotors" else v) for k, v in (names or {}).items() if v is not None
    }
    _names(given, str(path))  # key and shape errors first
    return _check_file(label, path, model_sha256(path), json.dumps(given, sort_keys=True))
