"""Authority check: can the rotors produce, around hover, the torque a disturbance asks for?

For each body axis j the largest torque the rotors can produce alone at the scenario's
collective thrust is found by a linear programme: maximise tau_j over rotor thrusts f with
A f = [T, 0, ...] on the other axes and lo <= f <= hi (both signs; the smaller is reported).
It is compared with the peak of the scenario's summed disturbance on that axis (world-frame
torques counted at their world components, i.e. about the hover attitude).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linprog

if TYPE_CHECKING:
    from quad_ctrl.mixer import Mixer
    from quad_ctrl.scenario import Scenario

__all__ = ["authority_report", "rotor_authority", "torque_authority"]


def torque_authority(
    alloc: ArrayLike, lo: ArrayLike, hi: ArrayLike, thrust: float
) -> NDArray[np.float64]:
    """Largest |torque| per body axis (x, y, z) [N m] at collective ``thrust`` [N].

    Args:
        alloc: (4, n) allocation [T; tau_x; tau_y; tau_z] = A f.
        lo: (n,) lower rotor command limits.
        hi: (n,) upper rotor command limits.
        thrust: collective thrust held while one axis' torque is maximised [N].
    """
    a = np.asarray(alloc, dtype=float)
    bounds = list(zip(np.asarray(lo, float), np.asarray(hi, float), strict=True))
    out = np.zeros(3)
    for j in range(3):
        best = np.inf
        rows = [0] + [k for k in (1, 2, 3) if k != j + 1]
        for sign in (1.0, -1.0):
            res = linprog(
                -sign * a[j + 1],
                A_eq=a[rows],
                b_eq=np.array([thrust, 0.0, 0.0]),
                bounds=bounds,
                method="highs",
            )
            best = min(best, sign * float(a[j + 1] @ res.x) if res.status == 0 else 0.0)
        out[j] = best
    return out


def rotor_authority(mixer: Mixer, thrust: float) -> NDArray[np.float64]:
    """Largest |torque| per body axis (x, y, z) [N m] at collective ``thrust`` [N]."""
    return torque_authority(mixer.alloc, mixer.lo, mixer.hi, thrust)


def authority_report(scenario: Scenario) -> dict[str, Any] | None:
    """Per axis: disturbance peak, authority and their ratio; None for ideal-torque scenarios."""
    from quad_ctrl.mixer import Mixer
    from quad_ctrl.vehicle import QuadModel, build_model

    sf = scenario.file
    if sf.vehicle.actuation != "rotors":
        return None
    info = getattr(scenario, "vehicle_info", None)
    model = build_model(
        sf.vehicle.mount,
        vehicle=info,
        names=None if info is not None else getattr(sf.vehicle, "names", None),
        rotor_time_constant=0.0,
    )
    quad = QuadModel.from_model(model)
    mixer = Mixer.from_model(model)
    thrust = sf.vehicle.collective_thrust or quad.hover_thrust()
    auth = rotor_authority(mixer, thrust)
    t = np.arange(round(sf.duration / sf.physics.timestep)) * sf.physics.timestep
    body, world = scenario.disturbance_tracks(t, np.random.default_rng(sf.seed))
    peak = np.max(np.abs(body + world), axis=0) if t.size else np.zeros(3)
    axes = {}
    for j, name in enumerate("xyz"):
        ratio = float(peak[j] / auth[j]) if auth[j] > 0 else float("inf")
        axes[name] = {
            "disturbance": float(peak[j]),
            "authority": float(auth[j]),
            "ratio": ratio,
            "exceeded": bool(ratio > 1.0),
        }
    return {"collective_thrust": float(thrust), "axes": axes}
