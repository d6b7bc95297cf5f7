"""Many runs at once: metrics rows of the one closed loop, batched on ``mujoco.batch``.

Any valid scenario and controller is batched: :func:`quad_ctrl.sim.loop.run_loop` groups runs
that share a model structure, control period and law into one ``mujoco.batch.Batch`` (per-run
plant inertia through ``expand("body_inertia")``), and runs the others in groups of their own.
Metrics are streamed inside the loop (no per-step arrays are kept), so memory stays flat
however long the runs are. B runs in one batch give the same numbers as the same runs one at a
time: MuJoCo's batch is bit-identical to a loop over one ``MjData`` per simulation, and every
vehicle goes through the same compiled step.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from quad_ctrl.scenario import Scenario
from quad_ctrl.sim.loop import Outcome, run_loop

__all__ = ["outcome_row", "run_many"]


def outcome_row(o: Outcome) -> dict[str, Any]:
    """The metrics row of one run (what sweeps and analyses store)."""
    m = o.metrics.to_json()
    m.pop("saturation_counts", None)
    m["termination"] = o.termination
    m["termination_time"] = o.termination_time
    m["message"] = o.message
    m["quat_final_wxyz"] = [float(v) for v in o.quat_final_wxyz]
    m["peak_error_after"] = o.peak_error_after
    m["altitude_peak_error"] = o.altitude_peak_error if o.altitude_min is not None else None
    m["altitude_min"] = o.altitude_min
    return m


def run_many(
    scenarios: list[Scenario],
    label: str,
    *,
    nthread: int = 0,
    batch: bool = True,
    force_python: bool = False,
    poll: Callable[[], None] | None = None,
    max_memory: int | None = None,
) -> list[dict[str, Any]]:
    """Metrics, termination and final attitude of each run of controller ``label``, in order.

    Args:
        scenarios: one scenario per run (variants of one file, typically).
        label: the controller label (in every scenario).
        nthread: threads of ``mujoco.batch`` (0: all cores).
        batch: False runs every run alone (B = 1), for comparisons.
        force_python: run the law through its numpy ``compute``.
        poll: called between windows of physics steps (signals).
        max_memory: ``--max-memory`` [bytes], the budget of compiled-law state (run_loop).
    """
    outs = run_loop(
        [(sc, label) for sc in scenarios],
        nthread=nthread,
        batch=batch,
        force_python=force_python,
        poll=poll,
        max_memory=max_memory,
    )
    return [outcome_row(o) for o in outs]
