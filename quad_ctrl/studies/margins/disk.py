"""The MIMO disk margin of the loop broken at all three torque inputs at once.

Balanced (skew 0) disk margin (Seiler, Packard and Gahinet, "An introduction to disk margins",
IEEE Control Systems 40(5), 2020): the largest alpha such that the loop stays stable for every
simultaneous, independent complex gain f_i in the disk {(1 + d / 2) / (1 - d / 2) : |d| < alpha}
at each input channel; alpha = 1 / mu((S - T) / 2) at the worst frequency (the structured
singular value over diagonal uncertainty; for one channel 1 / max |(1 - L) / (2 (1 + L))|). It
gives a gain margin (1 + alpha / 2) / (1 - alpha / 2) and a phase margin 2 atan(alpha / 2) that
hold *together* and in all channels at once, so they are never above the loop-at-a-time
classical margins. Computed with ``control.disk_margins`` (mu upper bound through SLICOT
``ab13md``) on the margins' frequency grid, in discrete time at the control period.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quad_ctrl.studies.margins.loop import LinearLoop, _grid, _stable, closed_loop

__all__ = ["DISK_KIND", "disk_margin_block", "mimo_loop_gain"]

DISK_KIND = (
    "certificate (of the linearised loop): balanced (skew 0) MIMO input disk margin, "
    "simultaneous independent gain and phase perturbations at the three torque inputs "
    "(control.disk_margins, an upper bound of mu through SLICOT ab13md, so alpha is a lower "
    "bound of the true disk margin), on the margins' frequency grid in discrete time at the "
    "control period; gain_margin_db and phase_margin_deg hold together"
)


def mimo_loop_gain(lp: LinearLoop) -> Any:
    """L (3 x 3, ``StateSpace``, dt = T): the three torque inputs v -> -(law output)."""
    import control

    p, k = lp.plant, lp.law
    npl, nk = p.phi.shape[0], k.a.shape[0]
    c_c = np.hstack([k.d @ p.c_meas, k.c])
    a = np.zeros((npl + nk, npl + nk))
    a[:npl, :npl] = p.phi
    a[npl:] = np.hstack([k.b @ p.c_meas, k.a])
    b = np.zeros((npl + nk, 3))
    b[:npl] = p.gamma_u
    return control.ss(a, b, -c_c, np.zeros((3, 3)), lp.dt)


def disk_margin_block(lp: LinearLoop) -> dict[str, Any]:
    """``disk_margin`` of the margins block: alpha, its gain [dB] and phase [deg] margins."""
    import control

    out: dict[str, Any] = {"kind": DISK_KIND}
    if not _stable(closed_loop(lp)):
        why = "the linearised closed loop is unstable at this point: no disk margin"
        for key in ("alpha", "gain_margin_db", "phase_margin_deg"):
            out[key], out[f"{key}_reason"] = None, why
        return out
    alpha, dgm, dpm = control.disk_margins(mimo_loop_gain(lp), _grid(lp.dt))
    out["alpha"] = float(alpha)
    out["gain_margin_db"] = float(dgm) if np.isfinite(dgm) else None
    if out["gain_margin_db"] is None:
        out["gain_margin_db_reason"] = "alpha >= 2: the disk holds for every positive gain"
    out["phase_margin_deg"] = float(dpm)
    return out
