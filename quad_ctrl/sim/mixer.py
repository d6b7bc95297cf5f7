"""Rotor allocation from the compiled model: (collective thrust, body torque) -> rotor thrusts.

The same allocation drives a wrench-form vehicle (``actuation = "wrench"``,
:mod:`quad_ctrl.vehicle.wrench`): its four actuators (thrust, moment_x, moment_y, moment_z)
are the columns of A, per unit ctrl, so f = A^+ [T; tau] is their ctrl and the clip to their
ctrlranges saturates each channel on its own (A is diagonal when the site is at the CoM: a
clipped moment does not change the thrust or the other moments).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from quad_ctrl.controllers._kernels import mix
from quad_ctrl.errors import MixerError
from quad_ctrl.vehicle import ROTORS
from quad_ctrl.vehicle.constants import WRENCH
from quad_ctrl.vehicle.quadmodel import _meta

__all__ = ["Mixer", "allocation_matrix"]


def allocation_matrix(
    model: mujoco.MjModel, rotor_names: tuple[str, ...] = ROTORS
) -> NDArray[np.float64]:
    """Allocation A (4 x n): [thrust_z; tau_x; tau_y; tau_z] = A f, body frame, about the CoM.

    Each rotor is a site actuator whose gear is a wrench in the site frame per unit ctrl. For
    site position p and orientation R_s (body frame), CoM c: force = R_s g[:3], torque =
    R_s g[3:] + (p - c) x force. Rows: body-z force [N], body torques [N m] per newton of ctrl.
    """
    cols = []
    for name in rotor_names:
        act = model.actuator(name)
        if act.trntype[0] != mujoco.mjtTrn.mjTRN_SITE:
            raise MixerError(f"actuator {name!r} does not act on a site")
        site = int(act.trnid[0])
        body = int(model.site_bodyid[site])
        rs = np.empty(9)
        mujoco.mju_quat2Mat(rs, model.site_quat[site])
        rs = rs.reshape(3, 3)
        g = np.asarray(act.gear, dtype=float)
        force = rs @ g[:3]
        lever = model.site_pos[site] - model.body_ipos[body]
        torque = rs @ g[3:] + np.cross(lever, force)
        cols.append(np.concatenate([[force[2]], torque]))
    return np.array(cols).T


@dataclass(frozen=True, slots=True)
class Mixer:
    """Pseudo-inverse allocation with clipping to each rotor's ctrlrange.

    Attributes:
        alloc: (4, n) allocation matrix (see :func:`allocation_matrix`).
        alloc_inv: (n, 4) Moore-Penrose pseudo-inverse of ``alloc``.
        lo, hi: (n,) rotor thrust limits [N] from the actuators' ctrlrange.
    """

    alloc: NDArray[np.float64]
    alloc_inv: NDArray[np.float64]
    lo: NDArray[np.float64]
    hi: NDArray[np.float64]

    @classmethod
    def from_model(cls, model: mujoco.MjModel, rotor_names: tuple[str, ...] | None = None) -> Mixer:
        """Build from the compiled model's rotor sites, gears and ctrlranges.

        ``rotor_names`` default: ``rotor1..4``, or a wrench-form vehicle's ``thrust``,
        ``moment_x..z`` (the form built into the model's metadata).
        """
        if rotor_names is None:
            wrench = (_meta(model) or {}).get("form") == "wrench"
            rotor_names = WRENCH if wrench else ROTORS
        alloc = allocation_matrix(model, rotor_names)
        if np.linalg.matrix_rank(alloc) < 4:
            raise MixerError(
                f"rotor allocation has rank {np.linalg.matrix_rank(alloc)} < 4: check the yaw "
                "gear signs (diagonal rotors spin the same way)"
            )
        lo, hi = [], []
        for name in rotor_names:
            act = model.actuator(name)
            if act.ctrllimited[0]:
                lo.append(float(act.ctrlrange[0]))
                hi.append(float(act.ctrlrange[1]))
            else:
                lo.append(-np.inf)
                hi.append(np.inf)
        return cls(alloc, np.linalg.pinv(alloc), np.array(lo), np.array(hi))

    def allocate(self, thrust: float, torque_body: ArrayLike) -> tuple[NDArray[np.float64], bool]:
        """Rotor thrusts [N] for collective thrust [N] and body torque (3,) [N m].

        Returns:
            (f, saturated): f within [lo, hi], and whether any rotor was clipped.

        Raises:
            MixerError: if the request is not finite (MuJoCo would zero every motor on a NaN and
                clamp an inf silently).
        """
        tau = np.asarray(torque_body, dtype=float).reshape(3)
        if not (np.isfinite(thrust) and np.all(np.isfinite(tau))):
            raise MixerError(f"non-finite mixer request: thrust={thrust}, torque={tau.tolist()}")
        f = np.empty(self.alloc.shape[1])
        sat = mix(float(thrust), tau, self.alloc_inv, self.lo, self.hi, f)
        return f, bool(sat)

    def wrench(self, f: ArrayLike) -> NDArray[np.float64]:
        """[thrust_z, tau_x, tau_y, tau_z] produced by rotor thrusts ``f`` [N]."""
        return self.alloc @ np.asarray(f, dtype=float)
