"""What a run of the loop produced: termination names, streamed metrics, the typed outcome."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from quad_ctrl.controllers import Command
from quad_ctrl.controllers import kernel_api as KA
from quad_ctrl.controllers.base import extra_values
from quad_ctrl.metrics import Metrics
from quad_ctrl.sim import layout as L

if TYPE_CHECKING:
    from quad_ctrl.sim.group import Group

__all__ = [
    "TERMINATIONS",
    "Outcome",
    "command_into",
    "describe",
    "ended_before_start",
    "group_outcome",
    "metrics_from_acc",
    "warn_unlogged_dhat",
]

F64 = NDArray[np.float64]

#: status code -> termination name (``completed`` is the only normal end).
TERMINATIONS = {
    L.COMPLETED: "completed",
    L.DIVERGED: "diverged",
    L.MUJOCO_WARNING: "mujoco_warning",
    L.NONFINITE_STATE: "nonfinite_state",
    L.OUT_OF_ENVELOPE: "out_of_envelope",
    L.CONTROLLER_NONFINITE: "controller_nonfinite",
    L.DISTURBANCE_NONFINITE: "disturbance_nonfinite",
    L.CONTROLLER_ERROR: "controller_error",
    L.MUJOCO_ERROR: "mujoco_error",
}
_WARNING_NAMES = sorted(
    (n for n in mujoco.mjtWarning.__members__ if n != "mjNWARNING"),
    key=lambda n: int(mujoco.mjtWarning.__members__[n]),
)


@dataclass
class Outcome:
    """What one run produced.

    Attributes:
        label, controller: the scenario's label and the registered name.
        termination: ``completed`` or a failure name; termination_time [s] (None if completed).
        message: human-readable detail.
        metrics: streamed metrics of the run.
        peak_error_after: max attitude error from ``acceptance.max_att_err_after`` on [rad].
        altitude_peak_error: max |z - z_ref| [m] (free flight; 0 on the stand).
        altitude_min: lowest height of the body origin [m] (free flight; None on the stand).
        quat_final_wxyz: (4,) true attitude at the last control step.
        log: (rows, LG_LEN + its extra signals) per-control-step log (layout
            :mod:`quad_ctrl.sim.layout`), or None.
        plant_inertia: simulated diagonal inertia [kg m^2]; controller_inertia: the law's (or None).
        has_observer: the law estimates the disturbance; rotors: rotor actuation; battery: a
            ``[battery]`` (its voltage and charge are in the log).
        wall_time_s: wall-clock time of the group's loop [s].
        extra_signals, extra_units: the controller's extra signals (in ``log`` from
            ``layout.LG_EXTRA``, in this order) and their units (None: not declared).
    """

    label: str
    controller: str
    termination: str
    termination_time: float | None
    message: str
    metrics: Metrics
    peak_error_after: float
    altitude_peak_error: float
    altitude_min: float | None
    quat_final_wxyz: F64
    log: F64 | None
    plant_inertia: F64
    controller_inertia: F64 | None
    has_observer: bool
    rotors: bool
    wall_time_s: float = 0.0
    battery: bool = False
    extra_signals: tuple[str, ...] = ()
    extra_units: tuple[str | None, ...] = ()


def ended_before_start(m: Any, termination: str, message: str) -> Outcome:
    """The outcome of run ``m`` (a :class:`~quad_ctrl.sim.setup.Member`) that never stepped.

    Its controller could not be built (``controller_error``), or MuJoCo raised while its model
    and state were set up (``mujoco_error``); the time is 0 and every metric NaN.
    """
    acc = np.zeros(L.AC_LEN)
    sf = m.scenario.file
    spec = m.scenario.controller(m.label)
    return Outcome(
        label=m.label,
        controller=spec.name,
        termination=termination,
        termination_time=0.0,
        message=message,
        metrics=metrics_from_acc(acc, sf.control.period, sf.metrics.settling_band, False, False),
        peak_error_after=float("nan"),
        altitude_peak_error=float("nan"),
        altitude_min=None,
        quat_final_wxyz=np.full(4, np.nan),
        log=None,
        plant_inertia=np.full(3, np.nan),
        controller_inertia=None,
        has_observer=bool(spec.cls.has_observer),
        rotors=sf.vehicle.actuation == "rotors",
    )


#: controller classes already warned about an unlogged ``dhat_body`` (once per process)
_WARNED_DHAT: set[type] = set()


def warn_unlogged_dhat(cls: type) -> None:
    """Warn once per class (stderr): its compute returned ``dhat_body`` without ``has_observer``.

    A class that does not set ``has_observer = True`` has no observer columns: its estimate is
    neither logged nor scored (``observer_rms``), so it is dropped, and the user is told.
    """
    if cls in _WARNED_DHAT:
        return
    _WARNED_DHAT.add(cls)
    import sys

    from quad_ctrl.errors import escape_text

    print(
        f"quad-ctrl: warning: controller {escape_text(cls.__module__)}."
        f"{escape_text(cls.__qualname__)} returned Command.dhat_body but does not set "
        "has_observer = True: the estimate is not logged or scored (observer_rms); set the "
        "class attribute to log it",
        file=sys.stderr,
    )


def command_into(cmd: Command, out: F64, n: int, extra: tuple[str, ...] = ()) -> None:
    """Write a numpy Command for n vehicles into the loop's ``out`` rows (shape-checked).

    ``extra``: the controller's declared extra signals; ``cmd.extra`` must hold exactly these
    names, each a (n,) array, written to ``out[:, OUT_EXTRA + j]`` (the loop checks them
    finite, as the torque).
    """
    out[:] = 0.0
    _extra_into(cmd.extra, out, n, extra)
    if cmd.rate_body is not None:
        rate = np.asarray(cmd.rate_body, dtype=float)
        if rate.shape != (n, 3):
            raise ValueError(f"returned rate_body of shape {rate.shape}, expected ({n}, 3)")
        out[:, KA.OUT_RATE : KA.OUT_RATE + 3] = rate
        out[:, KA.OUT_KIND] = KA.KIND_RATE
    else:
        tau = np.asarray(cmd.torque_body, dtype=float)
        if tau.shape != (n, 3):
            raise ValueError(f"returned torque_body of shape {tau.shape}, expected ({n}, 3)")
        out[:, KA.OUT_TORQUE : KA.OUT_TORQUE + 3] = tau
    if cmd.dhat_body is not None:
        dh = np.asarray(cmd.dhat_body, dtype=float)
        if dh.shape != (n, 3):
            raise ValueError(f"returned dhat_body of shape {dh.shape}, expected ({n}, 3)")
        out[:, KA.OUT_DHAT : KA.OUT_DHAT + 3] = dh
    if cmd.thrust is not None:
        th = np.asarray(cmd.thrust, dtype=float).reshape(-1)
        if th.shape not in ((n,), (1,)):
            raise ValueError(f"returned thrust of shape {th.shape}, expected ({n},)")
        out[:, KA.OUT_THRUST] = th
        out[:, KA.OUT_HAS_THRUST] = 1.0


def _extra_into(got: Any, out: F64, n: int, names: tuple[str, ...]) -> None:
    """``Command.extra`` into ``out[:, OUT_EXTRA:]``, checked against the declared names."""
    if not names:
        if got:
            raise ValueError(
                f"returned Command.extra {sorted(got)!r:.80} but the class declares no "
                "extra_signals"
            )
        return
    if got is None:
        raise ValueError(f"returned no Command.extra; the class declares extra_signals {names!r}")
    for key in got:
        if key not in names:
            raise ValueError(
                f"returned extra signal {key!r:.40}, not one of extra_signals {names!r}"
            )
    for j, name in enumerate(names):
        if name not in got:
            raise ValueError(f"did not return its extra signal {name!r} in Command.extra")
        v = extra_values(name, got[name], n)  # exactly, or refused naming the signal
        out[:, KA.OUT_EXTRA + j] = v


def _settled(last: int, rows: int, dt: float, t_event: float) -> float | None:
    """Settling time [s] from the last row outside the band at or after the event (-1: none)."""
    if rows == 0 or (rows - 1) * dt < t_event - 1e-12:
        return None  # no row at or after the event
    if last < 0:
        return 0.0
    if last + 1 < rows:
        return (last + 1) * dt - t_event
    return None


def metrics_from_acc(
    acc: F64,
    dt: float,
    band: float,
    observer: bool,
    rotors: bool,
    *,
    step: bool = False,
    position: bool = False,
    settling: Any = None,
    position_step: bool = False,
    ground: bool = False,
) -> Metrics:
    """The run's :class:`~quad_ctrl.metrics.Metrics` from its streamed accumulators ``acc``.

    Args:
        acc: (AC_LEN,) accumulators of one vehicle.
        dt: control period [s].
        band: settling band used [rad].
        observer: the law estimates the disturbance (observer_rms is reported).
        rotors: the mixer's actuation (rotors or wrench: saturation figures are reported).
        step: the reference has a step (overshoot and rise time are reported).
        position: a position reference (position tracking figures are reported).
        settling: the run's :class:`quad_ctrl.settling.SettlingRule` (None: from t = 0).
        position_step: the step is a position step (position_* step figures are reported).
        ground: a floor (``touchdown_speed`` is reported when a touchdown was seen).
    """
    rows = int(acc[L.AC_ROWS])
    sat_t = float(acc[L.AC_SAT_ROWS] * dt) if rotors else None
    sat_c = [int(c) for c in acc[L.AC_SAT_COUNT : L.AC_SAT_COUNT + 4]] if rotors else None
    if rows == 0:
        nan = float("nan")
        return Metrics(nan, nan, nan, nan, None, band, nan, nan, None, None, nan, sat_t, sat_c)
    t_event = 0.0 if settling is None else float(settling.event_time)
    overshoot = (
        max(0.0, float(acc[L.AC_PROG_MAX]) - 1.0)
        if step and math.isfinite(acc[L.AC_PROG_MAX])
        else None
    )
    rise = float(acc[L.AC_T90] - acc[L.AC_T10]) if step and math.isfinite(acc[L.AC_T90]) else None
    pos_step = position_step and position and settling is not None
    t_step = float(settling.event_time) if pos_step else 0.0
    return Metrics(
        iae=float(acc[L.AC_IAE]),
        ise=float(acc[L.AC_ISE]),
        itae=float(acc[L.AC_ITAE]),
        peak_error=float(acc[L.AC_PEAK]),
        settling_time=_settled(int(acc[L.AC_LAST_OUT]), rows, dt, t_event),
        settling_band=band,
        peak_torque=float(math.sqrt(acc[L.AC_PEAK_U2])),
        control_energy=float(acc[L.AC_ENERGY]),
        observer_rms=float(math.sqrt(acc[L.AC_OBS2] / rows)) if observer else None,
        l2_ratio=float(math.sqrt(acc[L.AC_Z2] / acc[L.AC_D2])) if acc[L.AC_D2] > 0 else None,
        final_error=float(acc[L.AC_FINAL]),
        time_saturated=sat_t,
        saturation_counts=sat_c,
        overshoot=overshoot,
        rise_time=rise,
        tracking_rms_att=float(math.sqrt(acc[L.AC_ISE_NOM] / (rows * dt))),
        tracking_rms_pos=float(math.sqrt(acc[L.AC_POS2] / rows)) if position else None,
        position_peak_error=float(acc[L.AC_POS_PEAK]) if position else None,
        settling_band_kind=None if settling is None else settling.band_kind,
        settling_band_fraction=None if settling is None else settling.band_fraction,
        settling_event_time=t_event,
        settling_event=None if settling is None else settling.event,
        tracking_rms_att_cmd=float(math.sqrt(acc[L.AC_ISE] / (rows * dt))),
        position_settling_time=_settled(int(acc[L.AC_POS_LAST_OUT]), rows, dt, t_step)
        if pos_step
        else None,
        position_settling_band=float(settling.position_band) if pos_step else None,
        position_overshoot=overshoot if pos_step else None,
        position_rise_time=rise if pos_step else None,
        touchdown_speed=float(acc[L.AC_TOUCHDOWN])
        if ground and math.isfinite(acc[L.AC_TOUCHDOWN])
        else None,
    )


def describe(status: int, detail: int, t: float, label: str, extra: tuple[str, ...] = ()) -> str:
    """Human-readable detail of a termination code (``extra``: the law's extra signals)."""
    if status == L.COMPLETED:
        return "completed"
    if status in (L.DIVERGED, L.MUJOCO_WARNING):
        if detail >= 0:
            w = _WARNING_NAMES[detail] if detail < len(_WARNING_NAMES) else str(detail)
            return f"MuJoCo warning {w} at t = {t:.6g} s (MuJoCo resets a diverged state)"
        return f"simulation time did not advance by one step at t = {t:.6g} s (silent reset)"
    if status == L.NONFINITE_STATE:
        return f"non-finite state (index {detail}) at t = {t:.6g} s"
    if status == L.OUT_OF_ENVELOPE:
        return f"body rate above limits.omega_max at t = {t:.6g} s"
    if status == L.CONTROLLER_NONFINITE:
        if detail >= L.ND_DHAT:
            axis = "xyz"[detail - L.ND_DHAT]
            return (
                f"controller {label!r} returned a non-finite disturbance estimate dhat_body "
                f"(axis {axis}) at t = {t:.6g} s"
            )
        if detail >= L.ND_EXTRA:
            j = detail - L.ND_EXTRA
            name = extra[j] if j < len(extra) else str(j)
            return (
                f"controller {label!r} returned a non-finite extra signal {name!r} at t = {t:.6g} s"
            )
        what = "thrust" if detail == 3 else f"torque (axis {'xyz'[detail]})"
        return f"controller {label!r} returned a non-finite {what} at t = {t:.6g} s"
    if status == L.MUJOCO_ERROR:
        return f"MuJoCo raised an error at t = {t:.6g} s (the run ended there)"
    if status == L.DISTURBANCE_NONFINITE:
        return f"disturbance is non-finite (axis {'xyz'[detail]}) at t = {t:.6g} s"
    return f"status {status} at t = {t:.6g} s"


def group_outcome(g: Group, k: int, wall: float, error: str) -> Outcome:
    """The outcome of vehicle k of a loop group ``g`` (:class:`quad_ctrl.sim.group.Group`).

    Args:
        g: the group after its last window.
        k: the vehicle.
        wall: the group's wall time [s].
        error: a controller's error text (``controller_error``).
    """
    mem = g.members[k]
    code, step, detail = (int(v) for v in g.status[k])
    if code == L.OK:  # ran out of steps without the final check (cannot happen)
        code = L.COMPLETED
    t_stop = step * g.h
    name = TERMINATIONS.get(code, "unknown")
    message = describe(code, detail, t_stop, mem.label, g.extra)
    if code == L.CONTROLLER_ERROR:
        message = f"controller {mem.label!r} raised at t = {t_stop:.6g} s: {error}"
    elif code == L.MUJOCO_ERROR:
        message = f"MuJoCo raised at t = {t_stop:.6g} s: {g.engine_errors.get(k, '')}"
    acc = g.acc[k]
    rows = int(acc[L.AC_ROWS])
    return Outcome(
        label=mem.label,
        controller=mem.scenario.controller(mem.label).name
        if mem.controller is not None
        else mem.label,
        termination=name,
        termination_time=None if code == L.COMPLETED else t_stop,
        message=message,
        metrics=metrics_from_acc(
            acc,
            g.period,
            float(g.vf[k, L.VF_BAND]),
            g.has_observer,
            g.rotors,
            step=int(g.vi[k, L.VI_STEP]) != 0,
            position=int(g.vi[k, L.VI_POSREF]) != 0,
            settling=g.settling[k],
            position_step=int(g.vi[k, L.VI_STEP]) == 2,
            ground=int(g.vi[k, L.VI_GROUND]) != 0,
        ),
        peak_error_after=float(acc[L.AC_PEAK_AFTER]),
        altitude_peak_error=float(acc[L.AC_ALT_PEAK]),
        altitude_min=float(acc[L.AC_ALT_MIN]) if math.isfinite(acc[L.AC_ALT_MIN]) else None,
        quat_final_wxyz=acc[L.AC_QUAT_FINAL : L.AC_QUAT_FINAL + 4].copy()
        if rows
        else np.full(4, np.nan),
        log=g.log[k, :rows].copy() if g.log.shape[1] else None,
        plant_inertia=g.inertias[k].copy(),
        controller_inertia=None if mem.inertia is None else mem.inertia.copy(),
        has_observer=g.has_observer,
        rotors=g.rotors and not g.wrench,  # per-rotor outputs (f1..f4): rotors only
        battery=int(g.vi[k, L.VI_BATTERY]) != 0,
        wall_time_s=wall,
        extra_signals=mem.extra,
        extra_units=mem.extra_units,
    )
