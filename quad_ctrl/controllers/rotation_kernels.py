"""The rotation and quaternion kernels of the loop and the built-in laws, public for plugins.

Quaternions are (w, x, y, z), Hamilton convention, body-to-world. Each is a
:func:`quad_ctrl.controllers.jit.kernel` (numba, no runtime, no allocation): a plugin's compiled
law calls them from its own kernel instead of rewriting the algebra, e.g.::

    from quad_ctrl.controllers.jit import kernel, stack_empty
    from quad_ctrl.controllers.rotation_kernels import error_quat

    @kernel
    def my_law(obs, params, state, out):
        qe = stack_empty(4)
        error_quat(obs[OBS_QUAT : OBS_QUAT + 4], obs[OBS_QUAT_REF : OBS_QUAT_REF + 4], qe)
        ...

The example plugin (``examples/quad_ctrl_example_plugin``) does so. The numpy-side rotation
functions are :mod:`quad_ctrl.rotations` (tested against these and against scipy).
"""

from __future__ import annotations

import math

import numpy as np

from quad_ctrl.controllers.jit import kernel

__all__ = ["error_quat", "quat_mul_into", "quat_to_mat", "rotvec_to_quat"]


@kernel
def quat_to_mat(q: np.ndarray, r: np.ndarray) -> None:
    """R_world_body (3x3, written into ``r``) of quaternion q = (w, x, y, z), normalised."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    r[0, 0] = 1 - 2 * (y * y + z * z)
    r[0, 1] = 2 * (x * y - w * z)
    r[0, 2] = 2 * (x * z + w * y)
    r[1, 0] = 2 * (x * y + w * z)
    r[1, 1] = 1 - 2 * (x * x + z * z)
    r[1, 2] = 2 * (y * z - w * x)
    r[2, 0] = 2 * (x * z - w * y)
    r[2, 1] = 2 * (y * z + w * x)
    r[2, 2] = 1 - 2 * (x * x + y * y)


@kernel
def error_quat(q: np.ndarray, qref: np.ndarray, out: np.ndarray) -> None:
    """Out = conj(qref) * q: the body attitude relative to the reference (w, x, y, z)."""
    w1, x1, y1, z1 = qref[0], -qref[1], -qref[2], -qref[3]
    w2, x2, y2, z2 = q[0], q[1], q[2], q[3]
    out[0] = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    out[1] = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
    out[2] = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
    out[3] = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2


@kernel
def quat_mul_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """Set out = a * b (Hamilton, w first); ``out`` must not alias ``a`` or ``b``."""
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]


@kernel
def rotvec_to_quat(v0: float, v1: float, v2: float, out: np.ndarray) -> None:
    """Unit quaternion of the rotation vector (v0, v1, v2) [rad]."""
    ang = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if ang < 1e-12:
        out[0], out[1], out[2], out[3] = 1.0, 0.5 * v0, 0.5 * v1, 0.5 * v2
    else:
        sa = math.sin(0.5 * ang) / ang
        out[0], out[1], out[2], out[3] = math.cos(0.5 * ang), v0 * sa, v1 * sa, v2 * sa
    n = math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
    for j in range(4):
        out[j] /= n
