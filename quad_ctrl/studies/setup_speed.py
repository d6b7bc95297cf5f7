"""What a sweep's set-up costs per run: drawing, validating and resolving, up to the first step.

:func:`setup_seconds` does what ``quad-ctrl sweep`` does for one controller's runs before the
loop steps, chunk by chunk (the sweep file's ``chunk``): the parameter draw
(:func:`~quad_ctrl.studies.sweep.draws.draw`), each run's scenario validated and resolved and,
when a swept key changes the model, checked by MuJoCo's compiler
(:func:`~quad_ctrl.studies.sweep.draws.run_scenarios`), then the loop's set-up of each batch
(the controllers and their compiled laws, the grouping, the models, every vehicle's
configuration, the track slots, ``mj_forward``: :class:`quad_ctrl.sim.loop._Group` as
:func:`~quad_ctrl.sim.loop.run_loop` builds it), with no physics step. The bench reports it
as ``setup_s_per_run``.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

__all__ = ["set_up_batches", "setup_figures", "setup_seconds"]


def set_up_batches(runs: list[tuple[Any, str]], nthread: int = 1) -> list[Any]:
    """Every batch :func:`~quad_ctrl.sim.loop.run_loop` would step for ``runs``, set up, unrun."""
    from quad_ctrl.plugin_guard import law_budget_bytes, quiet_stdout
    from quad_ctrl.sim import loop as L

    budget = law_budget_bytes(None)
    with quiet_stdout():
        members = [L.member(sc, lab, False, budget) for sc, lab in runs]
        return [
            L._Group([members[j] for j in part], False, nthread, None)
            for part in L.batches(members, True, budget)
        ]


def setup_seconds(sweep_path: str | Path, n_runs: int) -> dict[str, Any]:
    """Set-up time of ``n_runs`` runs of the sweep's first controller [s per run].

    Returns ``wall`` (elapsed) and ``cpu`` (this process's CPU time, less sensitive to other
    work on the machine) seconds per run, the controller, the runs and those found invalid,
    after a warm-up set-up of two runs (the base model compiled, numba's compiles loaded: paid
    once per process, not per run).
    """
    from quad_ctrl.studies.sweep import load_sweep
    from quad_ctrl.studies.sweep.draws import draw, run_scenarios

    sweep = load_sweep(sweep_path)
    sweep = dataclasses.replace(sweep, file=sweep.file.model_copy(update={"runs": n_runs}))
    sf = sweep.file
    label = (sf.controllers or [c.label for c in sweep.base.controllers])[0]
    warm = run_scenarios(sweep, [0, 1], draw(sweep, limit=2))[0]
    set_up_batches([(sc, label) for sc in warm])
    w0, c0 = time.perf_counter(), time.process_time()
    params = draw(sweep)
    invalid = 0
    for k0 in range(0, len(params), sf.chunk):
        idxs = list(range(k0, min(len(params), k0 + sf.chunk)))
        scenarios, _, bad = run_scenarios(sweep, idxs, params)
        invalid += len(bad)
        set_up_batches([(sc, label) for sc in scenarios])
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    n = len(params)
    return {"wall": wall / n, "cpu": cpu / n, "controller": label, "runs": n, "invalid": invalid}


def setup_figures(large: bool = False) -> dict[str, Any]:
    """The bench's ``setup_s_per_run`` and ``setup_cpu_s_per_run`` [s per run].

    :func:`setup_seconds` of the shipped ``paper_mc`` and ``gust_mc`` sweeps at 256 runs (and
    4,096 with ``large``: ``bench --setup``), keyed ``paper_256``, ``gust_4096``, ...
    """
    from quad_ctrl import signals
    from quad_ctrl.paths import scenarios_dir

    folder = scenarios_dir().parent / "sweeps"  # beside the scenarios (checkout or wheel)
    wall, cpu = {}, {}
    for name, file in (("paper", "paper_mc.toml"), ("gust", "gust_mc.toml")):
        for n in (256, 4096) if large else (256,):
            signals.raise_if_requested()
            res = setup_seconds(folder / file, n)
            wall[f"{name}_{n}"] = round(res["wall"], 6)
            cpu[f"{name}_{n}"] = round(res["cpu"], 6)
    return {"setup_s_per_run": wall, "setup_cpu_s_per_run": cpu}
