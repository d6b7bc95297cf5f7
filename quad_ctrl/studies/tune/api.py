"""``quad_ctrl.tune``: a tune file in, a :class:`TuneResult` out, its folder written.

Outputs (``DIR``, default ``runs/tunes/<name>/``): ``tune.json``, ``best.toml``,
``history.parquet``, ``convergence.png``, ``before_after.png`` and ``.chunks/gen-*.parquet``
(every generation's runs, what ``--resume`` continues from).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

from quad_ctrl.errors import ConfigError, escape_text
from quad_ctrl.studies.tune.figures import before_after, convergence, cost_label, stat_label
from quad_ctrl.studies.tune.result import (
    TuneResult,
    evaluation_block,
    held_out,
    history_table,
    keep_initial,
    worst_case,
)
from quad_ctrl.studies.tune.run import best_scenario_raw, gen_key, prepare, search
from quad_ctrl.studies.tune.schema import Tune, load_tune

__all__ = ["OUTPUTS", "tune"]

#: the files a tune writes (besides its generation chunks)
OUTPUTS = ("tune.json", "best.toml", "history.parquet", "convergence.png", "before_after.png")


def tune(
    tune_or_path: Tune | str | Path,
    out: str | Path | None = None,
    *,
    resume: bool = False,
    force: bool = False,
    progress: bool = True,
    scheduler: Any = None,
    max_memory: int | None = None,
    worker_wait: float = 30.0,
) -> TuneResult:
    """Design a controller's gains for a tune file (gain design; see docs/reference.md).

    Args:
        tune_or_path: a :class:`Tune` or the path of a tune file.
        out: the output folder (default ``runs/tunes/<name>/``).
        resume: continue from the folder's last complete generation (the same tune only).
        force: write into a folder holding other files (they stay untouched).
        progress: a line per generation on stderr.
        scheduler: a Dask client (None: run here).
        max_memory: ``--max-memory`` [bytes].
        worker_wait: with a scheduler, seconds to wait without workers before giving up.
    """
    from quad_ctrl.outputs import OutputDir

    t = tune_or_path if isinstance(tune_or_path, Tune) else load_tune(tune_or_path)
    out_path = Path(out) if out is not None else Path("runs") / "tunes" / t.file.name
    tr = prepare(t, scheduler=scheduler, max_memory=max_memory, worker_wait=worker_wait)
    with OutputDir(out_path, force=force, resume=resume, command="tune") as od:
        od.claim(list(OUTPUTS))
        found = search(tr, od, resume=resume, progress=progress)
        history = found["history"]
        best = min(history, key=lambda c: c.score.score)  # earliest of equal scores
        if not best.score.valid:  # every candidate refused: no gains best.toml could hold
            raise ConfigError(
                f"{t.source}: parameters: controller {escape_text(tr.space.label)} refused the "
                f"gains of all {len(history)} candidates (first: "
                f"{escape_text(best.message.splitlines()[0])}); "
                "move the bounds inside what it accepts (the folder resumes)"
            )
        check = held_out(tr, best)
        best = keep_initial(tr, best, check)
        check["worst_case"] = worst_case(tr, best)
        names = tr.space.names
        table = best_scenario_raw(tr, best.values)["controllers"][tr.space.label]
        res = TuneResult(
            name=t.file.name,
            controller=tr.space.label,
            parameters=names,
            initial=tr.space.values(tr.space.initial_unit()),
            best=list(best.values),
            initial_train=check["initial_train"],
            initial_test=check["initial_test"],
            best_train=best.score,
            best_test=check["best_test"],
            generations_run=found["generations_run"],
            stopped_by=found["stopped_by"],
            best_table=table,
            out=od.path,
            best_is_initial=best.generation < 0,
            costs_test=check["costs_test"],
        )
        _write(od, t, tr, found, best, res, check)
        od.commit(keep=[gen_key(g) for g in range(found["generations_run"])])
    return res


def _write(od: Any, t: Tune, tr: Any, found: dict, best: Any, res: TuneResult, check: dict) -> None:
    import tomli_w

    from quad_ctrl.outputs import strictjson
    from quad_ctrl.outputs.summary import versions

    tf = t.file
    raw = best_scenario_raw(tr, best.values)
    raw = _absolute_paths(raw, t.base.source)
    header = (
        f"# {tf.name}: the base scenario {t.base.source} with controller {tr.space.label}'s "
        f"gains designed by quad-ctrl tune\n# ({', '.join(res.parameters)}; objective "
        f"{tf.objective.statistic} of {tf.objective.metric}: {res.best_train.objective:.6g} on "
        f"the training draws, {res.best_test.objective:.6g} on the test draws). Comments of "
        "the base file are not kept.\n"
    )
    od.stage_text("best.toml", header + tomli_w.dumps(_plain(raw)))
    pq.write_table(history_table(res.parameters, found["history"]), od.stage("history.parquet"))
    gens = found["generations"]
    convergence(od.stage("convergence.png"), tf, gens, res.initial_train)
    before_after(od.stage("before_after.png"), tf, res)
    doc = {
        "schema_version": 1,
        "name": tf.name,
        "tune": {"source": t.source, "parsed": tf.model_dump(mode="json", by_alias=True)},
        "base_scenario": t.base.source,
        **({"overrides": list(t.base.overrides)} if t.base.overrides else {}),
        "controller": tr.space.label,
        "controller_name": tr.space.base.controller(tr.space.label).name,
        "seed": tf.seed,
        "seeds": {"train": tr.evaluator.sweep.file.seed, "stream_note": "derived from seed"},
        "parameters": res.parameters,
        **evaluation_block(res),
        "best_generation": best.generation if best.generation >= 0 else None,
        "best_candidate": best.index if best.generation >= 0 else None,
        "best_is_initial": res.best_is_initial,
        "best_table": res.best_table,
        "objective_kind": (
            f"measured: the {stat_label(tf)} over the draws of the per-draw cost "
            f"({cost_label(tf)}; fail_value {tf.objective.fail_value:g} for a draw that did not "
            "complete); train: the draws the search saw, test: held-out draws it never saw"
        ),
        "score_kind": (
            "objective if feasible, else objective + penalty x (1 + violation); violation = "
            "max(0, min_success - success_share) + max(0, (H - limit) / limit)"
        ),
        "linear_hinf_limit": tr.limit,
        "best_worst_case_l2": check["worst_case"],
        "terminations_test": check["terminations_test"],
        "search": {
            **tf.search.model_dump(mode="json"),
            **found["settings"],
            "generations_run": found["generations_run"],
            "generations_resumed": found["generations_resumed"],
            "stopped_by": found["stopped_by"],
            "candidates_evaluated": len(found["history"]),
        },
        "history": gens,
        "timing": {"wall_s": found["wall_s"]},
        "versions": versions(),
    }
    from quad_ctrl import __version__

    doc["quad_ctrl_version"] = __version__
    od.stage_text("tune.json", strictjson.dumps(doc, indent=2) + "\n")


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _absolute_paths(raw: dict[str, Any], source: str) -> dict[str, Any]:
    """A relative vehicle MJCF path made absolute (best.toml lives elsewhere)."""
    veh = raw.get("vehicle")
    if isinstance(veh, dict) and isinstance(veh.get("model"), str):
        m = veh["model"]
        if m.endswith(".xml") and not Path(m).is_absolute():
            veh["model"] = str((Path(source).parent / m).resolve())
    return raw
