"""The per-controller CSV of a run: its columns (with units) and its writers."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from quad_ctrl import signals
from quad_ctrl.controllers.base import EXTRA_PREFIX, is_signal_name
from quad_ctrl.locking import MARKER
from quad_ctrl.outputs.csvformat import CONSTANT, EMPTY, FORMAT, SAME_AS, format_rows
from quad_ctrl.outputs.fileio import _UMASK, _fsync_write
from quad_ctrl.rotations import geodesic_angle, quat_to_rpy
from quad_ctrl.sim.runner import RunResult

if TYPE_CHECKING:
    from quad_ctrl.outputs.folder import OutputDir

__all__ = [
    "CSV_COLUMNS",
    "EXTRA_COLUMNS",
    "ROTOR_COLUMNS",
    "csv_columns",
    "is_extra",
    "write_csv",
    "write_csvs",
]

#: CSV columns always present, with units (rotor columns f1..f4 [N] only when rotors fly).
CSV_COLUMNS: dict[str, str] = {
    "t": "s, time of the control step",
    "roll": "rad, ZYX Euler roll (phi) of the true attitude",
    "pitch": "rad, ZYX Euler pitch (theta)",
    "yaw": "rad, ZYX Euler yaw (psi)",
    "att_err": "rad, geodesic attitude error to the reference (quat_ref_*) given to the law",
    "omega_x": "rad/s, true body rate x (roll axis)",
    "omega_y": "rad/s, true body rate y",
    "omega_z": "rad/s, true body rate z",
    "tau_cmd_x": "N m, requested body torque x",
    "tau_cmd_y": "N m, requested body torque y",
    "tau_cmd_z": "N m, requested body torque z",
    "tau_x": "N m, applied body torque x (after actuator limits / mixer)",
    "tau_y": "N m, applied body torque y",
    "tau_z": "N m, applied body torque z",
    "d_x": "N m, true disturbance torque, body x",
    "d_y": "N m, true disturbance torque, body y",
    "d_z": "N m, true disturbance torque, body z",
    "dhat_x": "N m, observer estimate x (empty without an observer)",
    "dhat_y": "N m, observer estimate y",
    "dhat_z": "N m, observer estimate z",
    "quat_w": "-, true attitude quaternion w (body to world)",
    "quat_x": "-, quaternion x",
    "quat_y": "-, quaternion y",
    "quat_z": "-, quaternion z",
    "quat_meas_w": "-, attitude sensor reading w (with its noise)",
    "quat_meas_x": "-, attitude sensor x",
    "quat_meas_y": "-, attitude sensor y",
    "quat_meas_z": "-, attitude sensor z",
    "quat_est_w": "-, attitude estimate w (the sensor itself without an estimator)",
    "quat_est_x": "-, attitude estimate x",
    "quat_est_y": "-, attitude estimate y",
    "quat_est_z": "-, attitude estimate z",
    "roll_meas": "rad, ZYX roll of the attitude sensor reading",
    "pitch_meas": "rad, ZYX pitch of the attitude sensor reading",
    "yaw_meas": "rad, ZYX yaw of the attitude sensor reading",
    "roll_est": "rad, ZYX roll of the attitude estimate",
    "pitch_est": "rad, ZYX pitch of the attitude estimate",
    "yaw_est": "rad, ZYX yaw of the attitude estimate",
    "gyro_x": "rad/s, gyro reading x the controller got (noise and bias included)",
    "gyro_y": "rad/s, gyro reading y",
    "gyro_z": "rad/s, gyro reading z",
    "pos_x": "m, CoM position x (world)",
    "pos_y": "m, CoM position y (world)",
    "pos_z": "m, CoM position z (world)",
    "vel_x": "m/s, CoM velocity x (world; 0 on the test stand)",
    "vel_y": "m/s, CoM velocity y (world)",
    "vel_z": "m/s, CoM velocity z (world)",
    "pos_ref_x": "m, position reference x (world)",
    "pos_ref_y": "m, position reference y (world)",
    "pos_ref_z": "m, position reference z (world)",
    "vel_ref_x": "m/s, velocity reference x (world)",
    "vel_ref_y": "m/s, velocity reference y (world)",
    "vel_ref_z": "m/s, velocity reference z (world)",
    "quat_ref_w": "-, attitude reference w given to the law (position flight: the outer loop's)",
    "quat_ref_x": "-, attitude reference x",
    "quat_ref_y": "-, attitude reference y",
    "quat_ref_z": "-, attitude reference z",
    "quat_nom_w": "-, nominal attitude of the reference w (position references: the flat "
    "attitude of the trajectory; attitude references: quat_ref_*)",
    "quat_nom_x": "-, nominal attitude x",
    "quat_nom_y": "-, nominal attitude y",
    "quat_nom_z": "-, nominal attitude z",
}
ROTOR_COLUMNS = {
    **{f"f{i}": f"N, thrust commanded to rotor{i} (mixer output)" for i in range(1, 5)},
    **{f"f{i}_act": f"N, thrust rotor{i} produced in the last physics step" for i in range(1, 5)},
    "thrust_cmd": "N, collective thrust requested (fixed, or the altitude hold's)",
    "saturated": "-, 1 if the mixer could not meet the request",
}
BATTERY_COLUMNS = {
    "battery_voltage": "V, loaded pack voltage after the step ([battery] only)",
    "battery_charge": "-, pack state of charge, 0..1 ([battery] only)",
}

#: the controller's own signals (Controller.extra_signals), last, one column per name in order
EXTRA_COLUMNS = {
    f"{EXTRA_PREFIX}<name>": "as declared (extra_units), the controller's extra signal of that "
    "name (extra_signals, in their order; quad-ctrl list --json lists them), as its compute "
    "(Command.extra) or compiled law (out[OUT_EXTRA + j]) gave it; 17 significant digits (exact)",
}
#: significant digits of the extra signals (printf ``%.17g``): they round-trip a float64 exactly
_EXTRA_DIGITS = 17


def is_extra(column: str) -> bool:
    """True for a column ``extra_<name>`` of a controller's extra signal (a valid name)."""
    return column.startswith(EXTRA_PREFIX) and is_signal_name(column[len(EXTRA_PREFIX) :])


def csv_columns(result: RunResult) -> list[str]:
    """Column names of ``result``'s CSV."""
    cols = list(CSV_COLUMNS)
    if result.rotor_thrust is not None:
        cols += list(ROTOR_COLUMNS)
    if getattr(result, "battery_voltage", None) is not None:
        cols += list(BATTERY_COLUMNS)
    cols += [EXTRA_PREFIX + name for name in getattr(result, "extra", {})]
    return cols


def _or_zeros(a: Any, n: int, width: int) -> Any:
    return a if a is not None else np.zeros((n, width))


def _csv_chunks(result: RunResult) -> Iterator[bytes]:
    """The CSV's bytes (UTF-8, LF), in chunks: the header line, then row blocks.

    Each number is exactly ``"%.12g" % x`` (extra signals ``"%.17g"``), made in compiled code
    (:mod:`quad_ctrl.outputs.csvformat`).
    """
    rpy = quat_to_rpy(result.quat_wxyz) if len(result.t) else np.zeros((0, 3))
    parts = [
        result.t[:, None],
        rpy,
        geodesic_angle(result.quat_wxyz, result.quat_ref_wxyz)[:, None],
        result.omega_body,
        result.torque_cmd_body,
        result.torque_body,
        result.dist_body,
    ]
    before = np.hstack(parts) if len(result.t) else np.zeros((0, 17))
    n = len(result.t)
    qm = result.quat_meas_wxyz if result.quat_meas_wxyz is not None else result.quat_wxyz
    qe = result.quat_est_wxyz if result.quat_est_wxyz is not None else qm
    gm = result.gyro_meas_body if result.gyro_meas_body is not None else result.omega_body
    after_parts = [
        result.quat_wxyz,
        qm,
        qe,
        quat_to_rpy(qm) if n else np.zeros((0, 3)),
        quat_to_rpy(qe) if n else np.zeros((0, 3)),
        gm,
        result.pos_world,
        _or_zeros(result.vel_world, n, 3),
        _or_zeros(result.pos_ref_world, n, 3),
        _or_zeros(result.vel_ref_world, n, 3),
        result.quat_ref_wxyz
        if result.quat_ref_wxyz is not None
        else np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
        result.quat_nom_wxyz
        if result.quat_nom_wxyz is not None
        else result.quat_ref_wxyz
        if result.quat_ref_wxyz is not None
        else np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
    ]
    if result.rotor_thrust is not None:
        fa = (
            result.rotor_thrust_actual
            if result.rotor_thrust_actual is not None
            else result.rotor_thrust
        )
        tc = result.thrust_collective if result.thrust_collective is not None else np.zeros(n)
        sat = result.saturated if result.saturated is not None else np.zeros(n, dtype=bool)
        after_parts += [result.rotor_thrust, fa, tc[:, None], sat[:, None].astype(float)]
    if getattr(result, "battery_voltage", None) is not None:
        after_parts += [result.battery_voltage[:, None], result.battery_charge[:, None]]
    n_after = sum(p.shape[1] for p in after_parts)
    after = np.hstack(after_parts) if n else np.zeros((0, n_after))
    extra = getattr(result, "extra", {})
    if extra:  # the controller's own signals, last (written exactly)
        after = np.hstack(
            [after, np.column_stack([extra[k] for k in extra]).reshape(n, len(extra))]
        )
    with_dhat = result.dhat_body is not None
    dhat = result.dhat_body if with_dhat else np.zeros((n, 3))  # empty columns without one
    mat = np.ascontiguousarray(np.hstack([before, dhat, after]), dtype=np.float64)
    precs = [12] * (mat.shape[1] - len(extra)) + [_EXTRA_DIGITS] * len(extra)
    yield (",".join(csv_columns(result)) + "\n").encode()
    yield from format_rows(mat, *_column_kinds(mat, precs, () if with_dhat else (17, 18, 19)))


def _column_kinds(
    mat: np.ndarray, precs: list[int], empty: tuple[int, ...]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[int, str]]:
    """:func:`quad_ctrl.outputs.csvformat.format_rows`'s column kinds for ``mat``.

    A column equal bit for bit to an earlier one of the same precision (a reading without
    noise, an estimate that is the reading) repeats that column's text; a column of one value
    throughout (zeros, ...) is that value's text; ``empty`` columns are left empty.
    """
    m = mat.shape[1]
    kind = np.full(m, FORMAT, dtype=np.int64)
    src = np.full(m, -1, dtype=np.int64)
    constants: dict[int, str] = {}
    first: dict[tuple[int, bytes], int] = {}
    for j in range(m):
        if j in empty:
            kind[j] = EMPTY
            continue
        col = np.ascontiguousarray(mat[:, j])
        bits = col.view(np.uint64)
        key = (precs[j], bits.tobytes())
        if key in first:
            kind[j], src[j] = SAME_AS, first[key]
            continue
        first[key] = j
        if len(bits) and np.all(bits == bits[0]):
            kind[j] = CONSTANT
            constants[j] = f"%.{precs[j]}g" % float(col[0])
    return kind, src, np.asarray(precs, dtype=np.int64), constants


def write_csv(result: RunResult, path: Path) -> None:
    """Write one controller's CSV atomically (temporary beside it, then renamed)."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{MARKER}.partial{path.suffix}")
    try:
        _fsync_write(tmp, _csv_chunks(result))
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_csvs(out: OutputDir, results: dict[str, RunResult], staging: Any = None) -> list[str]:
    """Stage every controller's CSV in ``out`` (renamed by the commit); returns the names.

    ``staging`` is accepted for compatibility and ignored: ``out`` stages.
    """
    names = [f"{label}.csv" for label in results]
    out.claim([*names, "summary.json"])
    for label, r in results.items():
        signals.raise_if_requested()
        _fsync_write(out.stage(f"{label}.csv"), _csv_chunks(r))
    return names
