"""The HJI inequality (8) of the ``hinf`` law, with its supremum over omega in closed form.

Model certified: the continuous-time rigid body J omegadot = -omega x (J omega) + u + d with
Rdot = R S(omega), ideal torque (no rotors, lag, saturation, sampling or latency), the law
u = b Y - a omega of eq. (10), the storage function of eq. (9)

    V = (c |Y|^2 - 2 b Y . J omega + a omega . J omega) / 2,

penalty h(x) = [Y; omega] and the c of the controller (given, or c* = (1 - 1/gamma^2) a b / 2).
The inequality is

    H = V_x f + (1/gamma^2 - 1) |V_x g|^2 / 2 + |h|^2 / 2 <= 0,   V_x g = (a omega - b Y)^T.

With Ydot = L(R) omega (Y is linear in R) every term is at most quadratic in omega, so for a
fixed attitude R

    H(omega) = omega^T Q(R) omega + p(R)^T omega + r(R),
    Q = -b sym(J L) - b sym(S(Y) J) + ((1/gamma^2 - 1) a^2 + 1) I / 2,
    p = c L^T Y - (1/gamma^2 - 1) a b Y,   r = ((1/gamma^2 - 1) b^2 + 1) |Y|^2 / 2,

and sup_omega H = r - p^T Q^-1 p / 4 when Q is negative definite, +inf otherwise. The region
where the inequality holds for every omega is then found per rotation axis: the largest
rotation angle alpha such that sup_omega H <= 0 on (0, alpha], on a 1 deg grid refined by
bisection. It cannot hold globally: every 180 deg rotation at rest is an equilibrium.

That angle (``pointwise_deg``, printed as ``hji_pointwise_deg``) certifies the inequality
pointwise only. What it protects, the largest sublevel set of V inside the region and the L2
budget of disturbances from rest for which gamma is then certified, is computed by
:mod:`~quad_ctrl.studies.analysis.hji_level` and reported beside it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from quad_ctrl.rotations import quat_to_matrix, vee_y
from quad_ctrl.studies.analysis.hji_level import certified_level

__all__ = [
    "fibonacci_axes",
    "hamiltonian_quadratic",
    "hji_region",
    "hji_sup_omega",
    "hji_value",
    "holds_up_to",
]

F64 = NDArray[np.float64]

#: sup H <= HOLD_TOL counts as holding (H is exactly 0 at hover)
HOLD_TOL = 1e-12


def _skew(v: F64) -> F64:
    """S(v) (..., 3, 3) with S(v) x = v x x."""
    s = np.zeros((*v.shape[:-1], 3, 3))
    s[..., 0, 1], s[..., 0, 2], s[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    s[..., 1, 0], s[..., 2, 0], s[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return s


def hji_value(params: Any, j: ArrayLike, quat: ArrayLike, omega: ArrayLike) -> F64:
    """H of inequality (8) at states (quat_wxyz (N, 4), omega_body (N, 3) [rad/s]).

    Evaluated term by term (no closed form): the reference the closed form is tested against.

    Args:
        params: the law's gains (``a``, ``b``, ``gamma``, ``c_effective``).
        j: diagonal inertia used in V and in the dynamics [kg m^2].
        quat: attitudes (body to world), w first.
        omega: body rates [rad/s].

    Returns:
        H per state [N m / s].
    """
    a, b, c, gamma = params.a, params.b, params.c_effective, params.gamma
    r = quat_to_matrix(np.asarray(quat, dtype=np.float64))
    y = vee_y(r)
    w = np.asarray(omega, dtype=np.float64)
    ydot = vee_y(r @ _skew(w))  # Y is linear in R and Rdot = R S(omega)
    jw = w * np.asarray(j, dtype=np.float64)
    vxg = a * w - b * y
    vxf = np.sum((c * y - b * jw) * ydot, axis=1) + np.sum(vxg * (-np.cross(w, jw)), axis=1)
    h2 = np.sum(y * y, axis=1) + np.sum(w * w, axis=1)
    return vxf + 0.5 * (1.0 / gamma**2 - 1.0) * np.sum(vxg * vxg, axis=1) + 0.5 * h2


def hamiltonian_quadratic(params: Any, j: ArrayLike, rot: ArrayLike) -> tuple[F64, F64, F64]:
    """(Q (N, 3, 3), p (N, 3), r (N,)) with H(omega) = omega^T Q omega + p^T omega + r.

    Args:
        params: the law's gains (``a``, ``b``, ``gamma``, ``c_effective``).
        j: diagonal inertia [kg m^2].
        rot: rotation matrices body to world (N, 3, 3).
    """
    a, b, c, gamma = params.a, params.b, params.c_effective, params.gamma
    r = np.asarray(rot, dtype=np.float64)
    jd = np.diag(np.asarray(j, dtype=np.float64))
    kap = 1.0 / gamma**2 - 1.0
    y = vee_y(r)
    eye = np.eye(3)
    lmat = np.stack([vee_y(r @ _skew(eye[i])) for i in range(3)], axis=-1)  # Ydot = L omega
    jl = jd @ lmat
    syj = _skew(y) @ jd
    q = (
        -0.5 * b * (jl + np.swapaxes(jl, -1, -2))
        - 0.5 * b * (syj + np.swapaxes(syj, -1, -2))
        + 0.5 * (kap * a * a + 1.0) * eye
    )
    p = c * np.einsum("nji,nj->ni", lmat, y) - kap * a * b * y
    r0 = 0.5 * (kap * b * b + 1.0) * np.sum(y * y, axis=-1)
    return q, p, r0


def hji_sup_omega(params: Any, j: ArrayLike, rot: ArrayLike) -> tuple[F64, F64]:
    """Supremum over omega of H at each attitude, and the maximising omega.

    Returns:
        (sup (N,) [N m / s], +inf where Q is not negative definite; omega_star (N, 3) [rad/s],
        the maximiser -Q^-1 p / 2, NaN where the supremum is infinite).
    """
    q, p, r0 = hamiltonian_quadratic(params, j, rot)
    eig_max = np.linalg.eigvalsh(q)[:, -1]
    neg = eig_max < 0.0
    sup = np.full(len(r0), np.inf)
    w_star = np.full((len(r0), 3), np.nan)
    if np.any(neg):
        sol = np.linalg.solve(q[neg], p[neg][..., None])[..., 0]
        w_star[neg] = -0.5 * sol
        sup[neg] = r0[neg] - 0.25 * np.sum(p[neg] * sol, axis=-1)
    return sup, w_star


def fibonacci_axes(n: int) -> F64:
    """``n`` unit vectors spread evenly over the sphere (Fibonacci lattice), (n, 3)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5.0**0.5) * k
    s = np.sqrt(1.0 - z * z)
    return np.column_stack([s * np.cos(phi), s * np.sin(phi), z])


def _rot(axes: F64, angles: F64) -> F64:
    return Rotation.from_rotvec(axes * angles[:, None]).as_matrix()


def holds_up_to(
    params: Any, j: ArrayLike, axes: ArrayLike, *, step_deg: float = 1.0, iters: int = 40
) -> dict[str, F64]:
    """Per rotation axis, the largest angle alpha with sup_omega H <= 0 on (0, alpha].

    Scans alpha on a ``step_deg`` grid from ``step_deg`` to 180 deg and bisects between the
    last grid angle that holds and the first that fails.

    Returns:
        ``angle_deg`` (n,): the limit (180 where the whole grid holds); ``unbounded`` (n,):
        1.0 where the first failure is a Q that is not negative definite (sup = +inf),
        0.0 where the supremum is finite but positive, NaN where nothing failed.
    """
    ax = np.asarray(axes, dtype=np.float64)
    ax = ax / np.linalg.norm(ax, axis=1, keepdims=True)
    n = len(ax)
    grid = np.radians(np.arange(step_deg, 180.0 + 1e-9, step_deg))
    g = len(grid)
    sup, _ = hji_sup_omega(params, j, _rot(np.repeat(ax, g, axis=0), np.tile(grid, n)))
    fail = (sup > HOLD_TOL).reshape(n, g)
    first = np.where(fail.any(axis=1), fail.argmax(axis=1), -1)
    angle = np.full(n, np.pi)
    kind = np.full(n, np.nan)
    idx = np.nonzero(first >= 0)[0]
    if idx.size:
        lo = np.where(first[idx] > 0, grid[np.maximum(first[idx] - 1, 0)], 0.0)
        hi = grid[first[idx]]
        for _ in range(iters):
            mid = 0.5 * (lo + hi)
            s, _ = hji_sup_omega(params, j, _rot(ax[idx], mid))
            ok = s <= HOLD_TOL
            lo = np.where(ok, mid, lo)
            hi = np.where(ok, hi, mid)
        angle[idx] = lo
        s_hi, _ = hji_sup_omega(params, j, _rot(ax[idx], hi))
        kind[idx] = np.isinf(s_hi).astype(float)
    return {"angle_deg": np.degrees(angle), "unbounded": kind}


def _region(params: Any, j: F64, n_axes: int) -> dict[str, Any]:
    body = np.vstack([np.eye(3), -np.eye(3)])
    b = holds_up_to(params, j, body)
    per_axis = {
        name: float(min(b["angle_deg"][i], b["angle_deg"][i + 3])) for i, name in enumerate("xyz")
    }
    sphere = fibonacci_axes(n_axes)
    s = holds_up_to(params, j, np.vstack([body, sphere]))
    k = int(np.argmin(s["angle_deg"]))
    worst = float(s["angle_deg"][k])
    axis = np.vstack([body, sphere])[k]
    unb = s["unbounded"][k]
    if np.isnan(unb):
        why = "holds up to 180 deg on every axis searched"
    elif unb and worst < 1e-6:
        why = "Q(R) is not negative definite even at hover: sup over omega is +inf"
    elif unb:
        why = "Q(R) stops being negative definite: sup over omega is +inf beyond this angle"
    else:
        why = "sup over omega of H becomes positive beyond this angle (Q still negative definite)"
    body_worst = min(per_axis, key=lambda n: per_axis[n])
    level = certified_level(
        params,
        j,
        np.vstack([body, sphere]),
        s["angle_deg"],
        lambda n: holds_up_to(params, j, n)["angle_deg"],
    )
    return {
        "inertia": [float(v) for v in j],
        "pointwise_deg": worst,
        "pointwise_deg_per_axis": per_axis,
        # the names of the first releases (aliases of pointwise_deg*, kept one release)
        "holds_up_to_deg": worst,
        "holds_up_to_rad": float(np.radians(worst)),
        "holds_up_to_deg_per_axis": per_axis,
        "worst_body_axis": body_worst,
        "worst_rotation_axis": [float(v) for v in axis],
        "failure": why,
        "axes_searched": int(len(body) + n_axes),
        **level,
    }


def hji_region(
    params: Any, j_nominal: ArrayLike, j_plant: ArrayLike, *, n_axes: int = 400
) -> dict[str, Any]:
    """The HJI region of the ``hinf`` law for the nominal and for the plant inertia.

    Args:
        params: the ``hinf`` gains (``a``, ``b``, ``gamma``, ``c_effective``).
        j_nominal: the controller's diagonal inertia [kg m^2].
        j_plant: the simulated plant's diagonal inertia [kg m^2].
        n_axes: rotation axes sampled on the sphere besides the six body half-axes.

    Returns:
        JSON-ready dict: what is certified, and per inertia the angle limit (worst axis over
        the body axes and the sphere), per body axis, the worst axis and why it fails.
    """
    jn = np.asarray(j_nominal, dtype=np.float64)
    jp = np.asarray(j_plant, dtype=np.float64)
    nominal = _region(params, jn, n_axes)
    plant = _region(params, jp, n_axes)
    keys = ("pointwise_deg", "pointwise_deg_per_axis", "certified_level", "certified_l2_budget")
    top = {f"hji_{k}": nominal[k] for k in (*keys, "certified_angle_at_rest_deg")}
    for k in ("certified_level", "certified_l2_budget", "certified_angle_at_rest_deg"):
        if f"{k}_reason" in nominal:
            top[f"hji_{k}_reason"] = nominal[f"{k}_reason"]
    return {
        "applies": True,
        "certifies": (
            "the hinf law u = b Y - a omega (eq. 10) on the continuous-time rigid body with ideal "
            "torque (no sampling, latency, rotors or saturation), storage V of eq. (9), "
            "h(x) = [Y; omega]"
        ),
        "kinds": {
            "hji_pointwise_deg": (
                "certificate of the inequality only: H <= 0 for every body rate at attitude "
                "errors below this angle (worst rotation axis); not a set trajectories stay in"
            ),
            "hji_certified_level": (
                "certificate: {V < level} lies inside that region, so a trajectory of the "
                "certified model that starts there and obeys the budget stays there"
            ),
            "hji_certified_l2_budget": (
                "certificate: from rest at hover, every disturbance with ||d||_2 up to this "
                "[N m s^0.5] keeps V <= level, so ||z||_2 <= gamma ||d||_2 holds for it"
            ),
            "hji_covers_scenario": (
                "whether the scenario's own initial state and disturbance lie inside that "
                "certificate (plant inertia): V(x0) + gamma^2 ||d||_2^2 / 2 <= level"
            ),
        },
        **top,
        "law": "hinf (eq. 10)",
        "h": "[Y; omega]",
        "a": float(params.a),
        "b": float(params.b),
        "c": float(params.c_effective),
        "c_is_default": getattr(params, "c", None) is None,
        "gamma": float(params.gamma),
        "method": (
            "sup over omega in closed form (H is quadratic in omega), per rotation axis the "
            "first failing angle on a 1 deg grid refined by bisection"
        ),
        # the names of the first releases (aliases of hji_pointwise_deg*, kept one release)
        "holds_up_to_deg": nominal["holds_up_to_deg"],
        "holds_up_to_rad": nominal["holds_up_to_rad"],
        "holds_up_to_deg_per_axis": nominal["holds_up_to_deg_per_axis"],
        "nominal": nominal,
        "plant": plant,
    }


def hji_not_applicable(controller: str) -> dict[str, Any]:
    """The HJI entry of a law it does not certify (``null`` values with reasons)."""
    if controller == "composite":
        why = (
            "the HJI check does not apply to the composite law: eq. (9) is a storage function "
            "for the hinf law only; the observer error adds states it does not cover"
        )
    else:
        why = (
            f"the HJI check does not apply to {controller!r}: it certifies the hinf law "
            "(eq. 10) with the storage function of eq. (9) only"
        )
    out: dict[str, Any] = {"applies": False, "reason": why}
    for key in ("hji_pointwise_deg", "hji_pointwise_deg_per_axis", "hji_certified_level",
                "hji_certified_l2_budget", "hji_covers_scenario"):  # fmt: skip
        out[key] = None
        out[f"{key}_reason"] = why
    return {
        **out,
        "holds_up_to_deg": None,
        "holds_up_to_deg_reason": why,
        "holds_up_to_deg_per_axis": None,
        "holds_up_to_deg_per_axis_reason": why,
    }
