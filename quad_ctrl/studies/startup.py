"""Start-up figures of ``quad-ctrl bench``: a fresh ``quad-ctrl run paper`` against the imports.

``startup_s`` is the wall time of ``quad-ctrl run paper`` in a fresh process with the kernel
cache warm (everything a user waits for: imports, set-up, both runs, CSVs and summary),
``import_s`` that of ``python -c "import mujoco, numba, numpy, pydantic, scipy"``, measured back
to back; ``startup_ratio`` is the median of the per-pair ratios (each figure the median over the
repeats). ``startup_cold_s`` is one run with an empty kernel cache (``NUMBA_CACHE_DIR`` set to a
new folder: what the first run after an install pays; the torque authority's kept answers live
there too, :mod:`quad_ctrl.solve_cache`, and so do the compiled vehicle models,
:mod:`quad_ctrl.vehicle.model_cache`), ``startup_cold_ratio`` its ratio to the median import
time. Python's own bytecode cache counts as warm as well: the runs are measured with
``PYTHONDONTWRITEBYTECODE`` unset, so a checkout pays its source compilation once, in the
warm-up run, as an installed package does at install.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from quad_ctrl import signals

__all__ = ["startup_figures"]

_IMPORTS = "import mujoco, numba, numpy, pydantic, scipy"


def _wall(cmd: list[str], env: dict[str, str], cwd: str) -> float:
    signals.raise_if_requested()
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, cwd=cwd, check=True, capture_output=True, timeout=3600)
    return time.perf_counter() - t0


def startup_figures(repeats: int = 3, *, cold: bool = True) -> dict[str, Any]:
    """``startup_s``, ``import_s``, ``startup_ratio`` (warm) and the cold figures [s]."""
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # the warm-up run writes the package's .pyc files
    imp = [sys.executable, "-c", _IMPORTS]
    with tempfile.TemporaryDirectory(prefix="quad_ctrl_startup_") as tmp:
        run = [sys.executable, "-m", "quad_ctrl.cli", "-q", "run", "paper", "--force", "--out"]
        _wall([*run, str(Path(tmp) / "warm")], env, tmp)  # the kernel cache warm
        imports, runs = [], []
        for _ in range(repeats):
            imports.append(_wall(imp, env, tmp))
            runs.append(_wall([*run, str(Path(tmp) / "r")], env, tmp))
        ratios = [r / i for r, i in zip(runs, imports, strict=True)]
        out: dict[str, Any] = {
            "startup_s": round(statistics.median(runs), 3),
            "import_s": round(statistics.median(imports), 3),
            "startup_ratio": round(statistics.median(ratios), 3),
        }
        if cold:
            cold_env = dict(env, NUMBA_CACHE_DIR=str(Path(tmp) / "numba_cache"))
            c = _wall([*run, str(Path(tmp) / "c")], cold_env, tmp)
            out["startup_cold_s"] = round(c, 3)
            out["startup_cold_ratio"] = round(c / statistics.median(imports), 3)
    return out
