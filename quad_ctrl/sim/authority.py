"""Authority check: can the rotors produce, around hover, the torque a disturbance asks for?

For each body axis the largest torque the rotors can produce alone at the scenario's
collective thrust (the linear programme of :func:`quad_ctrl.vehicle.authority.torque_authority`)
is compared with the peak of the scenario's summed disturbance on that axis (world-frame
torques counted at their world components, i.e. about the hover attitude).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from quad_ctrl.vehicle.authority import torque_authority

if TYPE_CHECKING:
    from quad_ctrl.scenario import Scenario
    from quad_ctrl.sim.mixer import Mixer

__all__ = ["authority_report", "rotor_authority"]


def rotor_authority(mixer: Mixer, thrust: float) -> NDArray[np.float64]:
    """Largest |torque| per body axis (x, y, z) [N m] at collective ``thrust`` [N]."""
    return torque_authority(mixer.alloc, mixer.lo, mixer.hi, thrust)


def authority_report(scenario: Scenario) -> dict[str, Any] | None:
    """Per axis: disturbance peak, authority and their ratio; None for ideal-torque scenarios."""
    from quad_ctrl.sim.mixer import Mixer
    from quad_ctrl.vehicle.build import build_model
    from quad_ctrl.vehicle.quadmodel import QuadModel

    sf = scenario.file
    if not sf.vehicle.mixed:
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
