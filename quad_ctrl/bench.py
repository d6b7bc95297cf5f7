"""Speed measurement: the runner's closed loop against plain ``mj_step`` on the same model.

Both are measured in one process on the paper scenario's model and integrator, interleaved,
best of several repetitions, with the composite controller updating at every physics step and
the health checks and recording on.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import mujoco

from quad_ctrl.runner import Simulation
from quad_ctrl.scenario import Scenario, load_scenario

__all__ = ["bench"]


def _one_step_control(sc: Scenario) -> Scenario:
    ctrl = sc.file.control.model_copy(update={"period": sc.file.physics.timestep})
    return dataclasses.replace(sc, file=sc.file.model_copy(update={"control": ctrl}))


def bench(
    scenario_path: str, *, repeats: int = 5, duration: float = 5.0, controller: str = "composite"
) -> dict[str, Any]:
    """Return ``bare_steps_per_s``, ``closed_loop_steps_per_s`` and ``ratio`` (and context)."""
    sc = load_scenario(scenario_path)
    sc = _one_step_control(sc)
    sc = dataclasses.replace(sc, file=sc.file.model_copy(update={"duration": duration}))
    spec = sc.controller(controller)
    warm = Simulation(sc, spec)
    warm.run()  # compile and warm caches
    n = warm.n_steps
    bare_best, loop_best = 0.0, 0.0
    for _ in range(repeats):
        sim = Simulation(sc, spec)
        m, d = sim.model, sim.data
        t0 = time.perf_counter()
        for _ in range(n):
            mujoco.mj_step(m, d)
        bare_best = max(bare_best, n / (time.perf_counter() - t0))
        sim = Simulation(sc, spec)
        t0 = time.perf_counter()
        status = sim.step_loop()
        loop_best = max(loop_best, n / (time.perf_counter() - t0))
        if status != 1:
            raise RuntimeError(f"benchmark run did not complete (status {status})")
    return {
        "bare_steps_per_s": round(bare_best, 1),
        "closed_loop_steps_per_s": round(loop_best, 1),
        "ratio": round(loop_best / bare_best, 4),
        "scenario": str(scenario_path),
        "controller": controller,
        "integrator": sc.file.physics.integrator,
        "timestep": sc.file.physics.timestep,
        "steps": n,
        "repeats": repeats,
    }
