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
import itertools
import math
import os
import re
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

from quad_ctrl.batch import run_many
from quad_ctrl.errors import ConfigError
from quad_ctrl.scenario import (
    Scenario,
    _raise_validation,
    _tuplify,
    load_scenario,
    scenario_from_data,
)

__all__ = ["SweepFile", "load_sweep", "run_sweep"]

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
    duration: Annotated[float, Field(gt=0)] | None = Field(
        default=None, description="override the base scenario's duration [s]"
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

    p = Path(path)
    src = str(path)
    if not p.is_file():
        raise ConfigError(
            f"{src}: sweep file not found" if not p.exists() else f"{src}: not a file"
        )
    try:
        text = p.read_bytes().decode("utf-8")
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
    sweep = Sweep(sf, base, src)
    # a parameter key the scenario schema does not know is a sweep-file error, not a failed run
    first = scenario_for(sweep, draw(sweep)[0])
    if isinstance(first, str) and "unknown key" in first:
        raise ConfigError(f"{src}: parameters: {first}")
    return sweep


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


def draw(sweep: Sweep) -> list[dict[str, float]]:
    """Every run's parameter values (in run order), from the sweep's seed."""
    sf = sweep.file
    rng = np.random.default_rng(sf.seed)
    grids = [p for p in sf.parameters if p.dist == "grid"]
    points = list(itertools.product(*[p.values or () for p in grids])) if grids else [()]
    out = []
    for point in points:
        for _ in range(sf.runs):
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


def run_sweep(
    sweep: Sweep, out_dir: Path, *, resume: bool = False, progress: bool = True, nthread: int = 0,
    scheduler: Any = None,
) -> dict[str, Any]:  # fmt: skip
    """Run (or finish) the sweep into ``out_dir/.chunks``; returns timing information."""
    sf = sweep.file
    labels = list(sf.controllers or [c.label for c in sweep.base.controllers])
    params = draw(sweep)
    n = len(params)
    band = sf.success.band or sweep.base.file.metrics.settling_band
    chunks_dir = out_dir / ".chunks"
    chunks_dir.mkdir(parents=True, exist_ok=True)
    if not resume:
        for old in chunks_dir.glob("*.parquet"):
            old.unlink()
    jobs = [(lab, c0) for lab in labels for c0 in range(0, n, sf.chunk)]
    todo = [j for j in jobs if not (chunks_dir / _chunk_name(*j)).exists()]
    t0 = time.perf_counter()
    steps = 0
    total = len(labels) * n
    done = sum(min(sf.chunk, n - c0) for lab, c0 in jobs if (lab, c0) not in todo)
    bar = tqdm(total=total, initial=done, desc=f"sweep {sf.name}", unit="run",
               disable=None if progress else True, smoothing=0.1)  # fmt: skip

    def save(lab: str, c0: int, table: pa.Table) -> None:
        tmp = chunks_dir / f".{_chunk_name(lab, c0)}.{os.getpid()}.partial"
        pq.write_table(table, tmp)
        os.replace(tmp, chunks_dir / _chunk_name(lab, c0))
        bar.update(table.num_rows)

    if scheduler is None:
        for lab, c0 in todo:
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
            lab, c0, k = futures[fut]
            save(lab, c0, fut.result())
            steps += sweep.base.n_steps * k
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
    for i in idxs:
        sc = scenario_for(sweep, params[i])
        if isinstance(sc, str):
            invalid[i] = sc
        else:
            scenarios.append(sc)
            valid.append(i)
    res = (
        dict(zip(valid, run_many(scenarios, label, nthread=nthread), strict=True))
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


def collect(sweep: Sweep, out_dir: Path, *, csv: bool) -> tuple[list[str], dict[str, Any]]:
    """Stream the chunks into runs.parquet (and runs.csv); per-controller summary statistics."""
    import pyarrow.csv as pacsv

    chunks = sorted((out_dir / ".chunks").glob("chunk-*.parquet"))
    labels = list(sweep.file.controllers or [c.label for c in sweep.base.controllers])
    order = {lab: k for k, lab in enumerate(labels)}
    chunks.sort(key=lambda p: (order.get(p.stem.split("-")[1], 99), p.name))
    tmp = out_dir / f".runs.{os.getpid()}.partial.parquet"
    writer = None
    csv_writer = None
    tmp_csv = out_dir / f".runs.{os.getpid()}.partial.csv"
    stats: dict[str, dict[str, list[float]]] = {}
    succ: dict[str, list[bool]] = {}
    try:
        for c in chunks:
            t = pq.read_table(c)
            if writer is None:
                writer = pq.ParquetWriter(tmp, t.schema)
                if csv:
                    csv_writer = pacsv.CSVWriter(tmp_csv, t.schema)
            writer.write_table(t)
            if csv_writer is not None:
                csv_writer.write_table(t)
            d = t.to_pydict()
            for k in range(t.num_rows):
                lab = d["controller"][k]
                succ.setdefault(lab, []).append(bool(d["success"][k]))
                for m in METRICS:
                    v = d[m][k]
                    if v is not None and math.isfinite(v):
                        stats.setdefault(lab, {}).setdefault(m, []).append(v)
    finally:
        if writer is not None:
            writer.close()
        if csv_writer is not None:
            csv_writer.close()
    written = []
    if writer is not None:
        os.replace(tmp, out_dir / "runs.parquet")
        written.append("runs.parquet")
        if csv:
            os.replace(tmp_csv, out_dir / "runs.csv")
            written.append("runs.csv")
    summary = {}
    for lab in labels:
        s = succ.get(lab, [])
        summary[lab] = {
            "runs": len(s),
            "success_rate": float(np.mean(s)) if s else None,
            "quantiles": {
                m: {str(q): float(np.quantile(v, q)) for q in (0.05, 0.25, 0.5, 0.75, 0.95)}
                for m, v in stats.get(lab, {}).items()
            },
        }
    return written, summary


def figures(out_dir: Path, sweep: Sweep) -> list[str]:
    """Success rate against each swept parameter, metric distributions per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = pq.read_table(out_dir / "runs.parquet").to_pydict()
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    labels = list(dict.fromkeys(t["controller"]))
    ctrl = np.array(t["controller"])
    success = np.array(t["success"], dtype=float)
    written = []
    for col in [c for c in t if c.startswith("param:")]:
        x = np.array([np.nan if v is None else v for v in t[col]], dtype=float)
        fig, ax = plt.subplots(figsize=(7, 4))
        edges = (
            np.quantile(x[np.isfinite(x)], np.linspace(0, 1, 11))
            if np.isfinite(x).any()
            else [0, 1]
        )
        for lab in labels:
            sel = ctrl == lab
            centers, rates = [], []
            for a, b in itertools.pairwise(edges):
                m = sel & (x >= a) & (x <= b)
                if m.any():
                    centers.append(0.5 * (a + b))
                    rates.append(success[m].mean())
            ax.plot(centers, rates, marker="o", label=lab)
        key = col[6:]
        ax.set_xlabel(key)
        ax.set_ylabel("success rate [-]")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(True, alpha=0.3)
        ax.legend()
        ax.set_title(f"{sweep.file.name}: success against {key}")
        name = "success_" + re.sub(r"[^A-Za-z0-9_.-]", "_", key) + ".png"
        fig.tight_layout()
        fig.savefig(fig_dir / name, dpi=100)
        plt.close(fig)
        written.append(f"figures/{name}")
    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    for ax, m, unit in zip(
        axes, ["iae", "peak_error", "final_error"], ["rad s", "rad", "rad"], strict=True
    ):
        for lab in labels:
            v = np.array(
                [
                    np.nan if x is None else x
                    for x, c in zip(t[m], t["controller"], strict=True)
                    if c == lab
                ],
                dtype=float,
            )
            v = v[np.isfinite(v)]
            if v.size:
                ax.hist(v, bins=40, alpha=0.5, label=lab)
        ax.set_xlabel(f"{m} [{unit}]")
        ax.set_ylabel("runs")
        ax.legend()
    fig.suptitle(f"{sweep.file.name}: metric distributions")
    fig.tight_layout()
    fig.savefig(fig_dir / "metrics.png", dpi=100)
    plt.close(fig)
    written.append("figures/metrics.png")
    return written


def open_scheduler(address: str) -> tuple[Any, Any]:
    """A Dask client and the cluster it started (or None).

    ``local`` starts a cluster on the loopback interface only (its dashboard too); anything else
    is the address of an existing scheduler.
    """
    from distributed import Client, LocalCluster

    if address == "local":
        cluster = LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address="127.0.0.1:0", silence_logs=40,
        )  # fmt: skip
        return Client(cluster), cluster
    try:
        return Client(address, timeout=10), None
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError(f"--scheduler {address}: cannot connect: {exc}") from None
