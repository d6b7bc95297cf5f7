"""The loop broken at the plant input, per axis, and its classical margins (python-control).

Per body axis i, the loop is broken at the plant input (the body torque) on that axis with the
other two axes closed: the plant's torque input i is an external v, and
L_i(z) = -(controller output i) / v (negative-feedback convention: the loop closes with
1 + L_i). All in discrete time at the control period T.

Definitions (textbook; the values are python-control's):

* gain margin: 1 / |L_i| at the phase crossover (arg L_i = -180 deg), in dB
  (``control.stability_margins`` on the loop's response over a log grid up to Nyquist; the
  Nyquist frequency itself counts when L_i(-1), a real number, is negative); the crossover
  nearest 0 dB, as python-control picks it (negative: the loop tolerates that much gain
  *reduction*, a conditionally stable loop, e.g. through integral action or an observer), with
  every crossover in ``gain_margins_db``; null when no phase crossover exists up to Nyquist;
* phase margin: 180 deg + arg L_i at the gain crossover |L_i| = 1 [deg];
* delay margin: the smallest phase margin [rad] / gain-crossover frequency [rad/s] over the
  gain crossovers [s] (an extra pure delay the loop tolerates);
* crossover: the gain-crossover frequency [Hz] of that phase margin;
* Ms = max |S|, S = 1 / (1 + L_i); Mt = max |T|, T = L_i / (1 + L_i) (``control.linfnorm``);
* bandwidth: the lowest frequency where |T(e^{j w T})| falls 3 dB below |T(1)| [Hz]
  (``control.bandwidth`` evaluates a discrete system at z = j w, so it is not used).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from quad_ctrl.studies.margins.law import LinearLaw
from quad_ctrl.studies.margins.plant import EnginePlant

__all__ = ["AXES", "MARGIN_KEYS", "LinearLoop", "axis_margins", "closed_loop", "loop_gain"]

F64 = NDArray[np.float64]
AXES = ("x", "y", "z")
MARGIN_KEYS = (
    "gain_margin_db",
    "phase_margin_deg",
    "delay_margin_s",
    "crossover_hz",
    "sensitivity_peak",
    "complementary_sensitivity_peak",
    "bandwidth_hz",
)
#: points of the stored loop frequency response (log-spaced, up to Nyquist)
RESPONSE_POINTS = 240
#: points of the frequency grid the margins are read from (python-control's FRD margins)
GRID_POINTS = 1500


@dataclass(frozen=True)
class LinearLoop:
    """The engine plant and the linear law at one operating point (the loop's two halves)."""

    plant: EnginePlant
    law: LinearLaw

    @property
    def dt(self) -> float:
        """Control period T [s]."""
        return self.plant.dt

    def loop_gain(self, axis: int) -> Any:
        """L of body axis ``axis`` (0, 1, 2) broken at the plant input (:func:`loop_gain`)."""
        return loop_gain(self, axis)

    def closed_loop(self) -> Any:
        """The closed loop d -> z = [Y; omega; u] (:func:`closed_loop`)."""
        return closed_loop(self)

    def initial_state(self, theta0: F64) -> F64:
        """Closed-loop state of a run from rest at attitude offset ``theta0`` [rad] (3,).

        The plant's (:meth:`EnginePlant.initial_state`); the law's states at the point, but an
        estimator's, which starts at the first attitude reading (as the loop starts it).
        """
        npl = self.plant.phi.shape[0]
        x = np.zeros(npl + self.law.a.shape[0])
        x[:npl] = self.plant.initial_state(theta0)
        if self.law.state_names[:1] == ["estimate_x"]:
            x[npl : npl + 3] = self.plant.site_r.T @ theta0
        return x


def _blocks(lp: LinearLoop, open_axis: int | None) -> tuple[F64, F64, F64, F64, F64]:
    """(A, B_v, B_d, C_c, S) of the loop with axis ``open_axis`` broken (None: all closed).

    States [x_plant; x_law]; u = S (C_c x) + e_i v; C_c x is the law's output.
    """
    p, k = lp.plant, lp.law
    npl, nk = p.phi.shape[0], k.a.shape[0]
    sel = np.eye(3)
    if open_axis is not None:
        sel[open_axis, open_axis] = 0.0
    c_c = np.hstack([k.d @ p.c_meas, k.c])  # (3, n): the law's output
    a = np.zeros((npl + nk, npl + nk))
    a[:npl] = np.hstack([p.phi, np.zeros((npl, nk))]) + p.gamma_u @ sel @ c_c
    a[npl:] = np.hstack([k.b @ p.c_meas, k.a])
    b_v = np.zeros((npl + nk, 3))
    b_v[:npl] = p.gamma_u
    b_d = np.zeros((npl + nk, 3))
    b_d[:npl] = p.gamma_d
    return a, b_v, b_d, c_c, sel


def loop_gain(lp: LinearLoop, axis: int) -> Any:
    """L_i as a ``control.StateSpace`` (dt = T): v_i -> -(law output i), other axes closed."""
    import control

    a, b_v, _, c_c, _ = _blocks(lp, axis)
    return control.ss(a, b_v[:, [axis]], -c_c[[axis]], np.zeros((1, 1)), lp.dt)


def closed_loop(lp: LinearLoop) -> Any:
    """The closed loop d -> z = [Y; omega; u] (Y = -2 theta to first order), ``StateSpace``."""
    import control

    a, _, b_d, c_c, _ = _blocks(lp, None)
    npl = lp.plant.phi.shape[0]
    c_true = np.hstack([lp.plant.c_true, np.zeros((6, a.shape[0] - npl))])
    c = np.vstack([-2.0 * c_true[0:3], c_true[3:6], c_c])
    return control.ss(a, b_d, c, np.zeros((9, 3)), lp.dt)


def _stable(sys: Any) -> bool:
    import control

    return bool(np.all(np.abs(control.poles(sys)) < 1.0 - 1e-12))


def _bandwidth_hz(t_sys: Any, dt: float) -> float | None:
    """Lowest frequency [Hz] where |T| is 3 dB under |T(z = 1)|; None if not below Nyquist."""
    import control

    def mag(w: float) -> float:
        return float(abs(complex(np.squeeze(t_sys(np.exp(1j * w * dt))))))

    target = mag(0.0) * 10.0 ** (-3.0 / 20.0)
    w_ny = math.pi / dt
    grid = _grid(dt)
    m = np.abs(np.asarray(control.frequency_response(t_sys, grid).complex).reshape(-1))
    below = np.nonzero(m < target)[0]
    if below.size == 0:
        return None
    j = int(below[0])
    if j == 0:
        return float(grid[0] / (2 * math.pi))
    w = brentq(lambda x: mag(x) - target, grid[j - 1], grid[j], xtol=1e-12 * w_ny)
    return float(w / (2.0 * math.pi))


def _grid(dt: float) -> F64:
    """Angular frequencies [rad/s] of the margin search: log-spaced to just under Nyquist."""
    w_ny = math.pi / dt
    return np.geomspace(w_ny * 1e-5, w_ny * (1.0 - 1e-9), GRID_POINTS)


def _nulls(why: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in MARGIN_KEYS:
        out[key], out[f"{key}_reason"] = None, why
    return out


def axis_margins(lp: LinearLoop, axis: int) -> dict[str, Any]:
    """The margins of axis ``axis`` (0, 1, 2) broken at the plant input, JSON-ready."""
    import control

    if not _stable(closed_loop(lp)):
        return _nulls("the linearised closed loop is unstable at this point: no margins")
    lsys = loop_gain(lp, axis)
    out: dict[str, Any] = {}
    frd = control.frd(lsys, _grid(lp.dt))
    gms, pms, _, _, wgcs, _ = control.stability_margins(frd, returnall=True)
    gms, pms, wgcs = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (gms, pms, wgcs))
    finite = list(gms[np.isfinite(gms) & (gms > 0)])
    l_ny = complex(np.squeeze(lsys(-1.0)))  # L at Nyquist (z = -1): real for a real system
    if l_ny.real < 0.0 and abs(l_ny.imag) <= 1e-9 * max(abs(l_ny), 1.0):
        finite.append(1.0 / abs(l_ny))  # the negative real axis is reached at Nyquist
    finite = np.array(finite)
    if finite.size:  # python-control's choice: the crossover nearest to 0 dB
        out["gain_margin_db"] = float(20.0 * np.log10(finite[np.argmin(np.abs(np.log(finite)))]))
        out["gain_margins_db"] = [float(v) for v in 20.0 * np.log10(finite)]
    else:
        out["gain_margin_db"] = None
        out["gain_margin_db_reason"] = (
            "no phase crossover below Nyquist (arg L never reaches -180 deg): unbounded gain margin"
        )
        out["gain_margins_db"] = []
    if pms.size:  # the smallest |phase margin| and its crossover, as python-control
        j = int(np.argmin(np.abs(pms)))
        out["phase_margin_deg"] = float(pms[j])
        out["crossover_hz"] = float(wgcs[j]) / (2.0 * math.pi)
        out["delay_margin_s"] = float(min(np.radians(pms) / wgcs))
    else:
        why = "|L| never crosses 1 below Nyquist: no gain crossover"
        for key in ("phase_margin_deg", "crossover_hz", "delay_margin_s"):
            out[key], out[f"{key}_reason"] = None, why
    s_sys = control.feedback(control.ss([], [], [], [[1.0]], lp.dt), lsys)
    t_sys = control.feedback(lsys, 1)
    if _stable(s_sys):
        out["sensitivity_peak"] = float(control.linfnorm(s_sys)[0])
        out["complementary_sensitivity_peak"] = float(control.linfnorm(t_sys)[0])
        bw = _bandwidth_hz(t_sys, lp.dt)
        out["bandwidth_hz"] = bw
        if bw is None:
            out["bandwidth_hz_reason"] = "|T| does not fall 3 dB below its DC gain up to Nyquist"
    else:
        why = "the loop closed through this axis is unstable"
        for key in ("sensitivity_peak", "complementary_sensitivity_peak", "bandwidth_hz"):
            out[key], out[f"{key}_reason"] = None, why
    return {k: out[k] for k in _ordered(out)}


def _ordered(out: dict[str, Any]) -> list[str]:
    keys = []
    for k in MARGIN_KEYS:
        keys.append(k)
        if f"{k}_reason" in out:
            keys.append(f"{k}_reason")
    return keys + [k for k in out if k not in keys]


def loop_response(lp: LinearLoop) -> dict[str, Any]:
    """L_i(e^{j w T}) per axis on a log grid up to Nyquist (for the Bode and Nyquist plots)."""
    import control

    f_ny = 0.5 / lp.dt
    f = np.geomspace(f_ny * 1e-4, f_ny * 0.999, RESPONSE_POINTS)
    out: dict[str, Any] = {"frequency_hz": [float(v) for v in f]}
    for i, ax in enumerate(AXES):
        resp = control.frequency_response(loop_gain(lp, i), 2.0 * math.pi * f)
        g = np.asarray(resp.complex).reshape(-1)
        out[ax] = {"re": [float(v) for v in g.real], "im": [float(v) for v in g.imag]}
    return out
