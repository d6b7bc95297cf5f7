"""A vehicle as a scenario sees it at load time (:func:`inspect_vehicle`, cached)."""

from __future__ import annotations

import contextlib
import functools
import json
import threading
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from quad_ctrl.vehicle.build import _build
from quad_ctrl.vehicle.checked import _check_file
from quad_ctrl.vehicle.constants import SHIPPED_VEHICLES, WRENCH_FIGURES, Mount
from quad_ctrl.vehicle.quadmodel import QuadModel, VehicleInfo
from quad_ctrl.vehicle.resolve import _Resolved, model_sha256, resolve_vehicle
from quad_ctrl.vehicle.wrench import wrench_summary


def inspect_vehicle(
    model: str | Path | None,
    names: Mapping[str, Any] | None = None,
    *,
    base_dir: str | Path | None = None,
    mount: Mount = "free",
) -> VehicleInfo:
    """Check a vehicle file and read its numbers (ConfigError if refused).

    Args:
        model: shipped name or MJCF path (relative to ``base_dir``); None: ``quadrotor``.
        names: ``[vehicle.names]``.
        base_dir: folder of relative paths (the scenario file's).
        mount: the mount ``added`` describes.
    """
    given = {k: v for k, v in (names or {}).items() if v is not None}
    names_json = json.dumps(
        {k: list(v) if k == "rotors" else v for k, v in given.items()}, sort_keys=True
    )
    scope = getattr(_SCOPE, "answers", None)
    key = (str(model), names_json, str(base_dir), mount)
    if scope is not None and key in scope:
        return scope[key]
    label, path = resolve_vehicle(model, base_dir)
    info = _inspect(label, str(path), names_json, model_sha256(path), mount)
    if scope is not None:
        scope[key] = info
    return info


_SCOPE = threading.local()


@contextlib.contextmanager
def vehicles_read_once() -> Iterator[None]:
    """Within: :func:`inspect_vehicle` reads each vehicle's files once, not once per call.

    The same arguments get the same :class:`VehicleInfo` as the first call of the block (one
    set-up of many runs of one vehicle, e.g. a sweep's chunk, flies the files as they were at
    its start); outside it every call checks the files again. Per thread; nested blocks share
    the outermost one's answers.
    """
    if getattr(_SCOPE, "answers", None) is not None:
        yield
        return
    _SCOPE.answers = {}
    try:
        yield
    finally:
        _SCOPE.answers = None


@functools.lru_cache(maxsize=32)
def _inspect(label: str, path: str, names_json: str, sha: str, mount: str) -> VehicleInfo:
    names = json.loads(names_json)
    ck = _check_file(label, Path(path), sha, names_json)
    m = _build(
        mount,
        _Resolved(label, Path(path)),
        names,
        None,
        None,
        None,
        None,
        None,
        0.0,
        0.0,
        0.0,
        (0.0, 0.0, 0.0),
    )
    q = QuadModel.from_model(m)
    auth = q.authority()
    assert q.com_body is not None
    assert q.thrust_max is not None
    assert q.rotor_pos_body is not None
    arm = float(np.max(np.linalg.norm(q.rotor_pos_body[:, :2] - q.com_body[:2], axis=1)))
    wrench = q.form == "wrench"
    if wrench:  # no rotor sites: the arm is the file's own figure, if it states one
        i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_NUMERIC, WRENCH_FIGURES[0])
        arm = float(m.numeric_data[m.numeric_adr[i]]) if i >= 0 else 0.0
    return VehicleInfo(
        model=label,
        path=path,
        names_given=names,
        sha256=sha,
        mass=q.mass,
        inertia=(float(q.inertia[0]), float(q.inertia[1]), float(q.inertia[2])),
        com_body=(float(q.com_body[0]), float(q.com_body[1]), float(q.com_body[2])),
        hover_thrust=q.hover_thrust(),
        authority_hover=(float(auth[0]), float(auth[1]), float(auth[2])),
        thrust_max=tuple(float(v) for v in q.thrust_max),
        arm=arm,
        rotor_time_constant_mjcf=q.rotor_time_constant_mjcf,
        k_flap=q.k_flap,
        drag_coefficient=None
        if q.drag_coefficient is None
        else (
            float(q.drag_coefficient[0]),
            float(q.drag_coefficient[1]),
            float(q.drag_coefficient[2]),
        ),
        added=q.added,
        warnings=ck.warnings,
        shipped=label in SHIPPED_VEHICLES,
        rotor_layout=() if wrench else _rotor_layout(q, ck.rotor_names),
        fluid_density=float(m.opt.density),
        fluid_viscosity=float(m.opt.viscosity),
        form=q.form,
        wrench=tuple(wrench_summary(m, q.wrench_limits, ck.rotor_names)) if wrench else (),
    )


def _rotor_layout(q: QuadModel, names: tuple[str, ...]) -> tuple[dict[str, Any], ...]:
    """Which actuator of the file got which index, where it sits and how it spins."""
    assert q.rotor_pos_body is not None
    assert q.rotor_yaw_coefficient is not None
    assert q.rotor_axis_body is not None
    out = []
    for i, name in enumerate(names):
        k = float(q.rotor_yaw_coefficient[i])
        up = float(q.rotor_axis_body[i][2]) >= 0  # spin seen from above, along the thrust axis
        ccw = (k < 0) == up
        out.append(
            {
                "index": i + 1,
                "actuator": name,
                "position_body": [float(v) for v in q.rotor_pos_body[i]],
                "spin": "CCW" if ccw else "CW",
                "yaw_coefficient": k,
            }
        )
    return tuple(out)
