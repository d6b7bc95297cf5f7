"""Throughput against batch size: the ``scaling`` table of ``quad-ctrl bench --scaling``.

For each scenario (the paper stand and ``gust``) and batch size B, the closed loop's
vehicle-steps per second (B runs of the scenario, set-up excluded, through the one loop's group
as ``bench`` times it) beside bare batched MuJoCo stepping of the same model in the loop's
configuration (:func:`quad_ctrl.studies.bench._bare_batch`: its shards, threads and compiled
``mjb_step``, without MuJoCo's timer), each the median of ``repeats`` interleaved pairs. Beside
them the set-up time per run (drawing nothing: building the group of B members and its
buffers) and the peak memory of the Python and numpy allocations while the group runs
(``tracemalloc``; MuJoCo's own mjData arenas are not traced: the model's ``narena`` and
``nbuffer`` give what each simulation allocates, though not all of it is resident), and the
same peak for a 4x longer run at one B, which shows whether memory is flat in duration (the
metrics are streamed, no per-step log).
"""

from __future__ import annotations

import statistics
import time
import tracemalloc
from typing import Any

from quad_ctrl import signals
from quad_ctrl.paths import scenarios_dir
from quad_ctrl.scenario import Scenario, load_scenario

__all__ = ["BATCH_SIZES", "scaling_table"]

#: batch sizes of the table
BATCH_SIZES = (1, 64, 256, 1024, 4096)
#: simulated time of each run [s] (issue 25: 0.5 s runs)
DURATION_S = 0.5


def _case(name: str) -> tuple[Scenario, str]:
    from quad_ctrl.studies.bench import _with

    sc = load_scenario(scenarios_dir() / f"{name}.toml")
    return _with(sc, duration=DURATION_S), "composite"


def _traced(fn: Any) -> tuple[float, float]:
    """(result of fn(), peak traced MiB while it ran)."""
    tracemalloc.start()
    try:
        out = fn()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return out, peak / 2**20


def _point(sc: Scenario, label: str, b: int, repeats: int) -> dict[str, Any]:
    from quad_ctrl.studies import bench as B

    runs = [(sc, label)] * b
    closed, bare, setup = [], [], []
    for _ in range(repeats):
        signals.raise_if_requested()
        bare.append(B._bare_batch(sc, label, b))
        t0 = time.perf_counter()
        g = B._group(runs)
        setup.append((time.perf_counter() - t0) / b)
        t0 = time.perf_counter()
        out = g.run()
        wall = time.perf_counter() - t0
        bad = [o.message for o in out if o.termination != "completed"]
        if bad:
            raise RuntimeError(f"scaling run did not complete: {bad[0]}")
        closed.append(sum(int(s) for s in g.n_steps) / wall)
    ratios = [c / r for c, r in zip(closed, bare, strict=True)]
    k = sorted(range(repeats), key=ratios.__getitem__)[(repeats - 1) // 2]
    _, peak = _traced(lambda: B._time_group(runs))
    return {
        "vehicles": b,
        "vehicle_steps_per_s": round(closed[k], 1),
        "bare_batch_steps_per_s": round(bare[k], 1),
        "ratio": round(ratios[k], 4),
        "setup_s_per_run": statistics.median(setup),
        "peak_traced_mib": round(peak, 2),
    }


def scaling_table(
    scenarios: tuple[str, ...] = ("paper", "gust"),
    sizes: tuple[int, ...] = BATCH_SIZES,
    repeats: int = 3,
) -> dict[str, Any]:
    """The ``scaling`` block of ``bench --json`` (see the module docstring)."""
    import mujoco

    from quad_ctrl.sim import loop as L
    from quad_ctrl.studies import bench as B

    out: dict[str, Any] = {
        "duration_s": DURATION_S,
        "repeats": repeats,
        "kind": "measured: vehicle-steps/s of the closed loop (set-up excluded) and of bare "
        "batched mjb_step in the loop's configuration, median of interleaved repeats; "
        "setup_s_per_run: building the group's members and buffers per run; peak_traced_mib: "
        "the Python and numpy allocations while the group runs (tracemalloc; MuJoCo's arenas "
        "are not traced: mjdata_allocated_bytes_per_vehicle, the model's narena + nbuffer, "
        "allocated per simulation though not all resident)",
        "scenarios": {},
    }
    for name in scenarios:
        sc, label = _case(name)
        L.run_loop([(sc, label)])  # compile and warm the single-run driver
        L.run_loop([(sc, label)] * B._WARM)  # and the batch driver
        g = B._group([(sc, label)])
        m = g.model
        per_vehicle = int(m.narena + m.nbuffer) if isinstance(m, mujoco.MjModel) else None
        rows = [_point(sc, label, b, repeats) for b in sizes]
        b_mid = min(256, max(sizes))
        long_sc = B._with(sc, duration=4 * DURATION_S)
        _, long_peak = _traced(lambda s=long_sc, b=b_mid, lab=label: B._time_group([(s, lab)] * b))
        short = next((r["peak_traced_mib"] for r in rows if r["vehicles"] == b_mid), None)
        out["scenarios"][name] = {
            "controller": label,
            "rows": rows,
            "mjdata_allocated_bytes_per_vehicle": per_vehicle,
            "memory_vs_duration": {
                "vehicles": b_mid,
                "peak_traced_mib_at_duration": short,
                "peak_traced_mib_at_4x_duration": round(long_peak, 2),
            },
        }
    return out
