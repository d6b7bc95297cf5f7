"""Where a free-flying vehicle starts: ``initial.position`` and ``initial.velocity``.

Both describe the imu site, the point the position loop flies and the references describe
(world frame): the vehicle is placed so that its imu site is at ``initial.position`` [m] and
moves with ``initial.velocity`` [m/s] at t = 0, with the attitude and body rate of
``[initial]``. Without ``initial.position`` the site starts at the position reference's own
start (:func:`reference_start`: a circle's ``center + (radius, 0, 0)``, a figure-eight's
``center``, a hover's ``position``), and otherwise where the model's ``hover`` keyframe puts
it. References that start at the vehicle by definition (``hover`` without ``position``,
``position_step``, ``waypoints``, attitude references) have no start of their own.

When a position reference starts more than :data:`START_TOL_M` from the vehicle's initial
position, :func:`start_warning` says so (printed once per command, on stderr).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from quad_ctrl import rotations

__all__ = ["START_TOL_M", "place_free_vehicle", "reference_start", "start_warning"]

F64 = NDArray[np.float64]

#: distance [m] between the vehicle's initial position and a position reference's start above
#: which the run is warned of (the reference would begin with a jump of that size)
START_TOL_M = 0.05


def reference_start(sf: Any) -> F64 | None:
    """Where the scenario's position reference starts on its own [m, world], or None.

    Evaluated from the reference's closed form at t = 0 (:mod:`quad_ctrl.references`); None
    for references that start wherever the vehicle starts.

    Args:
        sf: a :class:`quad_ctrl.scenario.ScenarioFile`.
    """
    from quad_ctrl.references import tracks_from_reference

    ref = sf.reference
    own = ref.type in ("circle", "figure_eight") or (
        ref.type == "hover" and ref.position is not None
    )
    if not own:
        return None
    tr = tracks_from_reference(ref, np.zeros(1), pos0_world=np.zeros(3))
    return np.asarray(tr["pos_ref_world"][0], dtype=float)


def place_free_vehicle(
    sf: Any,
    origin_world: F64,
    velocity_world: F64,
    site_body: F64,
    quat0_wxyz: F64,
    omega0_body: F64,
) -> bool:
    """Set a free vehicle's translation so that its imu site starts as ``[initial]`` says.

    Writes the free joint's translation in place: ``origin_world`` (its qpos, the body origin
    [m]) = p - R r_site and ``velocity_world`` (its qvel, the body origin's velocity in the
    world frame [m/s], MuJoCo's free-joint convention) = v - (R omega_body) x (R r_site), with
    R the initial attitude and r_site the imu site in the body frame. Without
    ``initial.position`` and without a reference start the keyframe's position is kept.

    Args:
        sf: the scenario file.
        origin_world: (3,) view of the free joint's qpos translation [m], written.
        velocity_world: (3,) view of the free joint's qvel translation [m/s], written.
        site_body: (3,) imu site in the body frame [m].
        quat0_wxyz: (4,) initial attitude (w, x, y, z).
        omega0_body: (3,) initial body rate [rad/s].

    Returns:
        True when the position was set (from ``initial.position`` or the reference's start).
    """
    ini = sf.initial
    r0 = rotations.quat_to_matrix(np.asarray(quat0_wxyz, dtype=float))
    lever = r0 @ np.asarray(site_body, dtype=float)  # origin -> site, world [m]
    p = np.asarray(ini.position, dtype=float) if ini.position is not None else reference_start(sf)
    if p is not None:
        origin_world[:] = p - lever
    if ini.velocity is not None:
        omega_world = r0 @ np.asarray(omega0_body, dtype=float)
        velocity_world[:] = np.asarray(ini.velocity, dtype=float) - np.cross(omega_world, lever)
    return p is not None


def start_warning(sc: Any) -> str | None:
    """One line when a position reference starts more than :data:`START_TOL_M` away, else None.

    Compares the reference's start (:func:`reference_start`) with ``initial.position``; only an
    explicit ``initial.position`` can differ (the default is the reference's start).
    """
    sf = sc.file
    if sf.vehicle.mount != "free" or sf.initial.position is None:
        return None
    start = reference_start(sf)
    if start is None:
        return None
    dist = float(np.linalg.norm(start - np.asarray(sf.initial.position, dtype=float)))
    if dist <= START_TOL_M:
        return None
    shown = ", ".join(f"{v:.4g}" for v in start)
    return (
        f"the {sf.reference.type} reference starts at ({shown}) m, {dist:.3g} m from "
        f"initial.position (more than {START_TOL_M:g} m): the run begins with a jump of the "
        "position error; leave initial.position out to start on the reference"
    )
