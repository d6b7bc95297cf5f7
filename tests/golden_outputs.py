"""Golden outputs: fingerprints of every shipped scenario's and small sweeps' output files.

A change that is meant to leave results alone (a restructuring, a speed-up) must reproduce these
byte for byte; a change that alters results on purpose regenerates them in the same commit and
says so in the CHANGELOG::

    python tests/golden_outputs.py --update        # rewrite tests/golden/outputs.json

What is compared, per output file (CSV, parquet, JSON):

* ``sha256``: of the canonical content. JSON: the document with the ``versions`` block and every
  wall-clock or timing field removed, dumped with sorted keys. CSV: the file's bytes. Parquet: the
  table's columns (names, types and values), not the file's bytes (which carry writer metadata).
* ``columns``: per numeric column, the sum and the sum of squares (floats in hex), a second,
  numeric fingerprint. It is checked everywhere to 1e-9 relative; the sha256 is checked where the
  platform (CPU architecture and the BLAS kernels scipy's LAPACK dispatches to) is the one that
  wrote the golden file, since BLAS picks its kernels per CPU and the LQR gains come from it.

This module imports nothing of quad_ctrl: it runs the installed ``quad-ctrl`` command.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = Path(__file__).resolve().parent / "golden" / "outputs.json"

#: shipped scenarios, run whole (every controller) with their own seed
SCENARIOS = [p.stem for p in sorted((ROOT / "scenarios").glob("*.toml"))]
#: shipped sweeps, as small-n copies (same base, parameters, seed and success rule)
SWEEP_RUNS = 6
SWEEPS = [p.stem for p in sorted((ROOT / "sweeps").glob("*.toml"))]

#: keys whose values are wall-clock times, machine facts or absolute paths (removed everywhere)
_VOLATILE = {
    "versions",
    "wall_time_s",
    "wall_s",
    "elapsed_s",
    "created",
    "created_at",
    "date",
    "host",
    "machine",
    "steps_per_s",
    "vehicle_steps_per_s",
    "source",
    "out",
    "command",
    "peak_memory_gb",
    "peak_rss_mb",
}


def _strip(x: Any, subs: dict[str, str]) -> Any:
    if isinstance(x, dict):
        return {k: _strip(v, subs) for k, v in x.items() if k not in _VOLATILE and "wall" not in k}
    if isinstance(x, list):
        return [_strip(v, subs) for v in x]
    if isinstance(x, str):
        for old, new in subs.items():
            x = x.replace(old, new)
    return x


def _hex_sums(rows: list[list[float]]) -> list[list[str]]:
    out = []
    for col in zip(*rows, strict=True):
        vals = [v for v in col if math.isfinite(v)]
        out.append([math.fsum(vals).hex(), math.fsum(v * v for v in vals).hex()])
    return out


def _numeric_columns(table: dict[str, list[Any]]) -> dict[str, list[str]]:
    res = {}
    for name, col in table.items():
        if col and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in col):
            vals = [float(v) for v in col if math.isfinite(float(v))]
            res[name] = [math.fsum(vals).hex(), math.fsum(v * v for v in vals).hex()]
    return res


def _csv_table(data: bytes) -> dict[str, list[Any]]:
    reader = csv.reader(io.StringIO(data.decode()))
    header = next(reader)
    cols: dict[str, list[Any]] = {h: [] for h in header}
    for row in reader:
        for h, v in zip(header, row, strict=True):
            try:
                cols[h].append(float(v))
            except ValueError:
                cols[h].append(v)
    return cols


def _json_numbers(x: Any, prefix: str = "") -> dict[str, float]:
    out: dict[str, float] = {}
    if isinstance(x, dict):
        for k, v in x.items():
            out.update(_json_numbers(v, f"{prefix}.{k}" if prefix else k))
    elif isinstance(x, list):
        for i, v in enumerate(x):
            out.update(_json_numbers(v, f"{prefix}[{i}]"))
    elif isinstance(x, (int, float)) and not isinstance(x, bool):
        out[prefix] = float(x)
    return out


def fingerprint(path: Path, subs: dict[str, str] | None = None) -> dict[str, Any]:
    """The canonical sha256 and numeric fingerprint of one output file.

    Args:
        path: the output file.
        subs: text replacements applied to every JSON string (machine paths -> placeholders).
    """
    if path.suffix == ".json":
        doc = _strip(json.loads(path.read_text()), subs or {})
        text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
        nums = {k: v.hex() for k, v in _json_numbers(doc).items() if math.isfinite(v)}
        return {"sha256": hashlib.sha256(text.encode()).hexdigest(), "numbers": nums}
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        cols = table.to_pydict()
        text = json.dumps(
            {"schema": [f"{f.name}:{f.type}" for f in table.schema], "columns": cols},
            sort_keys=True,
            default=repr,
        )
        return {
            "sha256": hashlib.sha256(text.encode()).hexdigest(),
            "columns": _numeric_columns(cols),
        }
    data = path.read_bytes()
    return {
        "sha256": hashlib.sha256(data).hexdigest(),
        "columns": _numeric_columns(_csv_table(data)),
    }


def platform_id() -> str:
    """Architecture and the BLAS kernel set, which decide the last bits of LAPACK results."""
    blas = "unknown"
    try:
        import scipy.linalg  # noqa: F401  (loads the BLAS that LAPACK calls)
        from threadpoolctl import threadpool_info

        blas = ",".join(
            sorted(f"{i.get('internal_api')}:{i.get('architecture')}" for i in threadpool_info())
        )
    except ImportError:
        pass
    return f"{platform.machine()}|{blas}"


def _quad_ctrl(*args: str, cwd: Path) -> None:
    env = dict(os.environ, MUJOCO_GL="egl", QUAD_CTRL_PROGRESS_INTERVAL="3600")
    cmd = [sys.executable, "-m", "quad_ctrl.cli", "-q", *args]
    try:
        p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=3600)
    except subprocess.TimeoutExpired as exc:  # the output says where it hung, not a bare timeout
        raise RuntimeError(
            f"{' '.join(cmd)} did not end within 3600 s:\n{exc.stdout}\n{exc.stderr}"
        ) from None
    # exit 1 = an acceptance criterion failed: the outputs are complete and are compared too
    if p.returncode not in (0, 1):
        raise RuntimeError(f"{' '.join(cmd)} exited {p.returncode}:\n{p.stdout}\n{p.stderr}")


def produce(name: str, work: Path) -> dict[str, dict[str, Any]]:
    """Run one golden case (``scenario:NAME`` or ``sweep:NAME``); fingerprints by file name."""
    kind, stem = name.split(":")
    out = work / stem
    if kind == "scenario":
        _quad_ctrl("run", str(ROOT / "scenarios" / f"{stem}.toml"), "--out", str(out), cwd=work)
    else:
        text = (ROOT / "sweeps" / f"{stem}.toml").read_text()
        lines = [
            f"runs = {SWEEP_RUNS}" if ln.startswith("runs =") else ln for ln in text.splitlines()
        ]
        scen = ROOT / "scenarios"
        lines = [
            f'base = "{scen / ln.split(chr(34))[1]}.toml"' if ln.startswith("base =") else ln
            for ln in lines
        ]
        sweep_file = work / f"{stem}.toml"
        sweep_file.write_text("\n".join(lines) + "\n")
        _quad_ctrl("sweep", str(sweep_file), "--out", str(out), cwd=work)
    subs = {str(work.resolve()): "<work>", str(work): "<work>", str(ROOT): "<root>"}
    return {
        p.name: fingerprint(p, subs)
        for p in sorted(out.iterdir())
        if p.suffix in (".csv", ".json", ".parquet") and not p.name.startswith(".")
    }


def cases() -> list[str]:
    """Every golden case."""
    return [f"scenario:{s}" for s in SCENARIOS] + [f"sweep:{s}" for s in SWEEPS]


def main() -> None:
    """Regenerate tests/golden/outputs.json (``--update``)."""
    if "--update" not in sys.argv:
        raise SystemExit("usage: python tests/golden_outputs.py --update")
    golden: dict[str, Any] = {"platform": platform_id(), "cases": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for case in cases():
            print("golden:", case, flush=True)
            golden["cases"][case] = produce(case, Path(tmp))
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(golden, indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}")


if __name__ == "__main__":
    main()
