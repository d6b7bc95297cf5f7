"""Profile of a sweep's set-up per run: the draw, each run's scenario, the loop's set-up.

Usage::

    PYTHONPATH=. python benchmarks/setup_profile.py SWEEP N [--label LABEL] [--cprofile OUT]

For N runs of the sweep's first controller (or ``--label``) it prints the seconds of each step
and per run [ms], wall (elapsed) and CPU (``time.process_time``: this process's own CPU time,
less sensitive to other work on the machine), after a warm-up set-up of 4 runs (numba's first
compiles, the base model's compile). The steps are what ``quad-ctrl sweep`` does before the
loop's first physics step, chunk by chunk: ``draw`` (the parameters), ``scenarios`` (each run's
scenario validated and resolved, and checked by MuJoCo's compiler when a swept key changes the
model), ``loop set-up`` (the controllers, grouping, models, every vehicle's configuration, the
track slots: the batches :func:`quad_ctrl.sim.loop.run_loop` steps, built and not run).

It runs on quad_ctrl 0.5.0 as released too (the steps are then rebuilt from that version's
own functions), so that before and after can be compared on one machine.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import time
from typing import Any

from quad_ctrl.studies.sweep import load_sweep
from quad_ctrl.studies.sweep.draws import draw, scenario_for


def _scenarios(sweep: Any, idxs: list[int], params: list[dict[str, float]]) -> list[Any]:
    try:
        from quad_ctrl.studies.sweep.draws import run_scenarios
    except ImportError:  # 0.5.0: what its sweep.run._run_chunk did
        from quad_ctrl.errors import ConfigError
        from quad_ctrl.sim.dryrun import check_model
        from quad_ctrl.studies.sweep.run import _model_swept

        out = []
        for i in idxs:
            sc = scenario_for(sweep, params[i])
            if not isinstance(sc, str) and _model_swept(sweep):
                try:
                    check_model(sc)
                except ConfigError:
                    continue
            if not isinstance(sc, str):
                out.append(sc)
        return out
    return run_scenarios(sweep, idxs, params)[0]


def _loop_set_up(runs: list[tuple[Any, str]]) -> list[Any]:
    try:
        from quad_ctrl.studies.setup_speed import set_up_batches
    except ImportError:  # 0.5.0: what its run_loop did before the first step
        from quad_ctrl.plugin_guard import law_budget_bytes, quiet_stdout
        from quad_ctrl.sim.loop import _Group
        from quad_ctrl.sim.setup import law_bytes, member, structure

        budget = law_budget_bytes(None)
        with quiet_stdout():
            members = [member(sc, lab, False, budget) for sc, lab in runs]
            groups: dict[Any, list[int]] = {}
            for idx, m in enumerate(members):
                groups.setdefault(structure(m), []).append(idx)
            out = []
            for idxs in groups.values():
                law = members[idxs[0]].law
                size = len(idxs) if law is None else max(1, budget // law_bytes(law))
                for c0 in range(0, len(idxs), size):
                    part = [members[j] for j in idxs[c0 : c0 + size]]
                    out.append(_Group(part, False, 1, None))
        return out
    return set_up_batches(runs)


def main() -> None:
    """Print the figures (see the module docstring)."""
    ap = argparse.ArgumentParser()
    ap.add_argument("sweep")
    ap.add_argument("n", type=int)
    ap.add_argument("--label", default=None)
    ap.add_argument("--cprofile", default=None, help="write cProfile stats of the timed part")
    a = ap.parse_args()
    sweep = load_sweep(a.sweep)
    sweep = dataclasses.replace(sweep, file=sweep.file.model_copy(update={"runs": a.n}))
    label = a.label or (sweep.file.controllers or [c.label for c in sweep.base.controllers])[0]
    warm = _scenarios(sweep, [0, 1, 2, 3], draw(sweep, limit=4))
    _loop_set_up([(s, label) for s in warm])
    prof = cProfile.Profile() if a.cprofile else None
    if prof:
        prof.enable()
    clocks = [(time.perf_counter(), time.process_time())]
    params = draw(sweep)
    clocks.append((time.perf_counter(), time.process_time()))
    chunks = [list(range(k, min(len(params), k + sweep.file.chunk)))
              for k in range(0, len(params), sweep.file.chunk)]  # fmt: skip
    scs = [_scenarios(sweep, idxs, params) for idxs in chunks]
    clocks.append((time.perf_counter(), time.process_time()))
    for part in scs:
        _loop_set_up([(s, label) for s in part])
    clocks.append((time.perf_counter(), time.process_time()))
    if prof:
        prof.disable()
        prof.dump_stats(a.cprofile)
    n = len(params)
    steps = ("draw", "scenarios", "loop set-up")
    for k, what in enumerate(steps):
        w, c = (clocks[k + 1][i] - clocks[k][i] for i in (0, 1))
        print(f"{what:>12}: wall {1e3 * w / n:8.3f} ms/run  cpu {1e3 * c / n:8.3f} ms/run")
    w, c = (clocks[-1][i] - clocks[0][i] for i in (0, 1))
    print(f"{'total':>12}: wall {1e3 * w / n:8.3f} ms/run  cpu {1e3 * c / n:8.3f} ms/run  "
          f"(N = {n}, label {label}, valid {sum(map(len, scs))})")  # fmt: skip


if __name__ == "__main__":
    main()
