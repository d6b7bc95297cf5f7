"""What the HJI region certifies: the largest protected sublevel set and its L2 budget.

The HJI inequality H(x) <= 0 (:mod:`~quad_ctrl.studies.analysis.hji`) holds pointwise in the
attitude region A = {R = exp(alpha n): alpha < alpha*(n)} for every body rate, alpha*(n) the
first failing angle along the rotation axis n. Along a trajectory of the certified model,
with u = -g^T V_x^T = b Y - a omega and z = [h; u], completing the square in d gives

    Vdot = V_x f + V_x g (u + d) <= H - (|h|^2 + |u|^2) / 2 + gamma^2 |d|^2 / 2,

so wherever H <= 0 the dissipation inequality V(x(t)) + (1/2) int |z|^2 <= V(x0) +
(gamma^2 / 2) int |d|^2 holds. It protects only a set the trajectory cannot leave: the
sublevel set {V < l} (the part containing hover) inside A x R^3. For a fixed attitude V is
quadratic in omega with minimum

    V_min(R) = Y^T (c I - (b^2 / a) J) Y / 2     at omega = (b / a) Y,

so {V < l} stays inside A exactly when l <= V_min on the boundary of A. Along an axis V_min
grows with alpha up to 90 deg (|Y| = 2 sin alpha), so the certified level is

    l = min over n of V_min(exp(min(alpha*(n), 90 deg) n)),

capped at 2 lambda_min(c I - (b^2 / a) J) (the 90 deg shell, which separates hover from the
180 deg equilibria where V = 0 again). A trajectory from x0 with V(x0) + (gamma^2 / 2)
||d||_2^2 <= l never leaves {V <= l}, so the gain bound gamma holds for it; from rest at hover
(V = 0) that is every d with ||d||_2 <= sqrt(2 l) / gamma (the L2 budget).

Units: V has the unit of (gamma^2 / 2) int |d|^2 dt, [N^2 m^2 s] with d in N m and t in s
(the components of z = [Y; omega; u] counted as plain numbers); the budget is in N m s^0.5.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from quad_ctrl.rotations import quat_to_matrix, vee_y

__all__ = ["certified_level", "l2_budget", "storage_min_over_omega", "storage_value"]

F64 = NDArray[np.float64]


def storage_value(params: Any, j: ArrayLike, quat: ArrayLike, omega: ArrayLike) -> F64:
    """V of eq. (9) at states (quat_wxyz (N, 4), omega_body (N, 3) [rad/s]) [N^2 m^2 s].

    V = (c |Y|^2 - 2 b Y . J omega + a omega . J omega) / 2, J diagonal [kg m^2].
    """
    a, b, c = params.a, params.b, params.c_effective
    y = vee_y(quat_to_matrix(np.asarray(quat, dtype=np.float64)))
    w = np.atleast_2d(np.asarray(omega, dtype=np.float64))
    jw = w * np.asarray(j, dtype=np.float64)
    return 0.5 * (c * np.sum(y * y, -1) - 2 * b * np.sum(y * jw, -1) + a * np.sum(w * jw, -1))


def _metric(params: Any, j: ArrayLike) -> F64:
    """M = c I - (b^2 / a) J (3, 3): V_min(R) = Y^T M Y / 2."""
    return params.c_effective * np.eye(3) - (params.b**2 / params.a) * np.diag(
        np.asarray(j, dtype=np.float64)
    )


def storage_min_over_omega(params: Any, j: ArrayLike, rot: ArrayLike) -> F64:
    """Minimum over omega of V at attitudes ``rot`` (N, 3, 3): Y^T (c I - b^2 J / a) Y / 2."""
    y = vee_y(np.asarray(rot, dtype=np.float64))
    return 0.5 * np.einsum("ni,ij,nj->n", y, _metric(params, j), y)


def _level_along(params: Any, j: ArrayLike, axes: F64, angle_deg: F64) -> F64:
    """V_min at min(alpha*(n), 90 deg) along each unit axis n."""
    ang = np.radians(np.minimum(np.asarray(angle_deg, dtype=np.float64), 90.0))
    rot = Rotation.from_rotvec(axes * ang[:, None]).as_matrix()
    return storage_min_over_omega(params, j, rot)


def _axis(x: F64) -> F64:
    th, ph = x
    return np.array([[math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)]])


def certified_level(
    params: Any,
    j: ArrayLike,
    axes: ArrayLike,
    angle_deg: ArrayLike,
    boundary_deg: Callable[[F64], F64],
) -> dict[str, Any]:
    """The largest sublevel set {V < l} of the storage function inside the HJI region.

    Args:
        params: the ``hinf`` gains (``a``, ``b``, ``gamma``, ``c_effective``).
        j: diagonal inertia used in V and in the dynamics [kg m^2].
        axes: the unit rotation axes searched (n, 3).
        angle_deg: alpha*(n) per axis [deg] (the pointwise region's limit, 180: no failure).
        boundary_deg: alpha*(n) of given axes (m, 3) -> (m,) [deg], for the local refinement
            around the worst sampled axis (Nelder-Mead on the axis' spherical angles).

    Returns:
        JSON-ready dict: ``certified_level`` (None with a reason when no set is certified),
        the level over the sampled axes alone, the worst axis, the 90 deg shell cap, the
        angle at rest on its boundary (V at rest is 2 c sin^2 alpha on every axis) and the L2
        budget from rest.
    """
    m = _metric(params, j)
    lam_min = float(np.linalg.eigvalsh(m)[0])
    ax = np.asarray(axes, dtype=np.float64)
    ang = np.asarray(angle_deg, dtype=np.float64)
    base: dict[str, Any] = {
        "storage_metric_min_eig": lam_min,
        "level_definition": (
            "largest l with {V < l} (the part containing hover) inside the region where the HJI "
            "holds for every body rate: l = min over rotation axes of min over omega of V at "
            "the region's boundary, Y^T (c I - b^2 J / a) Y / 2, capped by the 90 deg shell"
        ),
    }
    why = None
    if lam_min <= 0.0:
        why = (
            "V is not positive definite with this inertia (c I - b^2 J / a has eigenvalue "
            f"{lam_min:.4g} <= 0: the gain condition a c > b^2 J_max fails)"
        )
    elif float(np.min(ang)) < 1e-6:
        why = "the HJI fails at every attitude error along some axis: no set is certified"
    if why is not None:
        for key in ("certified_level", "certified_l2_budget", "certified_angle_at_rest_deg"):
            base[key] = None
            base[f"{key}_reason"] = why
        return base
    vals = _level_along(params, j, ax, ang)
    k = int(np.argmin(vals))
    sampled = float(vals[k])
    worst = ax[k]
    x0 = np.array([math.acos(max(-1.0, min(1.0, worst[2]))), math.atan2(worst[1], worst[0])])

    def f(x: F64) -> float:
        n = _axis(x)
        return float(_level_along(params, j, n, boundary_deg(n))[0])

    res = minimize(f, x0, method="Nelder-Mead", options={"xatol": 1e-6, "fatol": 1e-10})
    refined = min(sampled, float(res.fun))
    if float(res.fun) < sampled:
        worst = _axis(res.x)[0]
    shell = 2.0 * lam_min
    level = min(refined, shell)
    c = params.c_effective
    s2 = level / (2.0 * c)
    rest_deg = float(np.degrees(np.arcsin(math.sqrt(s2)))) if s2 <= 1 else 90.0
    base.update(
        certified_level=level,
        certified_level_sampled_axes=sampled,
        certified_level_worst_axis=[float(v) for v in worst],
        certified_level_shell_cap=shell,
        certified_level_capped_by_shell=bool(shell < refined),
        certified_angle_at_rest_deg=rest_deg,
        certified_l2_budget=l2_budget(level, 0.0, params.gamma),
    )
    return base


def l2_budget(level: float, v0: float, gamma: float) -> float:
    """Largest ||d||_2 [N m s^0.5] that keeps a trajectory from V(x0) = v0 inside {V <= level}.

    From V(x(t)) <= V(x0) + (gamma^2 / 2) int |d|^2: sqrt(2 (level - v0)) / gamma (0 when
    v0 >= level).
    """
    return math.sqrt(2.0 * max(level - v0, 0.0)) / gamma
