"""Region of attraction: success over initial attitudes drawn uniformly on SO(3).

Each run starts at rest (zero body rate) at a random attitude, with the scenario's
disturbances, faults, sensors and plant, and regulates to the identity. Success:

* the run completes (no divergence or envelope exit) and the final attitude error is inside
  the scenario's settling band (``metrics.settling_band``);
* in free flight, also the altitude loss (z_ref minus the lowest CoM height) stays below a
  stated limit.
"""

from __future__ import annotations

import itertools
import time
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from quad_ctrl.batch import run_many
from quad_ctrl.scenario import Scenario
from quad_ctrl.studies.analysis.variants import initial_attitude_scenario

__all__ = ["DEFAULT_ALTITUDE_LOSS_M", "region_of_attraction"]

#: default altitude-loss limit of a free-flight success [m]
DEFAULT_ALTITUDE_LOSS_M = 0.5
#: ``run_many`` row key with the lowest CoM height of a free-flight run [m]
ALTITUDE_KEY = "altitude_min"


def _rows(scs: list[Scenario], label: str, bar: Any, chunk: int = 50) -> list[dict[str, Any]]:
    """``run_many`` rows (termination, final_error, altitude_min, ...), in chunks for progress."""
    out: list[dict[str, Any]] = []
    for i in range(0, len(scs), chunk):
        part = run_many(scs[i : i + chunk], label)
        out.extend(part)
        if bar is not None:
            bar.update(len(part))
    return out


def region_of_attraction(
    sc: Scenario,
    label: str,
    samples: int,
    seed: int,
    *,
    altitude_loss_limit: float = DEFAULT_ALTITUDE_LOSS_M,
    bar: Any = None,
) -> dict[str, Any]:
    """Success rate of controller ``label`` over initial attitudes uniform on SO(3).

    Args:
        sc: the scenario.
        label: controller label.
        samples: number of initial attitudes.
        seed: seed of their draw.
        altitude_loss_limit: free flight only: largest accepted altitude loss [m].
        bar: progress object with ``update(n)`` (one count per run), or None.

    Returns:
        JSON-ready dict: overall success rate, rate per 20 deg bin of the initial rotation
        angle (None for an empty bin), the largest angle below which every sample succeeded,
        the criterion, and per sample the angle and the outcome.
    """
    t0 = time.perf_counter()
    rots = Rotation.random(samples, random_state=np.random.default_rng(seed))
    eul = rots.as_euler("ZYX")
    angles = rots.magnitude()
    rows = _rows([initial_attitude_scenario(sc, tuple(e)) for e in eul], label, bar)
    band = sc.file.metrics.settling_band
    free = sc.file.vehicle.mount == "free"
    z_ref = sc.file.altitude.z_ref if sc.file.altitude is not None else None
    ok, loss = [], []
    for r in rows:
        fe = r.get("final_error")
        good = r["termination"] == "completed" and fe is not None and np.isfinite(fe) and fe <= band
        lo = None
        if free and z_ref is not None:
            zmin = r.get(ALTITUDE_KEY)
            lo = None if zmin is None else max(0.0, float(z_ref - zmin))
            good = good and lo is not None and lo <= altitude_loss_limit
        ok.append(bool(good))
        loss.append(lo)
    ok_a = np.array(ok)
    edges = np.radians(np.arange(0.0, 181.0, 20.0))
    rate = []
    for lo_e, hi_e in itertools.pairwise(edges):
        m = (angles >= lo_e) & (angles < hi_e)
        rate.append(float(ok_a[m].mean()) if m.any() else None)
    order = np.argsort(angles)
    bad = np.nonzero(~ok_a[order])[0]
    all_below = float(np.degrees(angles[order][bad[0]])) if bad.size else 180.0
    crit = f"completed and final attitude error <= settling band {band} rad"
    if free:
        crit += f", and altitude loss <= {altitude_loss_limit} m below z_ref = {z_ref} m"
    return {
        "samples": samples,
        "seed": seed,
        "duration_s": sc.file.duration,
        "criterion": crit,
        "altitude_loss_limit_m": altitude_loss_limit if free else None,
        "success_rate": float(ok_a.mean()),
        "all_succeed_below_deg": all_below,
        "angle_bins_rad": edges.tolist(),
        "success_by_angle": rate,
        "initial_angle_rad": angles.tolist(),
        "success": ok,
        "altitude_loss_m": loss if free else None,
        "terminations": {
            k: int(v)
            for k, v in zip(
                *np.unique([r["termination"] for r in rows], return_counts=True), strict=True
            )
        },
        "wall_time_s": time.perf_counter() - t0,
    }
