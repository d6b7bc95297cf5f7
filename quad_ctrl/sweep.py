"""Monte Carlo and grid sweeps of a base scenario, batched, streamed to parquet, resumable.

A sweep file (``sweeps/*.toml``) names a base scenario, a seed, a run count, the controllers
and the parameters to vary. Every run's parameters are drawn up front from one generator seeded
by the sweep (so chunking, resuming or the thread count never change the table); runs go
through :func:`quad_ctrl.batch.run_many` chunk by chunk, and each finished chunk is written to
``DIR/.chunks/`` (atomically) before the next starts, so memory stays flat and ``--resume``
skips finished chunks.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
import re
import shutil
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from quad_ctrl import signals
from quad_ctrl.batch import run_many
from quad_ctrl.errors import ConfigError, OutputError, ResourceLimitError, escape_text
from quad_ctrl.scenario import (
    Scenario,
    _raise_validation,
    _tuplify,
    load_scenario,
    scenario_from_data,
)

__all__ = ["SweepFile", "load_sweep", "run_sweep"]

#: most runs per controller of one sweep (runs x grid points)
MAX_RUNS = 1_000_000
_MAX_SWEEP_BYTES = 1_000_000
METRICS = ["iae", "ise", "itae", "peak_error", "settling_time", "peak_torque", "control_energy",
           "observer_rms", "l2_ratio", "final_error"]  # fmt: skip


class _Strict(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True, allow_inf_nan=False)


class Parameter(_Strict):
    """One ``[[parameters]]`` entry."""

    key: str = Field(
        min_length=1, max_length=200,
        description="scenario key path (e.g. plant.inertia_scale[2], disturbances[0].scale, "
        "initial.attitude, initial.omega_body[0], rotors.time_constant)",
    )  # fmt: skip
    dist: Literal["uniform", "normal", "loguniform", "choice", "grid", "so3_uniform"] = Field(
        description="distribution"
    )
    low: float | None = Field(default=None, description="uniform/loguniform lower bound")
    high: float | None = Field(default=None, description="uniform/loguniform upper bound")
    mean: float | None = Field(default=None, description="normal mean")
    std: Annotated[float, Field(gt=0)] | None = Field(default=None, description="normal std")
    values: tuple[float, ...] | None = Field(default=None, description="choice/grid values")

    @model_validator(mode="after")
    def _check(self) -> Parameter:
        d = self.dist
        if d == "so3_uniform" and self.key != "initial.attitude":
            raise ValueError("@key: so3_uniform applies to key 'initial.attitude'")
        if self.key == "initial.attitude" and d != "so3_uniform":
            raise ValueError("@dist: initial.attitude takes dist = 'so3_uniform'")
        if d in ("uniform", "loguniform"):
            if self.low is None or self.high is None or not self.low < self.high:
                raise ValueError(f"@low: {d} needs low < high (got {self.low}, {self.high})")
            if d == "loguniform" and self.low <= 0:
                raise ValueError(f"@low: loguniform needs low > 0 (got {self.low})")
        if d == "normal" and (self.mean is None or self.std is None):
            raise ValueError("@mean: normal needs mean and std")
        if d in ("choice", "grid") and not self.values:
            raise ValueError(f"@values: {d} needs a non-empty values list")
        if d == "so3_uniform" and self.key != "initial.attitude":
            raise ValueError("@key: so3_uniform applies to key 'initial.attitude'")
        if self.key == "initial.attitude" and d != "so3_uniform":
            raise ValueError("@dist: initial.attitude takes dist = 'so3_uniform'")
        if not re.fullmatch(r"[A-Za-z_][\w]*(\[\d+\])?(\.[A-Za-z_]\w*(\[\d+\])?)*", self.key):
            raise ValueError(f"@key: not a key path: {self.key!r}")
        return self


class Success(_Strict):
    """``[success]``: what counts as a successful run."""

    rule: Literal["settled", "completed"] = Field(
        default="settled", description="'settled': completed and final error inside the band"
    )
    band: Annotated[float, Field(gt=0)] | None = Field(
        default=None, description="band [rad] (default: the base scenario's settling band)"
    )


class SweepFile(_Strict):
    """A sweep file."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]{1,64}$", description="sweep name")
    base: str = Field(min_length=1, description="base scenario: a shipped name or a path")
    seed: int = Field(ge=0, le=2**63 - 1, description="seed of the parameter draws")
    runs: Annotated[int, Field(ge=1, le=1_000_000)] = Field(
        description="random draws (per grid point when grid parameters are given)"
    )
    controllers: tuple[str, ...] | None = Field(default=None, description="labels (default: all)")
    chunk: Annotated[int, Field(ge=1, le=4096)] = Field(default=256, description="runs per batch")
    duration: Annotated[float, Field(gt=0, le=1e5)] | None = Field(
        default=None, description="override the base scenario's duration [s] (at most 1e5)"
    )
    success: Success = Success()
    parameters: tuple[Parameter, ...] = Field(default=(), description="[[parameters]]")


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: its file, base scenario and source path."""

    file: SweepFile
    base: Scenario
    source: str


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file (ConfigError on any problem)."""
    from quad_ctrl.paths import shipped_scenarios
    from quad_ctrl.resources import read_regular

    p = Path(path)
    src = escape_text(path)
    blob = read_regular(p, "sweep file", _MAX_SWEEP_BYTES)  # regular files only (no FIFO)
    try:
        text = blob.decode("utf-8")
        raw = tomllib.loads(text)
    except UnicodeDecodeError:
        raise ConfigError(f"{src}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{src}: TOML syntax error: {exc}") from None
    except (RecursionError, ValueError) as exc:
        raise ConfigError(f"{src}: TOML rejected: {exc}") from None
    data = _tuplify(raw)
    try:
        sf = SweepFile.model_validate(data)
    except ValidationError as exc:
        _raise_validation(exc, src, text, data=data)
        raise
    base_path = (p.parent / sf.base) if (p.parent / sf.base).is_file() else None
    if base_path is None:
        shipped = shipped_scenarios()
        if sf.base not in shipped:
            raise ConfigError(
                f"{src}: base: scenario {sf.base!r} not found (shipped: {', '.join(shipped)})"
            )
        base_path = shipped[sf.base]
    base = load_scenario(base_path)
    for lab in sf.controllers or ():
        base.controller(lab)
    total = total_runs(sf)  # counted from the grid sizes, before anything is materialised
    if total > MAX_RUNS:
        grids = [len(q.values or ()) for q in sf.parameters if q.dist == "grid"]
        raise ResourceLimitError(
            f"{src}: runs x grid points = {sf.runs} x {' x '.join(map(str, grids))} = "
            f"{total:.3g} runs, over the cap of {MAX_RUNS:.0e} runs per controller"
        )
    sweep = Sweep(sf, base, src)
    # a parameter key the scenario schema does not know is a sweep-file error, not a failed run
    sample = draw(sweep, limit=16)
    tried = [scenario_for(sweep, row) for row in sample]
    first = tried[0]
    if isinstance(first, str) and "unknown key" in first:
        raise ConfigError(f"{src}: parameters: {first}")
    if all(isinstance(t, str) for t in tried):
        raise ConfigError(
            f"{src}: every one of the first {len(tried)} runs has invalid parameters, e.g. "
            f"{tried[0]}"
        )
    from quad_ctrl.resources import check_model

    check_model(base if sf.duration is None else _with_duration(base, sf.duration, src))
    return sweep


def _with_duration(base: Scenario, duration: float, src: str) -> Scenario:
    raw = copy.deepcopy(base.raw)
    raw["duration"] = duration
    return scenario_from_data(raw, f"{src}[duration]")


def total_runs(sf: SweepFile) -> int:
    """Runs per controller: ``runs`` times the product of the grid sizes (no materialising)."""
    return sf.runs * math.prod(len(q.values or ()) for q in sf.parameters if q.dist == "grid")


_PART = re.compile(r"([A-Za-z_]\w*)(?:\[(\d+)\])?")


def _apply(raw: dict[str, Any], key: str, value: Any, *, src: str = "") -> None:
    """Set ``key`` (dotted path with [i] items) in the raw scenario dict."""
    parts = key.split(".")
    node: Any = raw
    for n, part in enumerate(parts):
        m = _PART.fullmatch(part)
        assert m is not None
        name, idx = m.group(1), m.group(2)
        last = n == len(parts) - 1
        if name == "scale" and last and isinstance(node, dict):  # disturbances[i].scale
            for field in ("amplitude", "value", "std", "impulse", "offset", "speed"):
                if field in node:
                    v = node[field]
                    node[field] = [x * value for x in v] if isinstance(v, list) else v * value
            return
        if not isinstance(node, dict):
            raise ConfigError(f"{src}: parameters: key {key!r}: {part!r} is not inside a table")
        if last and idx is None:
            node[name] = value
            return
        if name not in node:  # a missing optional table or vector: create it (validation judges)
            node[name] = [0.0, 0.0, 0.0] if idx is not None else {}
        if idx is not None:
            seq = node[name]
            if isinstance(seq, (int, float)) and last:  # scalar to expand, e.g. inertia_scale
                seq = node[name] = [float(seq)] * 3
            if not isinstance(seq, list) or int(idx) >= len(seq):
                raise ConfigError(f"{src}: parameters: key {key!r}: no item {idx} in {name!r}")
            if last:
                seq[int(idx)] = value
                return
            node = seq[int(idx)]
        else:
            node = node[name]


def draw(sweep: Sweep, limit: int | None = None) -> list[dict[str, float]]:
    """Every run's parameter values (in run order), from the sweep's seed.

    ``limit`` stops after that many runs (the first ones of the full draw).
    """
    sf = sweep.file
    rng = np.random.default_rng(sf.seed)
    grids = [p for p in sf.parameters if p.dist == "grid"]
    points = itertools.product(*[p.values or () for p in grids]) if grids else iter([()])
    out: list[dict[str, float]] = []
    for point in points:
        for _ in range(sf.runs):
            if limit is not None and len(out) >= limit:
                return out
            row: dict[str, float] = {p.key: float(v) for p, v in zip(grids, point, strict=True)}
            for p in sf.parameters:
                if p.dist == "uniform":
                    row[p.key] = float(rng.uniform(p.low, p.high))
                elif p.dist == "loguniform":
                    row[p.key] = float(np.exp(rng.uniform(np.log(p.low), np.log(p.high))))
                elif p.dist == "normal":
                    row[p.key] = float(rng.normal(p.mean, p.std))
                elif p.dist == "choice":
                    row[p.key] = float(rng.choice(np.asarray(p.values)))
                elif p.dist == "so3_uniform":
                    rot = Rotation.random(random_state=np.random.default_rng(rng.integers(2**63)))
                    yaw, pitch, roll = rot.as_euler("ZYX")
                    row["initial.yaw"], row["initial.pitch"] = float(yaw), float(pitch)
                    row["initial.roll"] = float(roll)
            out.append(row)
    return out


def scenario_for(sweep: Sweep, params: dict[str, float]) -> Scenario | str:
    """The base scenario with ``params`` applied, or the validation message if they are invalid."""
    raw = copy.deepcopy(sweep.base.raw)
    if sweep.file.duration is not None:
        raw["duration"] = sweep.file.duration
    if any(k.startswith("initial.omega_body") for k in params):
        raw.setdefault("initial", {}).pop("euler_rates_zyx", None)  # the sweep sets the body rate
    for key, value in params.items():
        if key.startswith("initial.") and key[8:] in ("yaw", "pitch", "roll"):
            continue
        _apply(raw, key, value, src=sweep.source)
    if "initial.yaw" in params:
        raw.setdefault("initial", {})["euler_zyx"] = [
            params["initial.yaw"],
            params["initial.pitch"],
            params["initial.roll"],
        ]
    try:
        return scenario_from_data(raw, f"{sweep.source}[run]")
    except ConfigError as exc:
        return str(exc).split(": ", 1)[-1]


def _success(rule: str, band: float, row: dict[str, Any]) -> bool:
    ok = row["termination"] == "completed"
    if rule == "settled":
        fe = row.get("final_error")
        ok = ok and fe is not None and math.isfinite(fe) and fe <= band
    return bool(ok)


def sweep_identity(sweep: Sweep) -> dict[str, Any]:
    """What a sweep folder's rows depend on, part by part (recorded in its manifest).

    ``sweep_file`` hashes the sweep file's parsed content besides the parts listed on their
    own (parameters, success rule, duration); ``base_scenario`` the base scenario's parsed data.
    """
    from quad_ctrl import __version__

    sf = sweep.file
    rest = sf.model_dump(mode="json", exclude={"seed", "runs", "chunk", "controllers", "name"})
    labels = list(sf.controllers or [c.label for c in sweep.base.controllers])
    return {
        "sweep_file": _digest(rest),
        "base_scenario": _digest(sweep.base.raw),
        "seed": sf.seed,
        "runs": sf.runs,
        "chunk": sf.chunk,
        "controllers": labels,
        "quad_ctrl": __version__,
    }


def _digest(data: Any) -> str:
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _sweep_jobs(sweep: Sweep, n: int) -> list[tuple[str, int]]:
    labels = list(sweep.file.controllers or [c.label for c in sweep.base.controllers])
    return [(lab, c0) for lab in labels for c0 in range(0, n, sweep.file.chunk)]


def _chunk_key(label: str, c0: int) -> str:
    return f".chunks/{_chunk_name(label, c0)}"


def _chunk_ok(
    path: Path, label: str, idxs: list[int], params: list[dict[str, float]]
) -> pa.Table | None:
    """The chunk's table if it is readable and holds exactly the expected rows, else None."""
    if not path.is_file() or path.is_symlink():
        return None
    keys = sorted({k for i in idxs for k in params[i]})
    try:
        t = pq.read_table(path)
    except (pa.ArrowException, OSError, ValueError):
        return None
    if not t.schema.equals(_schema(keys)) or t.num_rows != len(idxs):
        return None
    d = t.select(["run", "controller", *[f"param:{k}" for k in keys]]).to_pydict()
    if d["run"] != idxs or any(c != label for c in d["controller"]):
        return None
    for k in keys:
        if d[f"param:{k}"] != [params[i].get(k) for i in idxs]:
            return None
    return t


def run_sweep(
    sweep: Sweep, out: Any, *, resume: bool = False, progress: bool = True, nthread: int = 0,
    scheduler: Any = None,
) -> dict[str, Any]:  # fmt: skip
    """Run (or finish) the sweep into the folder's ``.chunks``; returns timing information.

    Args:
        sweep: the sweep.
        out: an :class:`quad_ctrl.outputs.OutputDir` (the caller commits it) or a folder path
            (opened, locked and committed here).
        resume: keep every finished chunk that verifies (readable, expected rows, schema and
            parameters); a folder written by a different sweep is refused (ConfigError naming
            what changed). Without it, the folder's earlier chunks are removed first.
        progress: show a progress bar.
        nthread: MuJoCo threads per batch (0: one).
        scheduler: a Dask client, or None to run in this process.
    """
    from quad_ctrl.outputs import OutputDir

    if isinstance(out, OutputDir):
        return _run_sweep(sweep, out, resume, progress, nthread, scheduler)
    with OutputDir(out, resume=resume, command="sweep") as od:
        info = _run_sweep(sweep, od, resume, progress, nthread, scheduler)
        n = total_runs(sweep.file)
        od.commit(keep=[_chunk_key(lab, c0) for lab, c0 in _sweep_jobs(sweep, n)])
    return info


def _run_sweep(
    sweep: Sweep, od: Any, resume: bool, progress: bool, nthread: int, scheduler: Any
) -> dict[str, Any]:
    sf = sweep.file
    params = draw(sweep)
    n = len(params)
    band = sf.success.band or sweep.base.file.metrics.settling_band
    parts = sweep_identity(sweep)
    digest = _digest(parts)
    prev = od.extra.get("sweep")
    if resume and isinstance(prev, dict) and prev.get("hash") != digest:
        changed = [
            f"{k} {prev.get(k)!r} -> {v!r}" if k not in ("sweep_file", "base_scenario")
            else f"{k} (content changed)"
            for k, v in parts.items()
            if prev.get(k) != v
        ]  # fmt: skip
        raise ConfigError(
            f"{sweep.source}: --resume: {escape_text(od.path)} holds a different sweep "
            f"({'; '.join(changed) or 'hash differs'}); run without --resume to start over, "
            "or choose another --out"
        )
    if not resume or not isinstance(prev, dict):
        for key in [k for k in od.files if k.startswith(".chunks/")]:
            target = od.path / key
            if target.is_file() and not target.is_symlink() and od._inside(target):
                target.unlink()  # our own chunk of an earlier sweep (the manifest says so)
            del od.files[key]
    od.prepare_dir(".chunks")
    od.extra["sweep"] = {"hash": digest, **parts}
    jobs = _sweep_jobs(sweep, n)
    od.declare([_chunk_key(lab, c0) for lab, c0 in jobs])
    todo = []
    for lab, c0 in jobs:
        idxs = list(range(c0, min(n, c0 + sf.chunk)))
        if not resume or _chunk_ok(od.path / _chunk_key(lab, c0), lab, idxs, params) is None:
            todo.append((lab, c0))
    t0 = time.perf_counter()
    steps = 0
    total = len({lab for lab, _ in jobs}) * n
    done = sum(min(sf.chunk, n - c0) for lab, c0 in jobs if (lab, c0) not in todo)
    bar = tqdm(total=total, initial=done, desc=f"sweep {sf.name}", unit="run",
               disable=None if progress else True, smoothing=0.1)  # fmt: skip

    def save(lab: str, c0: int, table: pa.Table) -> None:
        key = _chunk_key(lab, c0)
        pq.write_table(table, od.stage(key))
        od.commit_one(key, record=False)  # listed (declared) before; renamed into place now
        bar.update(table.num_rows)

    try:
        if scheduler is None:
            for lab, c0 in todo:
                signals.raise_if_requested()
                idxs = list(range(c0, min(n, c0 + sf.chunk)))
                save(lab, c0, _run_chunk(sweep, lab, idxs, params, band, nthread))
                steps += sweep.base.n_steps * len(idxs)
        else:
            from distributed import as_completed

            futures = {}
            for lab, c0 in todo:
                idxs = list(range(c0, min(n, c0 + sf.chunk)))
                fut = scheduler.submit(_run_chunk, sweep, lab, idxs, params, band, 1, pure=False)
                futures[fut] = (lab, c0, len(idxs))
            for fut in as_completed(futures):
                signals.raise_if_requested()
                lab, c0, k = futures[fut]
                save(lab, c0, fut.result())
                steps += sweep.base.n_steps * k
        signals.raise_if_requested()
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    return {
        "wall_s": wall,
        "vehicle_steps": steps,
        "chunks_run": len(todo),
        "chunks_total": len(jobs),
    }


def _chunk_name(label: str, c0: int) -> str:
    return f"chunk-{label}-{c0:08d}.parquet"


def _model_swept(sweep: Sweep) -> bool:
    """Whether a swept key changes the compiled model (then each run's model is compiled)."""
    model_tables = ("plant.", "physics.", "rotors.", "sensors.", "vehicle.")
    return any(p.key.startswith(model_tables) for p in sweep.file.parameters)


def _run_chunk(
    sweep: Sweep,
    label: str,
    idxs: list[int],
    params: list[dict[str, float]],
    band: float,
    nthread: int,
) -> pa.Table:
    scenarios: list[Scenario] = []
    valid: list[int] = []
    invalid: dict[int, str] = {}
    compile_each = _model_swept(sweep)
    for i in idxs:
        sc = scenario_for(sweep, params[i])
        if not isinstance(sc, str) and compile_each:
            from quad_ctrl.resources import check_model

            try:
                check_model(sc)  # MuJoCo's compiler refuses it: an invalid run, not a crash
            except ConfigError as exc:
                sc = str(exc).split(": ", 1)[-1]
        if isinstance(sc, str):
            invalid[i] = sc
        else:
            scenarios.append(sc)
            valid.append(i)
    res = (
        dict(
            zip(
                valid,
                run_many(scenarios, label, nthread=nthread, poll=signals.raise_if_requested),
                strict=True,
            )
        )
        if scenarios
        else {}
    )
    rows = []
    keys = sorted({k for i in idxs for k in params[i]})
    for i in idxs:
        row: dict[str, Any] = {"run": i, "controller": label}
        for k in keys:
            row[f"param:{k}"] = params[i].get(k)
        if i in res:
            r = res[i]
            for m in METRICS:
                row[m] = r.get(m)
            row["termination"] = r["termination"]
            row["termination_time"] = r["termination_time"]
            row["message"] = ""
        else:
            for m in METRICS:
                row[m] = None
            row["termination"] = "invalid_parameters"
            row["termination_time"] = None
            row["message"] = invalid[i]
        row["success"] = _success(sweep.file.success.rule, band, row)
        rows.append(row)
    return pa.Table.from_pylist(rows, schema=_schema(keys))


def _schema(keys: list[str]) -> pa.Schema:
    fields = [pa.field("run", pa.int64()), pa.field("controller", pa.string())]
    fields += [pa.field(f"param:{k}", pa.float64()) for k in keys]
    fields += [pa.field(m, pa.float64()) for m in METRICS]
    fields += [pa.field("termination", pa.string()), pa.field("termination_time", pa.float64()),
               pa.field("message", pa.string()), pa.field("success", pa.bool_())]  # fmt: skip
    return pa.schema(fields)


def collect(sweep: Sweep, out: Any, *, csv: bool) -> tuple[list[str], dict[str, Any]]:
    """Stage runs.parquet (and runs.csv) from the chunks; per-controller summary statistics.

    Reads exactly the sweep's chunks, in run order, each verified: the table has exactly
    runs x controllers rows, every (run, controller) once.

    Args:
        sweep: the sweep.
        out: the folder's :class:`quad_ctrl.outputs.OutputDir` (the caller commits), or a path
            (opened and committed here).
        csv: also write runs.csv.

    Raises:
        OutputError: a chunk is missing or damaged (``--resume`` redoes it).
    """
    from quad_ctrl.outputs import OutputDir

    if not isinstance(out, OutputDir):
        with OutputDir(out, resume=True, command="sweep") as od:
            res = collect(sweep, od, csv=csv)
            jobs = _sweep_jobs(sweep, total_runs(sweep.file))
            od.commit(keep=[_chunk_key(lab, c0) for lab, c0 in jobs])
        return res
    import pyarrow.csv as pacsv

    params = draw(sweep)
    n = len(params)
    labels = list(sweep.file.controllers or [c.label for c in sweep.base.controllers])
    tmp = out.stage("runs.parquet")
    tmp_csv = out.stage("runs.csv") if csv else None
    writer = None
    csv_writer = None
    stats: dict[str, dict[str, list[float]]] = {}
    succ: dict[str, list[bool]] = {}
    seen: set[tuple[int, str]] = set()
    valid: dict[str, int] = {}
    first_invalid: dict[str, str] = {}
    rows = 0
    try:
        for lab, c0 in _sweep_jobs(sweep, n):
            signals.raise_if_requested()
            idxs = list(range(c0, min(n, c0 + sweep.file.chunk)))
            t = _chunk_ok(out.path / _chunk_key(lab, c0), lab, idxs, params)
            if t is None:
                raise OutputError(
                    f"{escape_text(out.path)}: chunk {_chunk_name(lab, c0)} is missing or "
                    "damaged; run the sweep again with --resume"
                )
            if writer is None:
                writer = pq.ParquetWriter(tmp, t.schema)
                if tmp_csv is not None:
                    csv_writer = pacsv.CSVWriter(tmp_csv, t.schema)
            writer.write_table(t)
            if csv_writer is not None:
                csv_writer.write_table(t)
            d = t.to_pydict()
            for k in range(t.num_rows):
                seen.add((d["run"][k], lab))
                succ.setdefault(lab, []).append(bool(d["success"][k]))
                if d["termination"][k] != "invalid_parameters":
                    valid[lab] = valid.get(lab, 0) + 1
                else:
                    first_invalid.setdefault(lab, d["message"][k])
                for m in METRICS:
                    v = d[m][k]
                    if v is not None and math.isfinite(v):
                        stats.setdefault(lab, {}).setdefault(m, []).append(v)
            rows += t.num_rows
    finally:
        if writer is not None:
            writer.close()
        if csv_writer is not None:
            csv_writer.close()
    if rows != n * len(labels) or len(seen) != rows:
        raise OutputError(
            f"{escape_text(out.path)}: the chunks hold {rows} rows ({len(seen)} distinct), "
            f"not runs x controllers = {n} x {len(labels)}; run again with --resume"
        )
    written = ["runs.parquet", *(["runs.csv"] if csv else [])]
    summary = {}
    for lab in labels:
        s = succ.get(lab, [])
        summary[lab] = {
            "runs": len(s),
            "valid_runs": valid.get(lab, 0),
            "first_invalid": first_invalid.get(lab),
            "success_rate": float(np.mean(s)) if s else None,
            "quantiles": {
                m: {str(q): float(np.quantile(v, q)) for q in (0.05, 0.25, 0.5, 0.75, 0.95)}
                for m, v in stats.get(lab, {}).items()
            },
        }
    return written, summary


def stage_figures(sweep: Sweep, out: Any) -> list[str]:
    """Draw :func:`figures` into a staging folder and stage them as ``figures/*.png``.

    The figures are renamed into place by the caller's commit, so an interrupt never leaves a
    half-written figure under its final name. Needs runs.parquet staged (:func:`collect`).
    """
    tmpdir = out.stage_dir()
    src = out.stage("runs.parquet")
    try:
        os.link(src, tmpdir / "runs.parquet")
    except OSError:
        shutil.copyfile(src, tmpdir / "runs.parquet")
    names = figures(tmpdir, sweep)
    return out.adopt_dir(tmpdir, names)


def figures(out_dir: Path, sweep: Sweep) -> list[str]:
    """Success rate against each swept parameter, metric distributions per controller.

    Follows :mod:`quad_ctrl.figstyle`: one line style per controller, units on every axis (read
    from the scenario schema), readable names (``success_vs_disturbance0_rate.png``) and
    histograms on bins shared by all controllers (values beyond the pooled 1st-99th percentiles
    are counted in the end bins, and the legend says how many).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from quad_ctrl import figstyle

    t = pq.read_table(out_dir / "runs.parquet").to_pydict()
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    labels = list(dict.fromkeys(t["controller"]))
    ctrl = np.array(t["controller"])
    success = np.array(t["success"], dtype=float)
    written = []
    for col in [c for c in t if c.startswith("param:")]:
        x = np.array([np.nan if v is None else v for v in t[col]], dtype=float)
        fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
        edges = (
            np.quantile(x[np.isfinite(x)], np.linspace(0, 1, 11))
            if np.isfinite(x).any()
            else [0, 1]
        )
        curves = {}
        for k, lab in enumerate(labels):
            sel = ctrl == lab
            centers, rates = [], []
            for a, b in itertools.pairwise(edges):
                m = sel & (x >= a) & (x <= b)
                if m.any():
                    centers.append(0.5 * (a + b))
                    rates.append(success[m].mean())
            ax.plot(centers, rates, label=lab, **figstyle.controller_style(k))
            curves[lab] = (np.array(centers), np.array(rates))
        key = col[6:]
        unit = figstyle.key_unit(key, sweep.base) or "unit not documented"
        ax.set_xlabel(f"{key} [{unit}] (bins of equal run count)")
        ax.set_ylabel("success rate [-]")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(True, alpha=0.3)
        figstyle.note_equal_curves(ax, curves, fontsize=8)
        ax.set_title(f"{sweep.file.name}: success against {key}")
        figstyle.check_units(fig)
        name = f"success_vs_{figstyle.slug(key)}.png"
        fig.savefig(fig_dir / name, dpi=100)
        plt.close(fig)
        written.append(f"figures/{name}")
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), layout="constrained")
    for ax, m, unit in zip(
        axes, ["iae", "peak_error", "final_error"], ["rad s", "rad", "rad"], strict=True
    ):
        per_lab = {
            lab: np.array(
                [np.nan if v is None else v for v, c in zip(t[m], t["controller"], strict=True)
                 if c == lab],
                dtype=float,
            )
            for lab in labels
        }  # fmt: skip
        bins, _, _ = figstyle.shared_bin_edges([v[np.isfinite(v)] for v in per_lab.values()])
        for k, (lab, v) in enumerate(per_lab.items()):
            ok = v[np.isfinite(v)]
            below, above = int((ok < bins[0]).sum()), int((ok > bins[-1]).sum())
            counts, _ = np.histogram(np.clip(ok, bins[0], bins[-1]), bins=bins)
            style = figstyle.controller_style(k)
            notes = [f"{n} {side} counted in the {end} bin"
                     for n, side, end in ((below, f"< {bins[0]:.3g}", "first"),
                                          (above, f"> {bins[-1]:.3g}", "last")) if n]  # fmt: skip
            if v.size - ok.size:
                notes.append(f"{v.size - ok.size} without a value")
            ax.stairs(counts, bins, label=f"{lab}" + (f" ({'; '.join(notes)})" if notes else ""),
                      color=style["color"], linestyle=style["linestyle"],
                      linewidth=style["linewidth"], zorder=style["zorder"])  # fmt: skip
        ax.set_xlabel(f"{m} [{unit}]")
        ax.set_ylabel("runs [-]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{sweep.file.name}: metric distributions (bins shared by the controllers)")
    figstyle.check_units(fig)
    fig.savefig(fig_dir / "metrics.png", dpi=100)
    plt.close(fig)
    written.append("figures/metrics.png")
    return written


#: seconds allowed to reach a scheduler and read its identity (a hard limit)
SCHEDULER_TIMEOUT_S = 10.0
_ADDRESS = re.compile(r"^(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]{1,253}):(\d{1,5})$")


def require_cluster(address: str) -> tuple[str, str, int] | None:
    """Check a ``--scheduler`` address before anything is made; ConfigError (exit 2) if bad.

    Accepted: ``local``, ``tcp://host:port`` and ``tls://host:port`` (port 1-65535).
    Needs Dask's ``distributed`` (the extra ``cluster``). Returns (scheme, host, port), or None
    for ``local``.
    """
    shown = escape_text(address)
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ConfigError(
            f"--scheduler {shown}: needs Dask's distributed: pip install 'quad-ctrl[cluster]'"
        ) from None
    if address == "local":
        return None
    m = _ADDRESS.fullmatch(address)
    if m is None or not 1 <= int(m.group(3)) <= 65535:
        raise ConfigError(
            f"--scheduler {shown}: expected 'local', tcp://HOST:PORT or tls://HOST:PORT"
        )
    return m.group(1), m.group(2).strip("[]"), int(m.group(3))


def _probe_scheduler(address: str, timeout: float, security: Any = None) -> None:
    """Connect with a hard timeout and ask the endpoint who it is; ConfigError unless Dask's."""
    import asyncio

    from distributed.comm import connect

    async def ask() -> Any:
        kwargs = security.get_connection_args("client") if security is not None else {}
        comm = await connect(address, timeout=timeout, **kwargs)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    async def bounded() -> Any:
        return await asyncio.wait_for(ask(), timeout)

    shown = escape_text(address)
    try:
        reply = asyncio.run(bounded())
    except TimeoutError:
        raise ConfigError(
            f"--scheduler {shown}: cannot connect: no Dask scheduler answered within {timeout:g} s"
        ) from None
    except Exception as exc:  # refused, reset, garbage instead of Dask's protocol, TLS errors
        detail = escape_text(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        raise ConfigError(
            f"--scheduler {shown}: cannot connect (not a reachable Dask scheduler): {detail}"
        ) from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise ConfigError(
            f"--scheduler {shown}: cannot connect: the endpoint is not a Dask scheduler"
        )


def open_scheduler(address: str) -> tuple[Any, Any]:
    """A Dask client and the cluster it started (or None).

    ``local`` starts a cluster on the loopback interface only (its dashboard too); anything else
    is the address of an existing scheduler.

    Raises:
        ConfigError: Dask's ``distributed`` is not installed (it is the extra ``cluster``), or
            the scheduler cannot be reached.
    """
    require_cluster(address)
    from distributed import Client, LocalCluster

    if address == "local":
        cluster = LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address="127.0.0.1:0", silence_logs=40,
        )  # fmt: skip
        return Client(cluster), cluster
    security = None
    if address.startswith("tls://"):
        from distributed.security import Security

        security = Security()  # certificates from the Dask configuration (distributed.comm.tls)
        if not security.tls_client_cert and not security.tls_ca_file:
            raise ConfigError(
                f"--scheduler {escape_text(address)}: tls:// needs TLS certificates in the Dask "
                "configuration (distributed.comm.tls.ca-file, .client.cert, .client.key)"
            )
    parsed = require_cluster(address)
    assert parsed is not None
    import socket

    try:  # a closed port fails at once, before Dask's own retries
        socket.create_connection(parsed[1:], timeout=SCHEDULER_TIMEOUT_S).close()
    except OSError as exc:
        raise ConfigError(
            f"--scheduler {escape_text(address)}: cannot connect: "
            f"{escape_text(exc.strerror or exc)}"
        ) from None
    _probe_scheduler(address, SCHEDULER_TIMEOUT_S, security)
    try:
        return Client(address, timeout=SCHEDULER_TIMEOUT_S, security=security), None
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ConfigError(
            f"--scheduler {escape_text(address)}: cannot connect: {escape_text(exc)}"
        ) from None
