"""Index layout of the closed loop's per-vehicle arrays, named by what each slot holds.

Every array has a leading vehicle axis ``B`` (``B = 1`` for a single run). A name ``X_FOO``
is the offset of FOO in array X; ``(n)`` after a description is the slot's width.

* ``adr`` (int64, shared by the batch): model addresses, read by name from the MJCF.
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
"""

from __future__ import annotations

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

# --- adr: model addresses (shared) -------------------------------------------------------------
AD_QPOS_QUAT = 0  # qpos address of the body's (w, x, y, z) orientation
AD_QVEL_ROT = 1  # qvel address of the body-frame angular velocity
AD_BODY = 2  # body id (xfrc_applied row)
AD_FREE = 3  # 1: free joint (position/velocity in qpos/qvel), 0: test stand
AD_ROTOR = 4  # (4) rotor actuator ids
AD_TORQUE = 8  # (3) ideal torque actuator ids
AD_LEN = 11

# --- vi: per-vehicle integer configuration -----------------------------------------------------
VI_NSUB = 0  # physics steps per control period
VI_NSTEPS = 1  # physics steps of the run
VI_ROTORS = 2  # 1: rotor actuation (mixer), 0: ideal torque
VI_MIXER = 3  # 0: clip, 1: prioritized
VI_ALT = 4  # 1: altitude hold sets the collective
VI_EST = 5  # 1: complementary filter, 2: MEKF, 0: the attitude sensor as measured
VI_SDELAY = 6  # sensor age in physics steps (latency + delay)
VI_RDELAY = 7  # rotor command transport delay in physics steps
VI_NFAULT = 8  # number of scheduled rotor faults
VI_EXTERNAL = 9  # 1: the law is a Python compute (filled between driver calls)
VI_NOISE = 10  # 1: sensor noise on
VI_POSREF = 11  # 1: a position reference flown by the position loop ([position])
VI_DRAG = 12  # 1: the vehicle's linear drag is evaluated from the state every physics step
VI_STEP = 13  # streamed step metrics: 0 none, 1 attitude step, 2 position step
VI_TRACK = 14  # the vehicle's slot of ``track`` (runs with the same disturbances share one)
VI_REF = 15  # the vehicle's slot of ``ref`` (runs with the same reference share one)
VI_REF_STEP = 16  # rows of ``ref`` per control step: 1, or 0 when the window is one constant row
VI_IMU = 17  # 1: the IMU error model (bias random walk, accelerometer bias, scale, misalignment)
VI_I0 = 18  # loop step at which the vehicle's episode began (0 for a run; an agent's autoreset)
VI_GROUND = 19  # 1: a floor at z = 0: ground effect on each rotor, gear contact ([vehicle] ground)
VI_BATTERY = 20  # 1: the battery's thrust ceiling and charge ([battery], quad_ctrl.sim.battery)
VI_LEN = 21

# --- vf: per-vehicle float configuration -------------------------------------------------------
VF_H = 0  # physics step [s]
VF_DT = 1  # control period [s]
VF_OMEGA_MAX = 2  # health envelope |omega| [rad/s]
VF_THRUST = 3  # fixed collective thrust [N]
VF_MASS_NOMINAL = 4  # mass the altitude hold assumes [kg]
VF_MASS_PLANT = 5  # simulated mass (accelerometer model) [kg]
VF_G = 6  # |gravity| [m/s^2]
VF_Z_REF = 7  # altitude reference [m]
VF_KP_Z = 8  # altitude gains: kp [1/s^2], kd [1/s], ki [1/s^3]
VF_KD_Z = 9
VF_KI_Z = 10
VF_K_ACC = 11  # complementary filter gains [1/s]
VF_K_ATT = 12
VF_LAG_E = 13  # exp(-h / tau) of the motor lag (0: no lag)
VF_GYRO_STD = 14  # white noise std: gyro [rad/s], attitude [rad], accelerometer [m/s^2]
VF_ATT_STD = 15
VF_ACCEL_STD = 16
VF_GYRO_BIAS = 17  # (3) gyro bias [rad/s]
VF_K_RATE = 20  # (3) inner rate-loop bandwidth [1/s]
VF_J_RATE = 23  # (3) inertia the rate loop assumes [kg m^2]
VF_BAND = 26  # settling band used for settling_time [rad] (quad_ctrl.settling: step or absolute)
VF_T_AFTER = 27  # peak error is also streamed from this time on [s]
VF_TORQUE_LIM = 28  # ideal-torque limit per axis [N m] (inf: none)
VF_ROTOR_LO = 29  # (4) rotor thrust range [N]
VF_ROTOR_HI = 33  # (4)
VF_ROTOR_GAIN = 37  # (4) actuator gain: force = gain * ctrl
VF_SITE_POS = 41  # (3) imu site position in the body frame [m]
VF_SITE_QUAT = 44  # (4) imu site orientation in the body frame (w, x, y, z)
VF_STAND_POS = 48  # (3) world position of the test stand's pivot (the centre of mass) [m]
VF_OUTER_GAINS = 51  # (8) gains of the position loop or the altitude hold (quad_ctrl.position)
VF_POS_STD = 59  # white noise std of the position [m] and velocity [m/s] sensors
VF_VEL_STD = 60
VF_DRAG = 61  # (3) the vehicle's linear drag D per body axis [N s/m] (quad_ctrl.vehicle.aero)
VF_STEP_T = 64  # step time [s]
VF_STEP_Q_BEFORE = 65  # (4) pre-step attitude reference (attitude step)
VF_STEP_AXIS = 69  # (3) step axis, body frame of the pre-step reference
VF_STEP_ANGLE = 72  # step angle [rad]
VF_STEP_P0 = 73  # (3) start (position step) [m]
VF_STEP_P1 = 76  # (3) target (position step) [m]
VF_COM_BODY = 79  # (3) centre of mass in the body frame [m]
VF_SITE_R = 82  # (9) R_body_site, row-major (constant: computed once at set-up)
VF_SETTLE_T0 = 91  # settling event time [s]: settling_time counts from here (quad_ctrl.settling)
VF_POS_BAND = 92  # position settling band [m] (position step: fraction x step distance)
VF_K_FLAP = 93  # gust flapping moment per air-relative speed [N m/(m/s)] (0: no gust entry)
VF_K_BIAS = 94  # complementary filter's gyro-bias integral gain [1/s]
VF_GYRO_RW = 95  # gyro bias random-walk step per sample, K sqrt(T) [rad/s]
VF_ACCEL_RW = 96  # accelerometer bias random-walk step per sample [m/s^2]
VF_ACCEL_BIAS = 97  # (3) initial accelerometer bias [m/s^2]
VF_GYRO_M = 100  # (9) gyro sensor matrix I + diag(s) - [theta]x, row-major (quad_ctrl.vehicle.imus)
VF_ACCEL_M = 109  # (9) accelerometer sensor matrix, row-major
VF_MEKF_NV2 = 118  # MEKF: gyro white-noise density^2 [rad^2/s] (quad_ctrl.sim.mekf)
VF_MEKF_NU2 = 119  # gyro bias random walk^2 [rad^2/s^3]
VF_MEKF_RA = 120  # accelerometer direction variance [-]
VF_MEKF_RQ = 121  # attitude-sensor variance [rad^2]
VF_MEKF_P0Q = 122  # initial attitude variance [rad^2]
VF_MEKF_P0B = 123  # initial gyro-bias variance [rad^2/s^2]
VF_ROTOR_RADIUS = 124  # rotor radius R of the ground effect [m] (quad_ctrl.sim.ground)
VF_ROTOR_POS = 125  # (12) rotor i's site in the body frame, from the body origin [m], row-major
VF_GEAR_POS = 137  # (12) landing-gear sphere i's centre in the body frame [m], row-major
VF_GEAR_R = 149  # landing-gear sphere radius [m]
VF_BATT_K = 150  # 1 / sqrt(2 rho A) of the rotors' induced power [1/sqrt(kg/m)]
VF_BATT_CELLS = 151  # LiPo cells in series [-]
VF_BATT_R = 152  # pack internal resistance [ohm]
VF_BATT_Q = 153  # capacity [A s]
VF_BATT_EFF = 154  # ideal rotor power / electrical power [-]
VF_BATT_VFULL = 155  # full-charge open-circuit voltage [V]
VF_LEN = 156

# --- vs: per-vehicle loop state ---------------------------------------------------------------
VS_TAU_PREV = 0  # (3) body torque applied over the previous control period (given to the law)
VS_Z_INT = 3  # altitude integral [m s]
VS_F_CMD = 4  # (4) rotor command of the mixer, held over the control period [N]
VS_F_ACT = 8  # (4) rotor force after delay and lag, before faults [N]
VS_EFF = 12  # (4) rotor effectiveness (faults) [-]
VS_THRUST = 16  # collective thrust of the last control step [N]
VS_SAT = 17  # 1 if the mixer saturated at the last control step
VS_FAULT_NEXT = 18  # index of the next scheduled fault
VS_OUTER_INT = 19  # (3) integral state of the position loop / altitude hold
VS_OUTER_THRUST = 22  # collective of the outer loop at the last control step [N]
VS_VEL_PREV = 23  # (3) world velocity of the body origin at the previous physics step [m/s]
VS_OMEGA_PREV = 26  # (3) body rate at the previous physics step [rad/s]
VS_FLAP_WORLD = 29  # (3) state part of the flapping moment over this step, world [N m]
VS_GYRO_BIAS = 32  # (3) true gyro bias now (the IMU error model) [rad/s]
VS_ACCEL_BIAS = 35  # (3) true accelerometer bias now [m/s^2]
VS_MEKF_P = 38  # (36) MEKF error covariance (dtheta [rad], db [rad/s]), row-major
VS_GE = 74  # (4) applied force / (lagged force x effectiveness) of each rotor over this
#               physics step [-]: the ground effect and the battery's ceiling (1: neither)
VS_BATT_V = 78  # battery loaded voltage after the last physics step [V]
VS_BATT_I = 79  # battery current [A]
VS_BATT_SOC = 80  # battery state of charge [-]
VS_LEN = 81

# --- meas: what the controller saw (last control step) ----------------------------------------
MS_GYRO = 0  # (3) gyro with noise and bias [rad/s]
MS_QUAT = 3  # (4) attitude given to the controller (sensor or estimate)
MS_ACCEL = 7  # (3) accelerometer with noise [m/s^2]
MS_QMEAS = 10  # (4) attitude sensor with noise
MS_QEST = 14  # (4) estimator output (= sensor without an estimator)
MS_POS = 18  # (3) position sensor, world [m]
MS_VEL = 21  # (3) velocity sensor, world [m/s]
MS_BIAS = 24  # (3) the estimator's gyro-bias estimate [rad/s]
MS_LEN = 27

# --- sring: raw readings of one physics step's state ------------------------------------------
SR_GYRO = 0  # (3) [rad/s]
SR_QUAT = 3  # (4)
SR_ACCEL = 7  # (3) [m/s^2]
SR_POS = 10  # (3) [m]
SR_VEL = 13  # (3) [m/s]
SR_LEN = 16

# --- track: disturbance wrench per physics step -----------------------------------------------
TR_TORQUE_BODY = 0  # (3) [N m]
TR_TORQUE_WORLD = 3  # (3) [N m]
TR_FORCE_BODY = 6  # (3) [N], at the centre of mass
TR_FORCE_WORLD = 9  # (3) [N], at the centre of mass
TR_WIND = 12  # (3) wind velocity of the gusts, world [m/s]
TR_LEN = 15

# --- ref: reference per control step ----------------------------------------------------------
RF_QUAT = 0  # (4) attitude reference
RF_OMEGA = 4  # (3) body-rate feed-forward [rad/s]
RF_ALPHA = 7  # (3) angular-acceleration feed-forward [rad/s^2]
RF_POS = 10  # (3) position reference, world [m]
RF_VEL = 13  # (3) [m/s]
RF_ACC = 16  # (3) [m/s^2]
RF_JERK = 19  # (3) [m/s^3]
RF_SNAP = 22  # (3) [m/s^4]
RF_YAW = 25  # heading [rad], its rate [rad/s] and acceleration [rad/s^2]
RF_YAW_RATE = 26
RF_YAW_ACC = 27
RF_LEN = 28

# --- acc: streamed metrics --------------------------------------------------------------------
AC_IAE = 0  # sum e dt [rad s]
AC_ISE = 1  # sum e^2 dt
AC_ITAE = 2  # sum t e dt
AC_PEAK = 3  # max e [rad]
AC_LAST_OUT = 4  # last row at or after VF_SETTLE_T0 with e > VF_BAND (-1: none)
AC_PEAK_U2 = 5  # max |u|^2 [N^2 m^2]
AC_ENERGY = 6  # sum |u|^2 dt
AC_OBS2 = 7  # sum |d - dhat|^2
AC_Z2 = 8  # sum (|Y|^2 + |omega|^2 + |u|^2) dt
AC_D2 = 9  # sum |d|^2 dt
AC_FINAL = 10  # e of the last row
AC_ROWS = 11  # rows done
AC_SAT_ROWS = 12  # rows with a saturated mixer
AC_SAT_COUNT = 13  # (4) rows each rotor sat on a limit
AC_PEAK_AFTER = 17  # max e for t >= VF_T_AFTER
AC_ALT_PEAK = 18  # max |z - z_ref| of the imu site (the point the outer loop holds) [m]
AC_QUAT_FINAL = 19  # (4) true attitude of the last row
AC_ALT_MIN = 23  # lowest height of the imu site [m] (free flight; +inf on the stand)
AC_POS2 = 24  # sum |p - p_ref|^2 [m^2] (position references)
AC_POS_PEAK = 25  # max |p - p_ref| [m]
AC_PROG_PREV = 26  # step progress of the previous row after the step (nan: none yet)
AC_T_PREV = 27  # its time [s]
AC_T10 = 28  # first 10 % crossing [s] (nan: not yet)
AC_T90 = 29  # first 90 % crossing after it [s] (nan: not yet)
AC_PROG_MAX = 30  # max progress after the step (-inf: none)
AC_POS_LAST_OUT = 31  # last row at or after the position step with |p - p_ref| > VF_POS_BAND
AC_ISE_NOM = 32  # sum e_nom^2 dt, e_nom to the reference's nominal attitude [rad^2 s]
AC_AIRBORNE = 33  # 1 once the landing gear has been above the take-off clearance (ground runs)
AC_TOUCHDOWN = 34  # descent speed at the first floor contact after take-off [m/s] (nan: none)
AC_LEN = 35

# --- log: one row per control step ------------------------------------------------------------
LG_T = 0  # time [s]
LG_QUAT = 1  # (4) true attitude
LG_OMEGA = 5  # (3) true body rate [rad/s]
LG_POS = 8  # (3) true position of the centre of mass, world [m]
LG_VEL = 11  # (3) true velocity, world [m/s]
LG_TAU_CMD = 14  # (3) requested torque [N m]
LG_TAU = 17  # (3) applied torque over the following physics step [N m]
LG_D = 20  # (3) true disturbance torque, body frame [N m]
LG_DHAT = 23  # (3) observer estimate [N m]
LG_F_CMD = 26  # (4) rotor command [N]
LG_F_ACT = 30  # (4) rotor force applied over the following physics step [N] (VS_GE in)
LG_THRUST = 34  # collective requested [N]
LG_SAT = 35  # mixer saturated (0/1)
LG_QMEAS = 36  # (4) attitude sensor
LG_QEST = 40  # (4) estimate
LG_GYRO = 44  # (3) gyro reading [rad/s]
LG_QREF = 47  # (4) attitude reference given to the law
LG_POS_REF = 51  # (3) position reference, world [m]
LG_VEL_REF = 54  # (3) velocity reference, world [m/s]
LG_QNOM = 57  # (4) nominal attitude of the reference (position flight: its flat attitude)
LG_BATT_V = 61  # battery loaded voltage [V] ([battery]; 0 without)
LG_BATT_Q = 62  # battery state of charge [-]
LG_LEN = 63
LG_EXTRA = LG_LEN  # (n) the controller's extra signals (kernel_api.OUT_EXTRA ..), after the row

# --- status ------------------------------------------------------------------------------------
ST_CODE = 0
ST_STEP = 1
ST_DETAIL = 2
ST_LEN = 3
#: CONTROLLER_NONFINITE's ST_DETAIL: 0-2 a torque axis, 3 the thrust, ND_EXTRA + j extra signal j
ND_EXTRA = 4

#: physics steps per window of a batch (disturbance and reference tracks are evaluated per
#: window: memory per track slot, and the time between two polls for a signal)
WINDOW_STEPS = 2048
#: physics steps per window of a single run (a window's fill has a fixed cost of ~1 ms)
WINDOW_STEPS_SINGLE = 16384
#: vehicle-steps per window of one shard of a batch: a shard of many vehicles runs fewer steps
#: per window, so that the compiled code returns to Python (where a signal is seen) well
#: within a second even on a loaded machine (~0.65 s at 40 us per vehicle-step)
WINDOW_VEHICLE_STEPS = 16384
#: disturbance-track slot-steps a batch fills at once (slots x steps, at most 60 MiB of
#: ``track``): the fill's fixed cost per slot (~0.1 ms) is paid once per fill, not once per
#: window, when many vehicles make the windows short (a fill spans whole windows, at most
#: ``WINDOW_STEPS``; 4,096 gust runs: 128-step fills of 8-step windows)
FILL_SLOT_STEPS = 2**19
