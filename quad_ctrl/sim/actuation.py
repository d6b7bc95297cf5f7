"""The loop's actuation: the law's command to actuators, and the rotors' physics step.

Part of the one closed loop (:mod:`quad_ctrl.sim.kernel` calls these); layouts in
:mod:`quad_ctrl.sim.layout`; ``fl`` the group's flags (:mod:`quad_ctrl.sim.flags`).
"""

from __future__ import annotations

import math

import numpy as np

from quad_ctrl.controllers import _kernels as K
from quad_ctrl.controllers import kernel_api as KA
from quad_ctrl.controllers.jit import kernel, stack_empty
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.battery import battery_step
from quad_ctrl.sim.flags import ground_on, mod_n, rotors_on
from quad_ctrl.sim.ground import ground_effect_factor

__all__ = ["command", "rotors"]


@kernel
def _fail(status: np.ndarray, k: int, code: int, i: int, detail: int) -> int:
    status[k, L.ST_CODE] = code
    status[k, L.ST_STEP] = i
    status[k, L.ST_DETAIL] = detail
    return code


@kernel
def command(
    fl: int,
    k: int,
    i: int,
    ctrl: np.ndarray,
    adr: np.ndarray,
    vi: np.ndarray,
    vf: np.ndarray,
    vs: np.ndarray,
    meas: np.ndarray,
    out: np.ndarray,
    alloc: np.ndarray,
    alloc_inv: np.ndarray,
    acc: np.ndarray,
    status: np.ndarray,
    observer: bool,
) -> int:
    """The law's command to actuators (control steps): checks, rate loop, collective, mixer."""
    o = out[k]
    tau = stack_empty(3)
    g = meas[k, L.MS_GYRO : L.MS_GYRO + 3]
    if o[KA.OUT_KIND] == KA.KIND_RATE:
        # inner rate loop: tau = J k (rate_cmd - gyro) + gyro x J gyro
        jr = vf[k, L.VF_J_RATE : L.VF_J_RATE + 3]
        kr = vf[k, L.VF_K_RATE : L.VF_K_RATE + 3]
        h0, h1, h2 = jr[0] * g[0], jr[1] * g[1], jr[2] * g[2]
        cr = (g[1] * h2 - g[2] * h1, g[2] * h0 - g[0] * h2, g[0] * h1 - g[1] * h0)
        for j in range(3):
            tau[j] = jr[j] * kr[j] * (o[KA.OUT_RATE + j] - g[j]) + cr[j]
    else:
        for j in range(3):
            tau[j] = o[KA.OUT_TORQUE + j]
    for j in range(3):
        if not math.isfinite(tau[j]):
            return _fail(status, k, L.CONTROLLER_NONFINITE, i, j)
    has_thrust = o[KA.OUT_HAS_THRUST] != 0.0
    if has_thrust and not math.isfinite(o[KA.OUT_THRUST]):
        return _fail(status, k, L.CONTROLLER_NONFINITE, i, 3)
    dhat = stack_empty(3)
    for j in range(3):  # zero unless the law estimates; a made-up 0 for a NaN would be scored
        dhat[j] = o[KA.OUT_DHAT + j]
        if not math.isfinite(dhat[j]):
            return _fail(status, k, L.CONTROLLER_NONFINITE, i, L.ND_DHAT + j)
    thrust = o[KA.OUT_THRUST] if has_thrust else vs[k, L.VS_OUTER_THRUST]
    tau_ctrl = stack_empty(3)
    sat = False
    if not rotors_on(fl, k, vi):
        lim = vf[k, L.VF_TORQUE_LIM]
        for j in range(3):
            u = min(max(tau[j], -lim), lim)
            ctrl[k, adr[L.AD_TORQUE + j]] = u
            tau_ctrl[j] = u
    else:
        f = stack_empty(4)
        lo = vf[k, L.VF_ROTOR_LO : L.VF_ROTOR_LO + 4]
        hi = vf[k, L.VF_ROTOR_HI : L.VF_ROTOR_HI + 4]
        if vi[k, L.VI_MIXER] == 1:
            sat = K.mix_prioritized(thrust, tau, alloc_inv[k], lo, hi, f)
        else:
            sat = K.mix(thrust, tau, alloc_inv[k], lo, hi, f)
        for j in range(4):
            vs[k, L.VS_F_CMD + j] = f[j]
            if f[j] <= lo[j] + 1e-12 or f[j] >= hi[j] - 1e-12:
                acc[k, L.AC_SAT_COUNT + j] += 1.0
        if sat:
            acc[k, L.AC_SAT_ROWS] += 1.0
        # the controller is given the post-saturation command (what flight software knows);
        # motor lag, delay and faults act as part of the lumped disturbance
        for j in range(3):
            s = 0.0
            for m in range(4):
                s += alloc[k, j + 1, m] * f[m]
            tau_ctrl[j] = s
    for j in range(3):
        vs[k, L.VS_TAU_PREV + j] = tau_ctrl[j]
    vs[k, L.VS_THRUST] = thrust
    vs[k, L.VS_SAT] = 1.0 if sat else 0.0
    # keep tau (requested) and dhat for the log row written after the rotor update
    for j in range(3):
        o[KA.OUT_TORQUE + j] = tau[j]
        o[KA.OUT_DHAT + j] = dhat[j] if observer else 0.0
    return L.OK


@kernel
def rotors(
    fl: int,
    k: int,
    i: int,
    ctrl: np.ndarray,
    adr: np.ndarray,
    vi: np.ndarray,
    vf: np.ndarray,
    vs: np.ndarray,
    rring: np.ndarray,
    faults: np.ndarray,
    qpos: np.ndarray,
    r: np.ndarray,
) -> None:
    """One physics step of the rotors: transport delay, then the exact first-order lag.

    The force held over step i is f_i = e f_(i-1) + (1 - e) u_(i-d), e = exp(-h / tau), u the
    mixer's command and d the delay in steps (the lag's exact solution under a held input,
    responding within the step, as MuJoCo's ``actearly`` filter); a fault scales it from its
    step on; with a floor, the ground effect of the rotor's height (``r`` the body's attitude,
    :mod:`quad_ctrl.sim.ground`) multiplies it; with a battery the thrust (before the ground
    effect) is capped at its ceiling and the pack discharged (:mod:`quad_ctrl.sim.battery`).
    ctrl = f eff ge / gain.
    """
    nr = rring.shape[1]
    for j in range(4):
        rring[k, mod_n(i, nr), j] = vs[k, L.VS_F_CMD + j]
    src = mod_n(i - vi[k, L.VI_RDELAY], nr)
    while vs[k, L.VS_FAULT_NEXT] < vi[k, L.VI_NFAULT]:
        fi = int(vs[k, L.VS_FAULT_NEXT])
        if faults[k, fi, 0] > i:
            break
        vs[k, L.VS_EFF + int(faults[k, fi, 1])] *= faults[k, fi, 2]
        vs[k, L.VS_FAULT_NEXT] += 1.0
    e = vf[k, L.VF_LAG_E]
    ground = ground_on(fl, k, vi)
    batt = vi[k, L.VI_BATTERY] != 0
    scale = 1.0
    if batt:  # the ceiling of the voltage after the previous step (quad_ctrl.sim.battery)
        x = vs[k, L.VS_BATT_V] / vf[k, L.VF_BATT_VFULL]
        scale = x * x
    drawn = stack_empty(4)
    for j in range(4):
        u = rring[k, src, j]
        f = e * vs[k, L.VS_F_ACT + j] + (1.0 - e) * u
        vs[k, L.VS_F_ACT + j] = f
        ge = 1.0
        if ground:  # the rotor's height above the floor: origin + R r_rotor
            z = qpos[k, 2]
            for m in range(3):
                z += r[2, m] * vf[k, L.VF_ROTOR_POS + 3 * j + m]
            ge = ground_effect_factor(z, vf[k, L.VF_ROTOR_RADIUS])
        if batt:  # the motor's thrust out of ground effect, capped; the floor adds to it free
            fe = f * vs[k, L.VS_EFF + j]
            drawn[j] = min(fe, vf[k, L.VF_ROTOR_HI + j] * scale)
            fa = drawn[j] * ge
            vs[k, L.VS_GE + j] = fa / fe if fe > 0.0 else ge
            ctrl[k, adr[L.AD_ROTOR + j]] = fa / vf[k, L.VF_ROTOR_GAIN + j]
        else:
            vs[k, L.VS_GE + j] = ge
            ctrl[k, adr[L.AD_ROTOR + j]] = f * vs[k, L.VS_EFF + j] * ge / vf[k, L.VF_ROTOR_GAIN + j]
    if batt:
        battery_step(k, vf, vs, drawn, vf[k, L.VF_H])
