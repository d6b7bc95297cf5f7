"""Index layout of the closed loop's per-vehicle arrays, named by what each slot holds.

Every array has a leading vehicle axis ``B`` (``B = 1`` for a single run). Each array's last
axis is written once, below, as a literal table of :class:`~quad_ctrl.slots.Slot` rows (name,
width, what it holds with frame and unit, and the name of the same quantity outside the loop);
the module constants ``X_FOO`` (the offset of FOO in array X) and ``X_LEN`` are made from the
tables when the module is imported (:data:`OFFSETS`), so the kernels still see plain integers,
which numba freezes as compile-time constants (``from quad_ctrl.sim.layout import VI_NSUB``).
:func:`view` gives a named slot of an array (``view(g.vs, "VS_F_CMD")``: (B, 4)), and the
column maps of the reference and disturbance tracks (:mod:`quad_ctrl.sim.tracks`) and of the
recorded log (:mod:`quad_ctrl.sim.runner`) are the tables' ``field`` names.

* ``adr`` (int64, shared by the batch, table ``AD``): model addresses, read from the MJCF.
* ``vi`` (int64, B x VI_LEN) and ``vf`` (float64, B x VF_LEN): per-vehicle configuration.
* ``vs`` (float64, B x VS_LEN): per-vehicle loop state (held command, lag, estimator, ...).
* ``meas`` (float64, B x MS_LEN): what the controller saw at the last control step.
* ``acc`` (float64, B x AC_LEN): streamed metrics (no per-step arrays are kept for them).
* ``log`` (float64, B x rows x (LG_LEN + n)): one row per control step, when the run is
  recorded; the controller's n extra signals (``Controller.extra_signals``) follow its fixed
  columns, from ``LG_EXTRA``.
* ``track`` (float64, B x steps x TR_LEN): disturbance wrench per physics step (a window).
* ``ref`` (float64, B x rows x RF_LEN): reference per control step (a window).
* ``sring`` (float64, B x NS x SR_LEN): raw sensor readings of recent physics steps.
* ``status`` (int64, B x ST_LEN): termination code, step and detail.

A new slot is appended at the end of its table (never between: the offsets of the others, and
the golden outputs, stay); the numba cache is keyed on the package's source
(:func:`quad_ctrl.controllers.jit.package_stamp`), so no stale kernel survives a change here.
"""

from __future__ import annotations

import numpy as np

from quad_ctrl.slots import Slot, offsets
from quad_ctrl.slots import view as _view

# --- termination codes (quad_ctrl.sim.loop.TERMINATIONS names them) -------------------------
OK = 0
COMPLETED = 1
DIVERGED = 2  # MuJoCo auto-reset (BADQACC/QPOS/QVEL) or time not advancing by one step
MUJOCO_WARNING = 3  # any other MuJoCo warning counter > 0
NONFINITE_STATE = 4
OUT_OF_ENVELOPE = 5
CONTROLLER_NONFINITE = 6
DISTURBANCE_NONFINITE = 7
CONTROLLER_ERROR = 8  # a Python controller raised (set from Python, not by the kernel)
MUJOCO_ERROR = 9  # MuJoCo raised an engine error (mju_error) in the vehicle's step or set-up
NEED_COMMAND = -1  # driver return: a Python controller must fill ``out`` for this step

S = Slot  # the tables' rows: S(name, width, doc[, field])

# fmt: off
# --- adr: model addresses (int64, shared by the batch) --------------------------------------
AD: tuple[Slot, ...] = (
    S("AD_QPOS_QUAT", 1, "qpos address of the body's (w, x, y, z) orientation"),
    S("AD_QVEL_ROT", 1, "qvel address of the body-frame angular velocity"),
    S("AD_BODY", 1, "body id (xfrc_applied row)"),
    S("AD_FREE", 1, "1: free joint (position/velocity in qpos/qvel), 0: test stand"),
    S("AD_ROTOR", 4, "rotor actuator ids"),
    S("AD_TORQUE", 3, "ideal torque actuator ids"),
)

# --- vi: per-vehicle integer configuration --------------------------------------------------
VI: tuple[Slot, ...] = (
    S("VI_NSUB", 1, "physics steps per control period"),
    S("VI_NSTEPS", 1, "physics steps of the run"),
    S("VI_ROTORS", 1, "1: rotor actuation (mixer), 0: ideal torque"),
    S("VI_MIXER", 1, "0: clip, 1: prioritized"),
    S("VI_ALT", 1, "1: altitude hold sets the collective"),
    S("VI_EST", 1, "1: complementary filter, 2: MEKF, 0: the attitude sensor as measured"),
    S("VI_SDELAY", 1, "sensor age in physics steps (latency + delay)"),
    S("VI_RDELAY", 1, "rotor command transport delay in physics steps"),
    S("VI_NFAULT", 1, "number of scheduled rotor faults"),
    S("VI_EXTERNAL", 1, "1: the law is a Python compute (filled between driver calls)"),
    S("VI_NOISE", 1, "1: sensor noise on"),
    S("VI_POSREF", 1, "1: a position reference flown by the position loop ([position])"),
    S("VI_DRAG", 1, "1: the vehicle's linear drag is evaluated from the state every physics step"),
    S("VI_STEP", 1, "streamed step metrics: 0 none, 1 attitude step, 2 position step"),
    S("VI_TRACK", 1, "the vehicle's slot of ``track`` (runs with the same disturbances share one)"),
    S("VI_REF", 1, "the vehicle's slot of ``ref`` (runs with the same reference share one)"),
    S("VI_REF_STEP", 1, "rows of ``ref`` per control step: 1, or 0 when the window is one constant"
                        " row"),
    S("VI_IMU", 1, "1: the IMU error model (bias random walk, accelerometer bias, scale, "
                   "misalignment)"),
    S("VI_I0", 1, "loop step at which the vehicle's episode began (0 for a run; an agent's "
                  "autoreset)"),
    S("VI_GROUND", 1, "1: a floor at z = 0: ground effect on each rotor, gear contact ([vehicle] "
                      "ground)"),
    S("VI_BATTERY", 1, "1: the battery's thrust ceiling and charge ([battery], "
                       "quad_ctrl.sim.battery)"),
)

# --- vf: per-vehicle float configuration ----------------------------------------------------
VF: tuple[Slot, ...] = (
    S("VF_H", 1, "physics step [s]"),
    S("VF_DT", 1, "control period [s]"),
    S("VF_OMEGA_MAX", 1, "health envelope |omega| [rad/s]"),
    S("VF_THRUST", 1, "fixed collective thrust [N]"),
    S("VF_MASS_NOMINAL", 1, "mass the altitude hold assumes [kg]"),
    S("VF_MASS_PLANT", 1, "simulated mass (accelerometer model) [kg]"),
    S("VF_G", 1, "|gravity| [m/s^2]"),
    S("VF_Z_REF", 1, "altitude reference [m]"),
    S("VF_KP_Z", 1, "altitude hold gain kp [1/s^2]"),
    S("VF_KD_Z", 1, "altitude hold gain kd [1/s]"),
    S("VF_KI_Z", 1, "altitude hold gain ki [1/s^3]"),
    S("VF_K_ACC", 1, "complementary filter accelerometer gain [1/s]"),
    S("VF_K_ATT", 1, "complementary filter attitude-sensor gain [1/s]"),
    S("VF_LAG_E", 1, "exp(-h / tau) of the motor lag (0: no lag)"),
    S("VF_GYRO_STD", 1, "gyro white noise std per sample [rad/s]"),
    S("VF_ATT_STD", 1, "attitude sensor white noise std [rad]"),
    S("VF_ACCEL_STD", 1, "accelerometer white noise std [m/s^2]"),
    S("VF_GYRO_BIAS", 3, "gyro bias [rad/s]"),
    S("VF_K_RATE", 3, "inner rate-loop bandwidth [1/s]"),
    S("VF_J_RATE", 3, "inertia the rate loop assumes [kg m^2]"),
    S("VF_BAND", 1, "settling band used for settling_time [rad] (quad_ctrl.settling: step or "
                    "absolute)"),
    S("VF_T_AFTER", 1, "peak error is also streamed from this time on [s]"),
    S("VF_TORQUE_LIM", 1, "ideal-torque limit per axis [N m] (inf: none)"),
    S("VF_ROTOR_LO", 4, "rotors' lowest thrust [N]"),
    S("VF_ROTOR_HI", 4, "rotors' highest thrust [N] (inf: unlimited)"),
    S("VF_ROTOR_GAIN", 4, "actuator gain: force = gain * ctrl"),
    S("VF_SITE_POS", 3, "imu site position in the body frame [m]"),
    S("VF_SITE_QUAT", 4, "imu site orientation in the body frame (w, x, y, z)"),
    S("VF_STAND_POS", 3, "world position of the test stand's pivot (the centre of mass) [m]"),
    S("VF_OUTER_GAINS", 8, "gains of the position loop or the altitude hold (quad_ctrl.position)"),
    S("VF_POS_STD", 1, "white noise std of the position sensor [m]"),
    S("VF_VEL_STD", 1, "white noise std of the velocity sensor [m/s]"),
    S("VF_DRAG", 3, "the vehicle's linear drag D per body axis [N s/m] (quad_ctrl.vehicle.aero)"),
    S("VF_STEP_T", 1, "step time [s]"),
    S("VF_STEP_Q_BEFORE", 4, "pre-step attitude reference (attitude step)"),
    S("VF_STEP_AXIS", 3, "step axis, body frame of the pre-step reference"),
    S("VF_STEP_ANGLE", 1, "step angle [rad]"),
    S("VF_STEP_P0", 3, "start (position step) [m]"),
    S("VF_STEP_P1", 3, "target (position step) [m]"),
    S("VF_COM_BODY", 3, "centre of mass in the body frame [m]"),
    S("VF_SITE_R", 9, "R_body_site, row-major (constant: computed once at set-up)"),
    S("VF_SETTLE_T0", 1, "settling event time [s]: settling_time counts from here "
                         "(quad_ctrl.settling)"),
    S("VF_POS_BAND", 1, "position settling band [m] (position step: fraction x step distance)"),
    S("VF_K_FLAP", 1, "gust flapping moment per air-relative speed [N m/(m/s)] (0: no gust entry)"),
    S("VF_K_BIAS", 1, "complementary filter's gyro-bias integral gain [1/s]"),
    S("VF_GYRO_RW", 1, "gyro bias random-walk step per sample, K sqrt(T) [rad/s]"),
    S("VF_ACCEL_RW", 1, "accelerometer bias random-walk step per sample [m/s^2]"),
    S("VF_ACCEL_BIAS", 3, "initial accelerometer bias [m/s^2]"),
    S("VF_GYRO_M", 9, "gyro sensor matrix I + diag(s) - [theta]x, row-major "
                      "(quad_ctrl.vehicle.imus)"),
    S("VF_ACCEL_M", 9, "accelerometer sensor matrix, row-major"),
    S("VF_MEKF_NV2", 1, "MEKF: gyro white-noise density^2 [rad^2/s] (quad_ctrl.sim.mekf)"),
    S("VF_MEKF_NU2", 1, "gyro bias random walk^2 [rad^2/s^3]"),
    S("VF_MEKF_RA", 1, "accelerometer direction variance [-]"),
    S("VF_MEKF_RQ", 1, "attitude-sensor variance [rad^2]"),
    S("VF_MEKF_P0Q", 1, "initial attitude variance [rad^2]"),
    S("VF_MEKF_P0B", 1, "initial gyro-bias variance [rad^2/s^2]"),
    S("VF_ROTOR_RADIUS", 1, "rotor radius R of the ground effect [m] (quad_ctrl.sim.ground)"),
    S("VF_ROTOR_POS", 12, "rotor i's site in the body frame, from the body origin [m], row-major"),
    S("VF_GEAR_POS", 12, "landing-gear sphere i's centre in the body frame [m], row-major"),
    S("VF_GEAR_R", 1, "landing-gear sphere radius [m]"),
    S("VF_BATT_K", 1, "1 / sqrt(2 rho A) of the rotors' induced power [1/sqrt(kg/m)]"),
    S("VF_BATT_CELLS", 1, "LiPo cells in series [-]"),
    S("VF_BATT_R", 1, "pack internal resistance [ohm]"),
    S("VF_BATT_Q", 1, "capacity [A s]"),
    S("VF_BATT_EFF", 1, "ideal rotor power / electrical power [-]"),
    S("VF_BATT_VFULL", 1, "full-charge open-circuit voltage [V]"),
)

# --- vs: per-vehicle loop state -------------------------------------------------------------
VS: tuple[Slot, ...] = (
    S("VS_TAU_PREV", 3, "body torque applied over the previous control period (given to the law)"),
    S("VS_Z_INT", 1, "altitude integral [m s]"),
    S("VS_F_CMD", 4, "rotor command of the mixer, held over the control period [N]"),
    S("VS_F_ACT", 4, "rotor force after delay and lag, before faults [N]"),
    S("VS_EFF", 4, "rotor effectiveness (faults) [-]"),
    S("VS_THRUST", 1, "collective thrust of the last control step [N]"),
    S("VS_SAT", 1, "1 if the mixer saturated at the last control step"),
    S("VS_FAULT_NEXT", 1, "index of the next scheduled fault"),
    S("VS_OUTER_INT", 3, "integral state of the position loop / altitude hold"),
    S("VS_OUTER_THRUST", 1, "collective of the outer loop at the last control step [N]"),
    S("VS_VEL_PREV", 3, "world velocity of the body origin at the previous physics step [m/s]"),
    S("VS_OMEGA_PREV", 3, "body rate at the previous physics step [rad/s]"),
    S("VS_FLAP_WORLD", 3, "state part of the flapping moment over this step, world [N m]"),
    S("VS_GYRO_BIAS", 3, "true gyro bias now (the IMU error model) [rad/s]"),
    S("VS_ACCEL_BIAS", 3, "true accelerometer bias now [m/s^2]"),
    S("VS_MEKF_P", 36, "MEKF error covariance (dtheta [rad], db [rad/s]), row-major"),
    S("VS_GE", 4, "applied force / (lagged force x effectiveness) of each rotor over this physics "
                  "step [-]: the ground effect and the battery's ceiling (1: neither)"),
    S("VS_BATT_V", 1, "battery loaded voltage after the last physics step [V]"),
    S("VS_BATT_I", 1, "battery current [A]"),
    S("VS_BATT_SOC", 1, "battery state of charge [-]"),
)

# --- meas: what the controller saw (last control step) --------------------------------------
MS: tuple[Slot, ...] = (
    S("MS_GYRO", 3, "gyro with noise and bias [rad/s]"),
    S("MS_QUAT", 4, "attitude given to the controller (sensor or estimate)"),
    S("MS_ACCEL", 3, "accelerometer with noise [m/s^2]"),
    S("MS_QMEAS", 4, "attitude sensor with noise"),
    S("MS_QEST", 4, "estimator output (= sensor without an estimator)"),
    S("MS_POS", 3, "position sensor, world [m]"),
    S("MS_VEL", 3, "velocity sensor, world [m/s]"),
    S("MS_BIAS", 3, "the estimator's gyro-bias estimate [rad/s]"),
)

# --- sring: raw readings of one physics step's state ----------------------------------------
SR: tuple[Slot, ...] = (
    S("SR_GYRO", 3, "gyro [rad/s]"),
    S("SR_QUAT", 4, "attitude (w, x, y, z)"),
    S("SR_ACCEL", 3, "accelerometer [m/s^2]"),
    S("SR_POS", 3, "position, world [m]"),
    S("SR_VEL", 3, "velocity, world [m/s]"),
)

# --- track: disturbance wrench per physics step (field: quad_ctrl.disturbances.WrenchTracks) ---
TR: tuple[Slot, ...] = (
    S("TR_TORQUE_BODY", 3, "disturbance torque, body frame [N m]", "torque_body"),
    S("TR_TORQUE_WORLD", 3, "disturbance torque, world frame [N m]", "torque_world"),
    S("TR_FORCE_BODY", 3, "disturbance force at the centre of mass, body frame [N]", "force_body"),
    S("TR_FORCE_WORLD", 3, "disturbance force at the centre of mass, world frame [N]",
                           "force_world"),
    S("TR_WIND", 3, "wind velocity of the gusts, world [m/s]", "wind_world"),
)

# --- ref: reference per control step (field: a key of quad_ctrl.references.reference_tracks) ---
RF: tuple[Slot, ...] = (
    S("RF_QUAT", 4, "attitude reference (w, x, y, z)", "quat_ref_wxyz"),
    S("RF_OMEGA", 3, "body-rate feed-forward [rad/s]", "omega_ref_body"),
    S("RF_ALPHA", 3, "angular-acceleration feed-forward [rad/s^2]", "alpha_ref_body"),
    S("RF_POS", 3, "position reference, world [m]", "pos_ref_world"),
    S("RF_VEL", 3, "[m/s]", "vel_ref_world"),
    S("RF_ACC", 3, "[m/s^2]", "acc_ref_world"),
    S("RF_JERK", 3, "[m/s^3]", "jerk_ref_world"),
    S("RF_SNAP", 3, "[m/s^4]", "snap_ref_world"),
    S("RF_YAW", 1, "heading [rad]", "yaw_ref"),
    S("RF_YAW_RATE", 1, "heading rate [rad/s]", "yaw_rate_ref"),
    S("RF_YAW_ACC", 1, "heading acceleration [rad/s^2]", "yaw_acc_ref"),
)

# --- acc: streamed metrics ------------------------------------------------------------------
AC: tuple[Slot, ...] = (
    S("AC_IAE", 1, "sum e dt [rad s]"),
    S("AC_ISE", 1, "sum e^2 dt"),
    S("AC_ITAE", 1, "sum t e dt"),
    S("AC_PEAK", 1, "max e [rad]"),
    S("AC_LAST_OUT", 1, "last row at or after VF_SETTLE_T0 with e > VF_BAND (-1: none)"),
    S("AC_PEAK_U2", 1, "max |u|^2 [N^2 m^2]"),
    S("AC_ENERGY", 1, "sum |u|^2 dt"),
    S("AC_OBS2", 1, "sum |d - dhat|^2"),
    S("AC_Z2", 1, "sum (|Y|^2 + |omega|^2 + |u|^2) dt"),
    S("AC_D2", 1, "sum |d|^2 dt"),
    S("AC_FINAL", 1, "e of the last row"),
    S("AC_ROWS", 1, "rows done"),
    S("AC_SAT_ROWS", 1, "rows with a saturated mixer"),
    S("AC_SAT_COUNT", 4, "rows each rotor sat on a limit"),
    S("AC_PEAK_AFTER", 1, "max e for t >= VF_T_AFTER"),
    S("AC_ALT_PEAK", 1, "max |z - z_ref| of the imu site (the point the outer loop holds) [m]"),
    S("AC_QUAT_FINAL", 4, "true attitude of the last row"),
    S("AC_ALT_MIN", 1, "lowest height of the imu site [m] (free flight; +inf on the stand)"),
    S("AC_POS2", 1, "sum |p - p_ref|^2 [m^2] (position references)"),
    S("AC_POS_PEAK", 1, "max |p - p_ref| [m]"),
    S("AC_PROG_PREV", 1, "step progress of the previous row after the step (nan: none yet)"),
    S("AC_T_PREV", 1, "its time [s]"),
    S("AC_T10", 1, "first 10 % crossing [s] (nan: not yet)"),
    S("AC_T90", 1, "first 90 % crossing after it [s] (nan: not yet)"),
    S("AC_PROG_MAX", 1, "max progress after the step (-inf: none)"),
    S("AC_POS_LAST_OUT", 1, "last row at or after the position step with |p - p_ref| >"
                            " VF_POS_BAND"),
    S("AC_ISE_NOM", 1, "sum e_nom^2 dt, e_nom to the reference's nominal attitude [rad^2 s]"),
    S("AC_AIRBORNE", 1, "1 once the landing gear has been above the take-off clearance (ground "
                        "runs)"),
    S("AC_TOUCHDOWN", 1, "descent speed at the first floor contact after take-off [m/s] (nan: "
                         "none)"),
)

# --- log: one row per control step (field: the RunResult field, quad_ctrl.sim.runner) -------
LG: tuple[Slot, ...] = (
    S("LG_T", 1, "time [s]", "t"),
    S("LG_QUAT", 4, "true attitude", "quat_wxyz"),
    S("LG_OMEGA", 3, "true body rate [rad/s]", "omega_body"),
    S("LG_POS", 3, "true position of the centre of mass, world [m]", "pos_world"),
    S("LG_VEL", 3, "true velocity, world [m/s]", "vel_world"),
    S("LG_TAU_CMD", 3, "requested torque [N m]", "torque_cmd_body"),
    S("LG_TAU", 3, "applied torque over the following physics step [N m]", "torque_body"),
    S("LG_D", 3, "true disturbance torque, body frame [N m]", "dist_body"),
    S("LG_DHAT", 3, "observer estimate [N m]", "dhat_body"),
    S("LG_F_CMD", 4, "rotor command [N]", "rotor_thrust"),
    S("LG_F_ACT", 4, "rotor force applied over the following physics step [N] (VS_GE in)",
                     "rotor_thrust_actual"),
    S("LG_THRUST", 1, "collective requested [N]", "thrust_collective"),
    S("LG_SAT", 1, "mixer saturated (0/1)", "saturated"),
    S("LG_QMEAS", 4, "attitude sensor", "quat_meas_wxyz"),
    S("LG_QEST", 4, "estimate", "quat_est_wxyz"),
    S("LG_GYRO", 3, "gyro reading [rad/s]", "gyro_meas_body"),
    S("LG_QREF", 4, "attitude reference given to the law", "quat_ref_wxyz"),
    S("LG_POS_REF", 3, "position reference, world [m]", "pos_ref_world"),
    S("LG_VEL_REF", 3, "velocity reference, world [m/s]", "vel_ref_world"),
    S("LG_QNOM", 4, "nominal attitude of the reference (position flight: its flat attitude)",
                    "quat_nom_wxyz"),
    S("LG_BATT_V", 1, "battery loaded voltage [V] ([battery]; 0 without)", "battery_voltage"),
    S("LG_BATT_Q", 1, "battery state of charge [-]", "battery_charge"),
)

# --- status: termination -------------------------------------------------------------------
ST: tuple[Slot, ...] = (
    S("ST_CODE", 1, "termination code (OK while running; the codes above)"),
    S("ST_STEP", 1, "physics step of the termination"),
    S("ST_DETAIL", 1, "detail: the axis or signal concerned (ND_EXTRA below)"),
)
# fmt: on

#: every table, by prefix: the one spec of the loop's flat buffers
TABLES: dict[str, tuple[Slot, ...]] = {
    "AD": AD, "VI": VI, "VF": VF, "VS": VS, "MS": MS, "SR": SR, "TR": TR, "RF": RF, "AC": AC,
    "LG": LG, "ST": ST,
}  # fmt: skip
#: every slot's offset and every table's ``X_LEN``, made from :data:`TABLES`; bound below as
#: this module's constants (``VS_F_CMD = 4``, ``VS_LEN = 81``, ...)
OFFSETS: dict[str, int] = {
    name: at for prefix, table in TABLES.items() for name, at in offsets(prefix, table).items()
}
globals().update(OFFSETS)
LG_EXTRA = OFFSETS["LG_LEN"]  # (n) the controller's extra signals (kernel_api.OUT_EXTRA ..)


def view(array: np.ndarray, name: str) -> np.ndarray:
    """Slot ``name`` (e.g. ``"VS_F_CMD"``) of ``array``'s last axis, a view: (..., width) or (...).

    Raises:
        KeyError: no such slot (the message lists its table's slots).
    """
    table = TABLES.get(name.split("_", 1)[0])
    if table is None:
        raise KeyError(f"no table for slot {name!r}; tables: {', '.join(TABLES)}")
    return _view(array, table, name)


#: CONTROLLER_NONFINITE's ST_DETAIL: 0-2 a torque axis, 3 the thrust, ND_EXTRA + j extra signal j
ND_EXTRA = 4
#: ... and ND_DHAT + j the disturbance estimate's axis j (beyond any extra signal's index)
ND_DHAT = 1_000_000

#: physics steps per window of a batch (disturbance and reference tracks are evaluated per
#: window: memory per track slot, and the time between two polls for a signal)
WINDOW_STEPS = 2048
#: physics steps per window of a single run (a window's fill has a fixed cost of ~1 ms)
WINDOW_STEPS_SINGLE = 16384
#: vehicle-steps per window of one shard of a batch: a shard of many vehicles runs fewer steps
#: per window, so that the compiled code returns to Python (where a signal is seen) well
#: within a second even on a loaded machine (~0.65 s at 40 us per vehicle-step)
WINDOW_VEHICLE_STEPS = 16384
#: vehicle-steps of a window of an AgentBatch's tracks (every vehicle has its own slots, and the
#: batch returns to Python every control step): 512 steps at 256 vehicles, 45 MB of tracks at
#: any number of vehicles (quad_ctrl.sim.agents)
WINDOW_VEHICLE_STEPS_AGENTS = 131072
#: disturbance-track slot-steps a batch fills at once (slots x steps, at most 120 MiB of
#: ``track``): the fill's fixed cost per slot (~0.1 ms) is paid once per fill, not once per
#: window, when many vehicles make the windows short (a fill spans whole windows, at most
#: ``WINDOW_STEPS``; 4,096 gust runs: 256-step fills of 8-step windows; 2^19 measured 14.7 % of
#: a 4,096 x 5 s gust batch in the fill, benchmarks/sweep_total.py)
FILL_SLOT_STEPS = 2**20
