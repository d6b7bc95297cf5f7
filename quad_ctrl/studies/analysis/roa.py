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
from quad_ctrl.stats import clopper_pearson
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
        JSON-ready dict: overall success rate with its 95 % Clopper-Pearson interval
        (``roa_ci95``), rate, count and interval per 20 deg bin of the initial rotation angle
        (None for an empty bin), the largest sampled angle up to which every sample succeeded
        (an observation with its sample count; the extrapolated ``all_succeed_below_deg`` of
        earlier releases is gone), the criterion, and per sample the angle and the outcome.
    """
    t0 = time.perf_counter()
    rots = Rotation.random(samples, random_state=np.random.default_rng(seed))
    eul = rots.as_euler("ZYX")
    angles = rots.magnitude()
    variants = [initial_attitude_scenario(sc, tuple(e)) for e in eul]
    rows = _rows(variants, label, bar)
    band = sc.file.metrics.settling_band
    free = sc.file.vehicle.mount == "free"
    alt = variants[0].file.altitude if variants else sc.file.altitude  # as the runs hold it
    z_ref = alt.z_ref if alt is not None else None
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
    ok_a = np.array(ok, dtype=bool)
    edges = np.radians(np.arange(0.0, 181.0, 20.0))
    rate, count, ci = [], [], []
    for lo_e, hi_e in itertools.pairwise(edges):
        m = (angles >= lo_e) & ((angles < hi_e) | (hi_e >= np.pi))
        n_bin, k_bin = int(m.sum()), int(ok_a[m].sum())
        count.append(n_bin)
        rate.append(k_bin / n_bin if n_bin else None)
        ci.append(list(clopper_pearson(k_bin, n_bin)) if n_bin else None)
    k_all = int(ok_a.sum())
    order = np.argsort(angles)
    bad = np.nonzero(~ok_a[order])[0]
    n_ok_first = int(bad[0]) if bad.size else samples  # successes before the first failure
    observed = float(np.degrees(angles[order][n_ok_first - 1])) if n_ok_first else None
    crit = f"completed and final attitude error <= settling band {band} rad"
    if free:
        crit += f", and altitude loss <= {altitude_loss_limit} m below z_ref = {z_ref} m"
    extra: dict[str, str] = {}
    if observed is None:
        extra["all_sampled_succeed_up_to_deg_reason"] = "the smallest sampled angle already failed"
    return {
        **extra,
        "samples": samples,
        "seed": seed,
        "duration_s": sc.file.duration,
        "criterion": crit,
        "altitude_loss_limit_m": altitude_loss_limit if free else None,
        "success_rate": k_all / samples,
        "success_count": k_all,
        "success_rate_kind": (
            "estimate: the fraction of successes among the sampled initial attitudes (uniform "
            "on SO(3), at rest), with its exact 95 % Clopper-Pearson interval roa_ci95"
        ),
        "roa_ci95": list(clopper_pearson(k_all, samples)),
        "all_sampled_succeed_up_to_deg": observed,
        "all_sampled_succeed_up_to_samples": n_ok_first,
        "all_sampled_succeed_up_to_kind": (
            "observation, not a bound: the largest sampled initial angle with every sampled "
            "attitude at or below it a success, and how many samples that is (between samples "
            "and above it nothing is known)"
        ),
        "angle_bins_rad": edges.tolist(),
        "success_by_angle": rate,
        "samples_by_angle": count,
        "success_by_angle_ci95": ci,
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
