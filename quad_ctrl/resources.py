"""Stated caps, checked before any work: inputs, physics steps, rows, memory and disk.

Every number here is a promise of the README's reliability section:

* Inputs are read only from regular files (a FIFO, ``/dev/zero``, a folder or a socket is
  refused without reading), and at most a stated number of bytes.
* A scenario is refused when it needs more than :data:`MAX_PHYSICS_STEPS` physics steps, or
  when its model does not compile (MuJoCo's own compiler, from the MjSpec, without stepping:
  :func:`quad_ctrl.sim.dryrun.check_model`, which checks the steps too).
* A run is refused up front when its estimated peak memory exceeds ``--max-memory`` (default:
  :data:`DEFAULT_MAX_MEMORY` or the machine's available memory, whichever is smaller) or its
  estimated output exceeds the free disk space. The estimate is
  ``BASE_BYTES + rows x controllers x BYTES_PER_ROW`` (+ the recording's share with ``--rrd``),
  measured with ``/usr/bin/time -v quad-ctrl run paper`` (peak RSS) at duration 10 s and 40 s.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import stat
from pathlib import Path
from typing import Any

from quad_ctrl.errors import ConfigError, ResourceLimitError, escape_text

__all__ = [
    "BASE_BYTES",
    "BYTES_PER_ROW",
    "DEFAULT_MAX_MEMORY",
    "MAX_PHYSICS_STEPS",
    "MJ_MAXVAL",
    "MJ_MINVAL",
    "check_run",
    "check_sweep",
    "estimate_run",
    "parse_bytes",
    "read_regular",
]

#: MuJoCo's mjMINVAL: the compiler refuses a moving body's mass or inertia below it (written
#: out, not imported: this module stays free of mujoco for a light start; a test checks it)
MJ_MINVAL = 1e-15
#: MuJoCo's mjMAXVAL: a state or acceleration above it is MuJoCo's divergence (auto-reset)
MJ_MAXVAL = 1e10
#: most physics steps one run may take (1e8: 28 h of simulated time at 1 kHz)
MAX_PHYSICS_STEPS = 100_000_000
#: process baseline of ``quad-ctrl run`` [bytes]: peak RSS 313 MiB at 10 s of the paper
#: scenario less its 20000 controller-rows x BYTES_PER_ROW (233 MiB at 0.02 s before the loop
#: rewrite)
BASE_BYTES = 280 * 2**20
#: peak memory per control row and controller [bytes], the largest slope measured on the paper
#: scenario (1 kHz control, 2 controllers): (429 - 313) MiB / (30000 rows x 2) = 1976 B between
#: duration 10 s and 40 s (1601 B between 10 s and 100 s on the loop before its rewrite)
BYTES_PER_ROW = 2000
#: extra peak memory per control row and controller with ``--rrd`` [bytes]: peak 382 MiB with
#: against 313 MiB without at 10 s is 69 MiB over 20000 controller-rows (the larger of the two
#: measured slopes; 467 against 429 MiB at 40 s is 500 B a row)
RRD_BYTES_PER_ROW = 3600
#: CSV bytes per control row (48 columns of up to 12 significant digits; 58 with rotors)
CSV_BYTES_PER_ROW = 900
#: default memory cap [bytes] (``--max-memory`` raises it)
DEFAULT_MAX_MEMORY = 4 * 2**30
_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40, "P": 2**50}


def parse_bytes(text: str) -> int:
    """``"512M"``, ``"4G"``, ``"1.5T"``, ``"1P"`` or a byte count -> bytes (ValueError if bad).

    Units are binary (K = 2^10 ... P = 2^50), optionally followed by ``B`` or ``iB``.
    """
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([KMGTP]?)(?:i?B)?\s*", text, re.IGNORECASE)
    if not m:
        raise ValueError(f"not a size: {text!r} (e.g. 512M, 4G)")
    value = float(m.group(1)) * _UNITS[m.group(2).upper()]
    if not 1 <= value <= 2**50:
        raise ValueError(f"size {text!r} out of range 1 B .. 1 PiB")
    return int(value)


def available_memory() -> int | None:
    """MemAvailable of /proc/meminfo [bytes], or None where unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def memory_cap(max_memory: int | None) -> tuple[int, str]:
    """The cap in force and how it was chosen (for messages)."""
    if max_memory is not None:
        return max_memory, "--max-memory"
    avail = available_memory()
    if avail is not None and avail < DEFAULT_MAX_MEMORY:
        return avail, "the machine's available memory"
    return DEFAULT_MAX_MEMORY, "the default cap"


def _round_up_g(n: int) -> str:
    """``n`` bytes as a ``--max-memory`` size in whole GiB, rounded up (e.g. ``38G``)."""
    return f"{max(1, math.ceil(n / 2**30))}G"


def _beyond_machine(n: int) -> str:
    """A note when ``n`` bytes exceed the machine's available memory ('' when not, or unknown)."""
    avail = available_memory()
    if avail is None or n <= avail:
        return ""
    return f", more than the {_fmt(avail)} this machine has free"


def _fmt(n: float) -> str:
    for unit, div in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= div:
            return f"{n / div:.3g} {unit}"
    return f"{int(n)} B"


def control_rows(scenario: Any) -> int:
    """Control steps (CSV rows) of one run of ``scenario``."""
    sf = scenario.file
    return math.floor(sf.duration / sf.control.period + 1e-9)


def estimate_run(scenario: Any, n_controllers: int, *, rrd: bool = False) -> dict[str, int]:
    """Estimated peak memory [bytes], output size [bytes] and rows of a ``quad-ctrl run``."""
    rows = control_rows(scenario)
    per_row = BYTES_PER_ROW + (RRD_BYTES_PER_ROW if rrd else 0)
    memory = BASE_BYTES + rows * n_controllers * per_row
    disk = rows * n_controllers * (CSV_BYTES_PER_ROW + (400 if rrd else 0))
    return {"rows": rows, "memory_bytes": memory, "disk_bytes": disk}


def check_run(
    scenario: Any,
    n_controllers: int,
    *,
    rrd: bool = False,
    max_memory: int | None = None,
    out_dir: Path | None = None,
) -> dict[str, int]:
    """Refuse (ResourceLimitError, exit 2) a run over the memory cap or the free disk space."""
    est = estimate_run(scenario, n_controllers, rrd=rrd)
    cap, why = memory_cap(max_memory)
    if est["memory_bytes"] > cap:
        raise ResourceLimitError(
            f"{escape_text(scenario.source)}: the run needs about {_fmt(est['memory_bytes'])} "
            f"of memory ({est['rows']} control rows x {n_controllers} controller(s) x "
            f"{BYTES_PER_ROW + (RRD_BYTES_PER_ROW if rrd else 0)} B + {_fmt(BASE_BYTES)}), "
            f"over {why} of {_fmt(cap)}; shorten duration, run fewer controllers, or raise "
            f"--max-memory (at least --max-memory {_round_up_g(est['memory_bytes'])}"
            f"{_beyond_machine(est['memory_bytes'])})"
        )
    if out_dir is not None:
        probe = Path(out_dir).absolute()
        while not probe.exists():
            probe = probe.parent
        free = shutil.disk_usage(probe).free
        if est["disk_bytes"] > free:
            raise ResourceLimitError(
                f"{escape_text(scenario.source)}: the outputs need about "
                f"{_fmt(est['disk_bytes'])} but {escape_text(probe)} has {_fmt(free)} free"
            )
    return est


#: sweep memory per run for its drawn parameters [bytes]: 100 + 70 per swept key (measured
#: with tracemalloc: 424 B per run with 6 keys), plus per row (run x controller) 400 B of
#: statistics in ``collect``
SWEEP_BYTES_PER_RUN = 100
SWEEP_BYTES_PER_KEY = 70
SWEEP_BYTES_PER_ROW = 400


def check_sweep(
    sweep: Any, n_runs: int, n_controllers: int, *, max_memory: int | None = None
) -> int:
    """Refuse (ResourceLimitError) a sweep whose estimated memory exceeds the cap; the estimate."""
    n_keys = len(sweep.file.parameters) + 2  # so3_uniform gives three keys
    per_chunk = estimate_run(sweep.base, 1)["memory_bytes"] - BASE_BYTES
    est = (
        BASE_BYTES
        + n_runs * (SWEEP_BYTES_PER_RUN + SWEEP_BYTES_PER_KEY * n_keys)
        + n_runs * n_controllers * SWEEP_BYTES_PER_ROW
        + per_chunk // 10  # a batch keeps metrics, not trajectories: a tenth, generously
    )
    cap, why = memory_cap(max_memory)
    if est > cap:
        raise ResourceLimitError(
            f"{escape_text(sweep.source)}: the sweep needs about {_fmt(est)} of memory "
            f"({n_runs} runs x {n_controllers} controller(s)), over {why} of {_fmt(cap)}; "
            "lower runs or grid sizes, or raise --max-memory"
        )
    return est


def check_steps(n_steps: int, where: str) -> None:
    """Refuse more than :data:`MAX_PHYSICS_STEPS` physics steps (ConfigError)."""
    if n_steps > MAX_PHYSICS_STEPS:
        raise ResourceLimitError(
            f"{where}: duration / physics.timestep = {float(n_steps):.3g} physics steps, over the "
            f"maximum of {MAX_PHYSICS_STEPS:.0e} per run; lengthen physics.timestep or shorten "
            "duration"
        )


def read_regular(path: str | Path, what: str, max_bytes: int) -> bytes:
    """Read a regular file of at most ``max_bytes`` bytes; anything else is a ConfigError.

    The file is opened non-blocking and checked with fstat before reading, so a FIFO, a
    device (``/dev/zero``), a socket or a folder is refused at once, never read.
    """
    src = escape_text(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise ConfigError(f"{src}: {what} not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{src}: is a folder, not a {what}") from None
    except OSError as exc:
        raise ConfigError(f"{src}: cannot read: {exc.strerror}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise ConfigError(f"{src}: is a folder, not a {what}")
        if not stat.S_ISREG(st.st_mode):
            raise ConfigError(f"{src}: not a regular file (a pipe, device or socket); not read")
        if st.st_size > max_bytes:
            raise ConfigError(
                f"{src}: {st.st_size} bytes, over the {max_bytes} bytes a {what} may have"
            )
        os.set_blocking(fd, True)
        chunks = []
        total = 0
        while chunk := os.read(fd, min(1 << 20, max_bytes + 1 - total)):
            chunks.append(chunk)
            total += len(chunk)
            if total > max_bytes:
                raise ConfigError(f"{src}: larger than {max_bytes} bytes; not a {what}")
        return b"".join(chunks)
    except OSError as exc:
        raise ConfigError(f"{src}: cannot read: {exc.strerror}") from None
    finally:
        os.close(fd)
