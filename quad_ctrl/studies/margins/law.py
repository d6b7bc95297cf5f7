"""The controller linearised by finite differences of its law about the operating point.

The law is evaluated in the form whose memory can be read and set: the compiled form of the
controller contract (:mod:`quad_ctrl.controllers.kernel_api`: ``update(obs, params, state,
out)``, the same law as the numpy ``compute``, which the built-ins and the example plugin test),
so the internal state (the composite's observer, the pid integral, a plugin's filters) becomes
states of the linear law. A law without a compiled form keeps its state inside ``compute``
where it cannot be read: it is not linearised (the margins say why).

Linear law at the control period, inputs the readings y = [theta_meas (3) [rad]; gyro (3)
[rad/s]] (theta_meas the rotation vector of the attitude reading from its value at the point,
body frame), output the commanded torque u (3) [N m]:

    s+ = Fs s + Fy y + Ft u_prev,   u = Gs s + Gy y + Gt u_prev,   u_prev+ = u

where u_prev is the torque the loop reports as applied over the previous period (the
post-saturation command, equal to u in the linear region). A rate command goes through the
inner rate loop's linear part, tau = J_rate k_rate (rate - gyro).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quad_ctrl import rotations
from quad_ctrl.controllers import kernel_api as KA
from quad_ctrl.controllers import rotation_kernels as R
from quad_ctrl.scenario import Scenario
from quad_ctrl.sim.setup import member

__all__ = ["LinearLaw", "linearise_law"]

F64 = NDArray[np.float64]

#: relative finite-difference step of the law's states and inputs
LAW_EPS = 1e-6
#: one-sided slopes differing by more than this (relative) mean "not differentiable here"
KINK_TOL = 1e-4
#: law evaluations to reach its state at the point (a fixed point of the update)
SETTLE_CALLS = 6


@dataclass(frozen=True)
class LinearLaw:
    """x+ = a x + b y, u = c x + d y at the control period (see the module docstring)."""

    a: F64
    b: F64
    c: F64
    d: F64
    state_names: list[str]


class _Eval:
    """The law's one-step map (state, readings, u_prev) -> (state+, torque) at the point."""

    def __init__(
        self, law: KA.CompiledLaw, obs0: F64, q_meas: F64, rate: F64, n_extra: int = 0
    ) -> None:
        self.law, self.obs0, self.q_meas, self.rate = law, obs0, q_meas, rate
        self.out_len = KA.OUT_LEN + n_extra  # the law writes its extra signals after OUT_LEN

    def __call__(self, s: F64, y: F64, u_prev: F64, accel: F64 | None = None) -> F64:
        o = self.obs0.copy()
        o[KA.OBS_GYRO : KA.OBS_GYRO + 3] = y[3:6]
        dq = np.empty(4)
        R.rotvec_to_quat(float(y[0]), float(y[1]), float(y[2]), dq)
        o[KA.OBS_QUAT : KA.OBS_QUAT + 4] = rotations.quat_mul(self.q_meas, dq)
        o[KA.OBS_TAU_PREV : KA.OBS_TAU_PREV + 3] = u_prev
        if accel is not None:
            o[KA.OBS_ACCEL : KA.OBS_ACCEL + 3] += accel
        st = np.array(s, dtype=np.float64)
        out = np.zeros(self.out_len)
        self.law.update(o, self.law.params, st, out)
        if out[KA.OUT_KIND] == KA.KIND_RATE:
            tau = self.rate * (out[KA.OUT_RATE : KA.OUT_RATE + 3] - y[3:6])
        else:
            tau = out[KA.OUT_TORQUE : KA.OUT_TORQUE + 3].copy()
        return np.concatenate([st, tau])


def _jacobian(f: _Eval, s0: F64, names: list[str]) -> tuple[F64, str | None]:
    """Central-difference Jacobian of f over z = [s; y; u_prev].

    Also returns the kink found (one-sided slopes that disagree), or None.
    """
    ns = s0.shape[0]
    z0 = np.concatenate([s0, np.zeros(9)])

    def call(z: F64) -> F64:
        return f(z[:ns], z[ns : ns + 6], z[ns + 6 :])

    f0 = call(z0)
    jac = np.zeros((f0.shape[0], z0.shape[0]))
    for j in range(z0.shape[0]):
        eps = LAW_EPS * max(1.0, abs(z0[j]))
        zp, zm = z0.copy(), z0.copy()
        zp[j] += eps
        zm[j] -= eps
        fp, fm = call(zp), call(zm)
        if not (np.all(np.isfinite(fp)) and np.all(np.isfinite(fm))):
            return jac, f"a non-finite output when {names[j]} moves by {eps:.1e}"
        fwd, bwd = (fp - f0) / eps, (f0 - fm) / eps
        scale = 1.0 + float(np.abs(fwd).max() + np.abs(bwd).max())
        if float(np.abs(fwd - bwd).max()) > KINK_TOL * scale:
            return jac, f"its one-sided slopes in {names[j]} differ (a kink at the point)"
        jac[:, j] = (fp - fm) / (2.0 * eps)
    return jac, None


def linearise_law(sc: Scenario, label: str, q_meas: F64, q_ref: F64, accel: F64) -> LinearLaw | str:
    """The law of controller ``label`` linearised at the point, or the reason it is not.

    Args:
        sc: the scenario.
        label: the controller's label.
        q_meas: (4,) the attitude reading at the point (w, x, y, z).
        q_ref: (4,) the attitude reference at the point.
        accel: (3,) the accelerometer reading at the point [m/s^2] (held, not an input).
    """
    mem = member(sc, label, force_python=False)
    if mem.error is not None:
        return f"the controller could not be built: {mem.error}"
    law = mem.law
    if law is None:
        return (
            "it has no compiled form, and its numpy compute keeps its state where it cannot be "
            "read: the law is not linearised"
        )
    sf = sc.file
    obs0 = np.zeros(KA.OBS_LEN)
    obs0[KA.OBS_QUAT : KA.OBS_QUAT + 4] = q_meas
    obs0[KA.OBS_QUAT_REF : KA.OBS_QUAT_REF + 4] = q_ref
    obs0[KA.OBS_ACCEL : KA.OBS_ACCEL + 3] = accel
    obs0[KA.OBS_DT] = sf.control.period
    rate = np.asarray(sf.rate_loop.inertia, float) * np.asarray(sf.rate_loop.k_rate, float)
    f = _Eval(law, obs0, q_meas, rate, len(mem.extra))
    ns = int(law.state_size)
    y0, u0 = np.zeros(6), np.zeros(3)
    s = np.zeros(ns)
    try:
        for _ in range(SETTLE_CALLS):
            nxt = f(s, y0, u0)
            s_new, tau = nxt[:ns], nxt[ns:]
            moved = float(np.abs(s_new - s).max()) if ns else 0.0
            s = s_new
        if not np.all(np.isfinite(nxt)):
            return "its output or state is not finite at the operating point"
        if moved > 1e-12 * (1.0 + float(np.abs(s).max(initial=0.0))):
            return f"its state does not rest at the operating point (moves {moved:.3g} a step)"
        if float(np.abs(tau).max()) > 1e-9:
            return (
                f"the point is not an equilibrium of the law: it commands {tau.tolist()} N m "
                "at zero error and rate"
            )
        base = f(s, y0, u0)
        for j in range(3):
            da = np.zeros(3)
            da[j] = 1e-3
            if float(np.abs(f(s, y0, u0, da) - base).max()) > 1e-12:
                return "it reads the accelerometer, whose path is not modelled"
        names = (
            [f"state[{i}]" for i in range(ns)]
            + [f"theta_meas_{a}" for a in "xyz"]
            + [f"gyro_{a}" for a in "xyz"]
            + [f"tau_applied_prev_{a}" for a in "xyz"]
        )
        jac, kink = _jacobian(f, s, names)
    except Exception as exc:  # a plugin's law failing off the point: not linearisable
        return f"its law raised {type(exc).__name__} near the operating point: {exc}"
    if kink is not None:
        return f"it is not differentiable at the operating point: {kink}"
    fs, fy, ft = jac[:ns, :ns], jac[:ns, ns : ns + 6], jac[:ns, ns + 6 :]
    gs, gy, gt = jac[ns:, :ns], jac[ns:, ns : ns + 6], jac[ns:, ns + 6 :]
    a = np.block([[fs, ft], [gs, gt]]) if ns else gt.copy()
    b = np.vstack([fy, gy]) if ns else gy.copy()
    c = np.hstack([gs, gt]) if ns else gt.copy()
    st_names = [f"law_state_{i}" for i in range(ns)] + [f"u_prev_{a}" for a in "xyz"]
    return _prune(LinearLaw(a, b, c, gy.copy(), st_names))


def _prune(lin: LinearLaw) -> LinearLaw:
    """Drop states nothing reads: no other state and no output depends on them.

    Such a state (a flag, a logged estimate, a copy of an input) changes neither the command
    nor the rest of the law; it is exactly removable, and kept it could add a spurious mode
    (e.g. s+ = s at z = 1) to the loop's poles.
    """
    a, b, c = lin.a, lin.b, lin.c
    keep = list(range(a.shape[0]))
    changed = True
    while changed:
        changed = False
        for j in list(keep):
            others = [i for i in keep if i != j]
            if np.all(a[others, j] == 0.0) and np.all(c[:, j] == 0.0):
                keep.remove(j)
                changed = True
    idx = np.array(keep, dtype=int)
    return LinearLaw(
        a[np.ix_(idx, idx)], b[idx], c[:, idx], lin.d, [lin.state_names[i] for i in keep]
    )


def law_info(lin: LinearLaw) -> dict[str, Any]:
    """What the linear law holds, JSON-ready."""
    return {"states": len(lin.state_names), "state_names": lin.state_names}
