"""Running a tune: generation by generation (each one batch), resumable, then the held-out check.

Every generation's candidates x training draws run through the one loop
(:class:`~quad_ctrl.studies.tune.evaluate.Evaluator`); its rows are committed as
``.chunks/gen-<g>.parquet`` before the next generation is asked for. ``--resume`` replays the
search over the stored generations (each stored candidate must equal the replayed one bit for
bit, and its rows must verify like a sweep chunk), then continues.
"""

from __future__ import annotations

import copy
import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from quad_ctrl import signals
from quad_ctrl.errors import ConfigError, escape_text
from quad_ctrl.scenario import scenario_from_data
from quad_ctrl.studies.sweep.chunks import _chunk_ok, _digest
from quad_ctrl.studies.sweep.draws import draw, scenario_for
from quad_ctrl.studies.sweep.schema import Success, Sweep, SweepFile
from quad_ctrl.studies.tune.evaluate import EXTRA, Evaluator, candidate_check, linear_hinf
from quad_ctrl.studies.tune.schema import Tune
from quad_ctrl.studies.tune.score import Score, hinf_limit, score
from quad_ctrl.studies.tune.search import make_search
from quad_ctrl.studies.tune.space import Space, build_space

__all__ = ["Candidate", "TuneRun", "derived_seed", "gen_key", "prepare", "search"]


def derived_seed(seed: int, stream: int) -> int:
    """Independent seed ``stream`` of the tune seed (0: training draws, 1: test, 2: search)."""
    state = np.random.SeedSequence([seed, stream]).generate_state(1, np.uint64)[0]
    return int(state) >> 1


def gen_key(g: int) -> str:
    """The chunk of generation ``g``."""
    return f".chunks/gen-{g:05d}.parquet"


@dataclass(frozen=True)
class Candidate:
    """One evaluated candidate: where it was asked, its gains and its score on the draws."""

    generation: int
    index: int
    unit: tuple[float, ...]
    values: tuple[float, ...]
    score: Score
    message: str


@dataclass
class TuneRun:
    """Everything a tune needs: the space, the draws, the evaluator and what is bounded."""

    tune: Tune
    space: Space
    train: list[dict[str, float]]
    test: list[dict[str, float]]
    evaluator: Evaluator
    nominal: Sweep
    limit: float | None
    plant_j: Any
    identity: dict[str, Any]
    notes: list[str]

    def evaluate(
        self, units: list[Any], draws: list[dict[str, float]]
    ) -> tuple[pa.Table, list[list[dict[str, Any]]], list[tuple[bool, Any]]]:
        """Run every candidate (unit point) on every draw: the table, rows per candidate."""
        keys = [self.space.scenario_keys(self.space.values(np.asarray(u))) for u in units]
        params = [{**d, **k} for k in keys for d in draws]
        checks = [candidate_check(self.space, self.nominal, k) for k in keys]
        table = self.evaluator.run(params)
        rows = table.to_pylist()
        n = len(draws)
        return table, [rows[i * n : (i + 1) * n] for i in range(len(units))], checks

    def score_of(self, rows: list[dict[str, Any]], check: tuple[bool, Any]) -> Score:
        """A candidate's score from its rows and its nominal check."""
        valid, spec = check
        h = None
        if valid and self.limit is not None:
            h = linear_hinf(spec, self.plant_j)
        obj, cons = self.tune.file.objective, self.tune.file.constraints
        return score(obj, cons, rows, valid=valid, hinf=h, limit=self.limit)


def _sweep_of(tune: Tune, space: Space, seed: int, runs: int, chunk: int) -> Sweep:
    tf = tune.file
    sf = SweepFile(
        name=tf.name, base=tf.base, seed=seed, runs=runs, chunk=chunk,
        success=Success(rule="completed"), parameters=tf.draws.parameters,
    )  # fmt: skip
    return Sweep(sf, space.base, tune.source)


def _refuse_designed_draws(tune: Tune, space: Space) -> None:
    """A draw on a designed key (the candidate's value would silently replace it) is refused.

    So is a draw on a behaviour key (``bandwidth``, ...) of a controller designed by its raw
    gains, whose table no longer holds them.
    """
    from quad_ctrl.studies.tune.space import BEHAVIOUR_KEYS

    stem = f"controllers.{space.label}."
    designed = set(tune.file.parameters)
    if not designed & set(BEHAVIOUR_KEYS):
        designed |= set(BEHAVIOUR_KEYS)
    for i, p in enumerate(tune.file.draws.parameters):
        if not p.key.startswith(stem):
            continue
        key = p.key[len(stem) :].split("[", 1)[0]
        if key in designed:
            raise ConfigError(
                f"{tune.source}: draws.parameters[{i}].key: {escape_text(p.key)!r} is a key of "
                f"the designed controller {escape_text(space.label)} that the design sets "
                "(every candidate would replace the drawn value); draw another key"
            )


def prepare(
    tune: Tune, *, scheduler: Any = None, max_memory: int | None = None, worker_wait: float = 30.0
) -> TuneRun:
    """Build the space, draw the training and test sets, check the constraints can be judged."""
    from quad_ctrl.studies.analysis.report import plant_inertia

    tf = tune.file
    space = build_space(tune)
    _refuse_designed_draws(tune, space)
    chunk = tf.search.chunk
    train_sw = _sweep_of(tune, space, derived_seed(tf.seed, 0), tf.draws.n_train, chunk)
    test_sw = _sweep_of(tune, space, derived_seed(tf.seed, 1), tf.draws.n_test, chunk)
    train, test = draw(train_sw), draw(test_sw)
    tried = [scenario_for(train_sw, r) for r in train[:16]]
    unknown = next((t for t in tried if isinstance(t, str) and "unknown key" in t), None)
    if unknown is not None:  # a draw key the scenario schema does not know: the file's error
        raise ConfigError(f"{tune.source}: draws.parameters: {unknown}")
    bad = [t for t in tried if isinstance(t, str)]
    if bad and len(bad) == len(tried):  # e.g. plant.inertia_scale drawn below 0
        raise ConfigError(
            f"{tune.source}: draws.parameters: the first {len(tried)} training draws are all "
            f"invalid at the base scenario's gains (first: {escape_text(bad[0])}); every run "
            "would fail: narrow the distribution"
        )
    notes = []
    if bad:
        notes.append(
            f"{len(bad)} of the first {len(tried)} training draws are invalid at the base "
            f"scenario's gains (first: {escape_text(bad[0])}); such draws count as failed runs"
        )
    nominal = _sweep_of(tune, space, 0, 1, chunk)
    spec = space.base.controller(space.label)
    limit = hinf_limit(tf.constraints, getattr(spec.params, "gamma", None))
    plant_j = plant_inertia(space.base)
    if tf.constraints.max_linear_hinf_norm is not None:
        if limit is None:
            raise ConfigError(
                f"{tune.source}: constraints.max_linear_hinf_norm: 'gamma': controller "
                f"{escape_text(space.label)} ({spec.name}) has no gamma; give a number"
            )
        if tf.constraints.max_linear_hinf_norm == "gamma" and "gamma" in tf.parameters:
            raise ConfigError(
                f"{tune.source}: constraints.max_linear_hinf_norm: 'gamma' is the base "
                "scenario's gamma, but gamma is designed here; give the bound as a number"
            )
        if linear_hinf(spec, plant_j) is None:
            raise ConfigError(
                f"{tune.source}: constraints.max_linear_hinf_norm: controller "
                f"{escape_text(space.label)} ({spec.name}) has no linearisation (built-in laws "
                "hinf, composite, geometric, pid, lqr only)"
            )
    from quad_ctrl import __version__

    # how many generations (and the budget) is not the tune's identity: the seeded search
    # replays any prefix, so --resume with more generations extends a finished tune
    rest = tf.model_dump(mode="json", exclude={"name": True, "search": {"generations", "budget_s"}})
    identity = {
        "tune_file": _digest(rest),
        "base_scenario": _digest(tune.base.raw),
        "quad_ctrl": __version__,
    }
    ev = Evaluator(train_sw, space.label, chunk, scheduler, max_memory, worker_wait)
    return TuneRun(tune, space, train, test, ev, nominal, limit, plant_j, identity, notes)


def search(tr: TuneRun, od: Any, *, resume: bool, progress: bool = True) -> dict[str, Any]:
    """Run (or continue) the search into ``od``; returns the history and timing."""
    tf = tr.tune.file
    digest = _digest(tr.identity)
    prev = od.extra.get("tune")
    if resume and isinstance(prev, dict) and prev.get("hash") != digest:
        changed = [k for k, v in tr.identity.items() if prev.get(k) != v]
        raise ConfigError(
            f"{tr.tune.source}: --resume: {escape_text(od.path)} holds a different tune "
            f"({', '.join(changed) or 'hash differs'} changed); run without --resume to start "
            "over, or choose another --out"
        )
    # this command's generation chunks only: a sweep's .chunks/ in the same folder is not ours
    chunks = [
        k
        for k, e in od.files.items()
        if k.startswith(".chunks/gen-") and e.get("command") == od.command
    ]
    edited = [k for k in chunks if (od.path / k).exists() and not od.still_ours(k)]
    if edited and resume:
        raise ConfigError(
            f"{tr.tune.source}: {escape_text(od.path)}: {escape_text(sorted(edited)[0])} changed "
            "since quad-ctrl wrote it (sha256 differs from the manifest); move it away or "
            "choose another --out"
        )
    # A new search keeps the earlier chunks until it commits: each generation's chunk replaces
    # its own, the commit removes the rest (OutputDir.commit), so an interrupted rerun leaves a
    # finished tune's work for --resume (a chunk is replayed only if its rows are exactly the
    # generation's candidates: _chunk_ok).
    od.prepare_dir(".chunks")
    od.extra["tune"] = {"hash": digest, **tr.identity}
    od.save_manifest()
    if progress:  # after every refusal (file, folder, lock, resume): a refusal is one line
        _header(tr)
    s = make_search(
        tf.search.method, tr.space.initial_unit(), tf.search.sigma, tf.search.population,
        derived_seed(tf.seed, 2),
    )  # fmt: skip
    history: list[Candidate] = []
    gens: list[dict[str, Any]] = []
    t_start = time.perf_counter()
    stopped = "generations"
    resumed = 0
    warned = False
    spent_s = 0.0  # wall time of the generations run here (replayed ones are not charged)
    n = len(tr.train)
    for g in range(tf.search.generations):
        signals.raise_if_requested()
        t0 = time.perf_counter()
        x = s.ask(g)
        units = [np.asarray(u, dtype=np.float64) for u in x]
        keys = [tr.space.scenario_keys(tr.space.values(u)) for u in units]
        params = [{**d, **k} for k in keys for d in tr.train]
        key = gen_key(g)
        table = None
        if resume and "sha256" in od.files.get(key, {}) and od.still_ours(key):
            table = _chunk_ok(od.path / key, tr.space.label, list(range(len(params))), params,
                              EXTRA)  # fmt: skip
        t_batch = 0.0
        if table is not None:
            resumed += 1
        else:
            tb = time.perf_counter()
            table = tr.evaluator.run(params)
            t_batch = time.perf_counter() - tb
            od.declare([key])
            pq.write_table(table, od.stage(key))
            od.commit_one(key)
        rows = table.to_pylist()
        checks = [candidate_check(tr.space, tr.nominal, k) for k in keys]
        per = [rows[i * n : (i + 1) * n] for i in range(len(units))]
        scores = [tr.score_of(r, c) for r, c in zip(per, checks, strict=True)]
        if progress and not warned:
            warned = _warn_fail_value(tf, rows)
        s.tell(x, [sc.score for sc in scores])
        for i, (u, sc, c) in enumerate(zip(units, scores, checks, strict=True)):
            msg = "" if c[0] else str(c[1])
            vals = tuple(tr.space.values(u))
            history.append(Candidate(g, i, tuple(map(float, u)), vals, sc, msg))
        wall = time.perf_counter() - t0
        if t_batch > 0.0:
            spent_s += wall
        best = min(history, key=lambda c: c.score.score)
        feas = sum(sc.feasible for sc in scores) / len(scores)
        steps = tr.space.base.n_steps * len(params)
        gens.append({
            "generation": g,
            "best_score": best.score.score,
            "best_objective": best.score.objective,
            "best_feasible": best.score.feasible,
            "generation_best_objective": min(sc.objective for sc in scores),
            "feasible_share": feas,
            "wall_s": wall,
            "batch_s": t_batch,
            "outside_batch_share": (wall - t_batch) / wall if t_batch > 0 and wall > 0 else None,
            "vehicle_steps_per_s": steps / t_batch if t_batch > 0 else None,
            "resumed": t_batch == 0.0,
        })  # fmt: skip
        if progress:
            rate = gens[-1]["vehicle_steps_per_s"]
            verdict = "feasible" if best.score.feasible else "infeasible"
            print(
                f"quad-ctrl: tune {tf.name}: generation {g + 1}/{tf.search.generations}: best "
                f"objective {best.score.objective:.6g} ({verdict}), "
                f"feasible {feas:.0%} of {len(scores)}, {wall:.1f} s"
                + (f", {rate:.3g} vehicle-steps/s" if rate else " (resumed)"),
                file=sys.stderr,
            )  # fmt: skip
        budget = tf.search.budget_s
        if budget is not None and spent_s >= budget:
            if g + 1 < tf.search.generations:
                stopped = "budget"
            break
    return {
        "history": history,
        "generations": gens,
        "stopped_by": stopped,
        "generations_run": len(gens),
        "generations_resumed": resumed,
        "settings": s.settings(),
        "wall_s": time.perf_counter() - t_start,
    }


def _warn_fail_value(tf: Any, rows: list[dict[str, Any]]) -> bool:
    """Say once when a completed draw's real cost reaches fail_value (a failure looks cheap)."""
    from quad_ctrl.studies.tune.figures import cost_label

    obj = tf.objective
    top = 0.0
    for r in rows:
        m, m2 = r.get(obj.metric), r.get(obj.second_metric) if obj.second_metric else 0.0
        if r.get("termination") == "completed" and m is not None and m2 is not None:
            c = m + obj.second_weight * m2
            top = max(top, c) if math.isfinite(c) else top
    if top < obj.fail_value:
        return False
    print(
        f"quad-ctrl: tune {escape_text(tf.name)}: a completed draw costs {top:.6g} "
        f"({cost_label(tf)}), at least fail_value = {obj.fail_value:g}: a draw that fails is "
        "then no dearer than one that completes; raise objective.fail_value above any real cost",
        file=sys.stderr,
    )
    return True


def _header(tr: TuneRun) -> None:
    """What is about to run, on stderr (and the notes of :func:`prepare`)."""
    tf, name = tr.tune.file, escape_text(tr.tune.file.name)
    print(
        f"quad-ctrl: tune {name}: base scenario {escape_text(tr.tune.base.source)}, controller "
        f"{escape_text(tf.controller)}, {tf.search.method} population {tf.search.population} x "
        f"{tf.draws.n_train} training draws x {tf.search.generations} generations, "
        f"{tf.draws.n_test} held-out test draws",
        file=sys.stderr,
    )
    for note in tr.notes:
        print(f"quad-ctrl: tune {name}: {note}", file=sys.stderr)


def best_scenario_raw(tr: TuneRun, values: tuple[float, ...]) -> dict[str, Any]:
    """The base scenario as written with the tuned gains in the controller's table.

    Named ``<tune name>_best`` (so ``quad-ctrl run best.toml`` writes to its own
    ``runs/<tune name>_best/``, not over the base scenario's runs).
    """
    space = tr.space
    raw = copy.deepcopy(tr.tune.base.raw)
    raw["name"] = f"{tr.tune.file.name[:59]}_best"  # within the scenario name's 64 characters
    table = dict(space.base.raw["controllers"][space.label])
    table.update(space.gains(list(values)))
    raw["controllers"][space.label] = table
    scenario_from_data(copy.deepcopy(raw), "best.toml")  # validates as quad-ctrl run will
    return raw
