"""The vehicle's canonical names, the shipped vehicles and MuJoCo enum tables."""

from __future__ import annotations

from typing import Any, Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

Mount = Literal["stand", "free"]


F64 = NDArray[np.float64]


ROTORS = ("rotor1", "rotor2", "rotor3", "rotor4")


TORQUES = ("torque_x", "torque_y", "torque_z")


#: canonical names of a wrench-form vehicle's four actuators (``actuation = "wrench"``): the
#: body thrust along body z [N per ctrl] and the moments about body x, y, z [N m per ctrl]
WRENCH = ("thrust", "moment_x", "moment_y", "moment_z")


#: custom numerics of a wrench-form file giving its rotor figures, used for the moment limits
#: when a moment actuator has no ctrlrange: the arm (CoM to a rotor, X layout) [m] and the
#: yaw torque per newton of rotor thrust [m]
WRENCH_FIGURES = ("quad_ctrl_arm", "quad_ctrl_yaw_coefficient")


SENSORS = ("gyro", "accel", "quat", "pos", "vel")


#: the vehicles shipped in models/ (models/<name>/<name>.xml and scene.xml)
SHIPPED_VEHICLES = ("quadrotor", "x2_class", "micro")


#: keys of ``[vehicle.names]``
NAME_KEYS = ("body", "rotors", "gyro", "accel", "quat", "pos", "vel")


DEFAULT_NAMES: dict[str, Any] = {
    "body": "quad",
    "rotors": ROTORS,
    "gyro": "gyro",
    "accel": "accel",
    "quat": "quat",
    "pos": "pos",
    "vel": "vel",
}


#: height of the hover keyframe and of the stand [m] (the IMU of a free vehicle, the CoM on
#: the stand)
HOVER_HEIGHT = 1.0


_META = "quad_ctrl"


_SENSOR_TYPES = {
    "gyro": mujoco.mjtSensor.mjSENS_GYRO,
    "accel": mujoco.mjtSensor.mjSENS_ACCELEROMETER,
    "quat": mujoco.mjtSensor.mjSENS_FRAMEQUAT,
    "pos": mujoco.mjtSensor.mjSENS_FRAMEPOS,
    "vel": mujoco.mjtSensor.mjSENS_FRAMELINVEL,
}


_SENSOR_KIND = {
    "gyro": "gyro",
    "accel": "accelerometer",
    "quat": "framequat",
    "pos": "framepos",
    "vel": "framelinvel",
}


_DYN_NAMES = {
    int(mujoco.mjtDyn.mjDYN_NONE): "none",
    int(mujoco.mjtDyn.mjDYN_FILTER): "filter",
    int(mujoco.mjtDyn.mjDYN_FILTEREXACT): "filterexact",
}


_INTEGRATORS = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
