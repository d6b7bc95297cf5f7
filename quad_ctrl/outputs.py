"""Run outputs: the per-controller CSV, summary.json, and a safe, atomic output folder.

Safety rules: a folder is written only if it is new, empty, or holds nothing but files that
quad-ctrl wrote there before (listed in ``.quad_ctrl-outputs.json``); ``force`` allows a folder
with other files but still never overwrites or deletes a file quad-ctrl did not write. Every
file is written to a temporary name in the same folder and renamed when complete; the summary
is written last.
"""

from __future__ import annotations

import json
import os
import platform
import re
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from quad_ctrl.errors import OutputError
from quad_ctrl.rotations import geodesic_angle, quat_to_rpy
from quad_ctrl.runner import RunResult
from quad_ctrl.scenario import Scenario

__all__ = ["CSV_COLUMNS", "OutputDir", "Staging", "csv_columns", "summary_dict", "write_csv"]

SCHEMA_VERSION = 1
_UMASK = os.umask(0o022)
os.umask(_UMASK)
MANIFEST = ".quad_ctrl-outputs.json"
# our temporaries: ".<name>.<pid>.partial.<ext>" (staged) or ".<name>.<8 chars>.partial" (mkstemp)
_PARTIAL = re.compile(r"^\..+\.(\d+|[a-z0-9_]{8})\.partial(\.[A-Za-z0-9]+)?$")

#: CSV columns always present, with units (rotor columns f1..f4 [N] only when rotors fly).
CSV_COLUMNS: dict[str, str] = {
    "t": "s, time of the control step",
    "roll": "rad, ZYX Euler roll (phi) of the true attitude",
    "pitch": "rad, ZYX Euler pitch (theta)",
    "yaw": "rad, ZYX Euler yaw (psi)",
    "att_err": "rad, geodesic attitude error to the reference (identity)",
    "omega_x": "rad/s, true body rate x (roll axis)",
    "omega_y": "rad/s, true body rate y",
    "omega_z": "rad/s, true body rate z",
    "tau_cmd_x": "N m, requested body torque x",
    "tau_cmd_y": "N m, requested body torque y",
    "tau_cmd_z": "N m, requested body torque z",
    "tau_x": "N m, applied body torque x (after actuator limits / mixer)",
    "tau_y": "N m, applied body torque y",
    "tau_z": "N m, applied body torque z",
    "d_x": "N m, true disturbance torque, body x",
    "d_y": "N m, true disturbance torque, body y",
    "d_z": "N m, true disturbance torque, body z",
    "dhat_x": "N m, observer estimate x (empty without an observer)",
    "dhat_y": "N m, observer estimate y",
    "dhat_z": "N m, observer estimate z",
    "quat_w": "-, true attitude quaternion w (body to world)",
    "quat_x": "-, quaternion x",
    "quat_y": "-, quaternion y",
    "quat_z": "-, quaternion z",
    "quat_meas_w": "-, attitude sensor reading w (with its noise)",
    "quat_meas_x": "-, attitude sensor x",
    "quat_meas_y": "-, attitude sensor y",
    "quat_meas_z": "-, attitude sensor z",
    "quat_est_w": "-, attitude estimate w (the sensor itself without an estimator)",
    "quat_est_x": "-, attitude estimate x",
    "quat_est_y": "-, attitude estimate y",
    "quat_est_z": "-, attitude estimate z",
    "roll_meas": "rad, ZYX roll of the attitude sensor reading",
    "pitch_meas": "rad, ZYX pitch of the attitude sensor reading",
    "yaw_meas": "rad, ZYX yaw of the attitude sensor reading",
    "roll_est": "rad, ZYX roll of the attitude estimate",
    "pitch_est": "rad, ZYX pitch of the attitude estimate",
    "yaw_est": "rad, ZYX yaw of the attitude estimate",
    "gyro_x": "rad/s, gyro reading x the controller got (noise and bias included)",
    "gyro_y": "rad/s, gyro reading y",
    "gyro_z": "rad/s, gyro reading z",
    "pos_x": "m, CoM position x (world)",
    "pos_y": "m, CoM position y (world)",
    "pos_z": "m, CoM position z (world)",
}
ROTOR_COLUMNS = {
    **{f"f{i}": f"N, thrust commanded to rotor{i} (mixer output)" for i in range(1, 5)},
    **{f"f{i}_act": f"N, thrust rotor{i} produced in the last physics step" for i in range(1, 5)},
    "thrust_cmd": "N, collective thrust requested (fixed, or the altitude hold's)",
    "saturated": "-, 1 if the mixer could not meet the request",
}


def csv_columns(result: RunResult) -> list[str]:
    """Column names of ``result``'s CSV."""
    cols = list(CSV_COLUMNS)
    if result.rotor_thrust is not None:
        cols += list(ROTOR_COLUMNS)
    return cols


def _csv_text(result: RunResult) -> str:
    rpy = quat_to_rpy(result.quat_wxyz) if len(result.t) else np.zeros((0, 3))
    parts = [
        result.t[:, None],
        rpy,
        geodesic_angle(result.quat_wxyz)[:, None],
        result.omega_body,
        result.torque_cmd_body,
        result.torque_body,
        result.dist_body,
    ]
    before = np.hstack(parts) if len(result.t) else np.zeros((0, 17))
    n = len(result.t)
    qm = result.quat_meas_wxyz if result.quat_meas_wxyz is not None else result.quat_wxyz
    qe = result.quat_est_wxyz if result.quat_est_wxyz is not None else qm
    gm = result.gyro_meas_body if result.gyro_meas_body is not None else result.omega_body
    after_parts = [
        result.quat_wxyz,
        qm,
        qe,
        quat_to_rpy(qm) if n else np.zeros((0, 3)),
        quat_to_rpy(qe) if n else np.zeros((0, 3)),
        gm,
        result.pos_world,
    ]
    if result.rotor_thrust is not None:
        fa = (
            result.rotor_thrust_actual
            if result.rotor_thrust_actual is not None
            else result.rotor_thrust
        )
        tc = result.thrust_collective if result.thrust_collective is not None else np.zeros(n)
        sat = result.saturated if result.saturated is not None else np.zeros(n, dtype=bool)
        after_parts += [result.rotor_thrust, fa, tc[:, None], sat[:, None].astype(float)]
    n_after = sum(p.shape[1] for p in after_parts)
    after = np.hstack(after_parts) if n else np.zeros((0, n_after))
    g = "%.12g"
    if result.dhat_body is not None:
        mat = np.hstack([before, result.dhat_body, after])
        fmt = ",".join([g] * mat.shape[1])
    else:
        mat = np.hstack([before, after])
        fmt = ",".join([g] * before.shape[1]) + ",,," + "," + ",".join([g] * after.shape[1])
    lines = [",".join(csv_columns(result))]
    lines += [fmt % tuple(row) for row in mat]
    return "\n".join(lines) + "\n"


def write_csv(result: RunResult, path: Path) -> None:
    """Write one controller's CSV atomically."""
    _atomic_write(path, _csv_text(result))


class Staging:
    """Files written under temporary names, renamed to their final names together at the end.

    A run that is interrupted (or fails) before :meth:`commit` leaves every earlier file with a
    final name untouched; :meth:`discard` removes the temporaries (SIGKILL leaves hidden
    ``.*.partial.*`` files, which the next run into the folder removes).
    """

    def __init__(self) -> None:
        self.items: list[tuple[Path, Path]] = []

    def temp_for(self, final: str | Path) -> Path:
        """A temporary path beside ``final`` that keeps its extension (ffmpeg needs it)."""
        final = Path(final)
        tmp = final.with_name(f".{final.stem}.{os.getpid()}.partial{final.suffix}")
        self.items.append((tmp, final))
        return tmp

    def write_text(self, final: str | Path, text: str) -> None:
        """Stage a text file."""
        tmp = self.temp_for(final)
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())

    def commit(self) -> None:
        """Rename every staged file to its final name, in staging order."""
        for tmp, final in self.items:
            os.chmod(tmp, 0o666 & ~_UMASK)
            os.replace(tmp, final)
        self.items = []

    def discard(self) -> None:
        """Remove every staged temporary."""
        for tmp, _ in self.items:
            tmp.unlink(missing_ok=True)
        self.items = []


def versions() -> dict[str, str]:
    """Versions that determine a run's numbers."""
    from quad_ctrl import __version__

    return {
        "quad_ctrl": __version__,
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return [float(v) for v in x]
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def summary_dict(
    scenario: Scenario, results: dict[str, RunResult], files: list[str]
) -> dict[str, Any]:
    """The content of summary.json."""
    runs = {}
    for label, r in results.items():
        runs[label] = {
            "controller": r.controller,
            "metrics": {k: _jsonable(v) for k, v in r.metrics.to_json().items()},
            "termination": r.termination,
            "termination_time": r.termination_time,
            "message": r.message,
            "plant_inertia": _jsonable(r.plant_inertia),
            "controller_inertia": None
            if r.controller_inertia is None
            else _jsonable(r.controller_inertia),
            "csv": f"{label}.csv",
            "rows": len(r.t),
            "wall_time_s": r.wall_time_s,
        }
    return {
        "schema_version": SCHEMA_VERSION,
        "scenario": {"source": scenario.source, "parsed": scenario.to_json()},
        "seed": scenario.file.seed,
        "versions": versions(),
        "runs": runs,
        "files": files,
    }


def _atomic_write(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class OutputDir:
    """An output folder checked for safety before any simulation work.

    Args:
        path: the folder (created if missing).
        force: allow a folder that holds files quad-ctrl did not write (they stay untouched).
    """

    def __init__(self, path: str | Path, *, force: bool = False) -> None:
        self.path = Path(path)
        self.force = force
        self.previous: set[str] = set()
        self.foreign: set[str] = set()
        self._check()

    def _check(self) -> None:
        p = self.path
        if p.exists() and not p.is_dir():
            raise OutputError(f"--out {p}: exists and is not a folder")
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"--out {p}: cannot create folder: {exc.strerror}") from None
        if not os.access(p, os.W_OK | os.X_OK):
            raise OutputError(f"--out {p}: folder is not writable")
        manifest = p / MANIFEST
        if manifest.is_file():
            try:
                self.previous = set(json.loads(manifest.read_text("utf-8")).get("files", []))
            except (OSError, ValueError, AttributeError):
                raise OutputError(
                    f"--out {p}: {MANIFEST} is unreadable; remove it or choose another folder"
                ) from None
        entries = set()
        for e in p.iterdir():
            if _PARTIAL.match(e.name) and e.is_file():
                e.unlink(missing_ok=True)  # our own temporary file from a killed run
            else:
                entries.add(e.name)
        self.foreign = entries - self.previous - {MANIFEST}
        if self.foreign and not self.force:
            listed = ", ".join(sorted(self.foreign)[:5])
            raise OutputError(
                f"--out {p}: folder holds files quad-ctrl did not write ({listed}); "
                "choose an empty folder or pass --force (other files are never touched)"
            )
        try:
            fd, tmp = tempfile.mkstemp(prefix=".write-test.", suffix=".partial", dir=p)
            os.close(fd)
            os.unlink(tmp)
        except OSError as exc:
            raise OutputError(f"--out {p}: cannot write: {exc.strerror}") from None

    def claim(self, names: Iterable[str]) -> None:
        """Refuse (OutputError) if any name would overwrite a file quad-ctrl did not write."""
        clash = sorted(set(names) & self.foreign)
        if clash:
            raise OutputError(
                f"--out {self.path}: would overwrite {', '.join(clash)}, "
                "which quad-ctrl did not write"
            )

    def write_text(self, name: str, text: str) -> Path:
        """Atomically write ``name`` in the folder."""
        path = self.path / name
        _atomic_write(path, text)
        return path

    def finish(self, written: list[str]) -> None:
        """Record ``written`` as ours, and remove our stale outputs from an earlier run."""
        for stale in sorted(self.previous - set(written)):
            target = self.path / stale
            if (
                stale not in self.foreign
                and "/" not in stale
                and stale != MANIFEST
                and target.is_file()
            ):
                target.unlink(missing_ok=True)
        self.write_text(MANIFEST, json.dumps({"files": sorted(written)}, indent=2) + "\n")


def write_csvs(
    out: OutputDir, results: dict[str, RunResult], staging: Staging | None = None
) -> list[str]:
    """Write (or stage) every controller's CSV; returns the names."""
    names = [f"{label}.csv" for label in results]
    out.claim([*names, "summary.json"])
    for label, r in results.items():
        if staging is None:
            write_csv(r, out.path / f"{label}.csv")
        else:
            staging.write_text(out.path / f"{label}.csv", _csv_text(r))
    return names


def write_summary(
    out: OutputDir,
    scenario: Scenario,
    results: dict[str, RunResult],
    written: list[str],
    artifacts: dict[str, Any] | None = None,
    staging: Staging | None = None,
) -> list[str]:
    """Commit staged outputs, then write summary.json last and the ownership manifest."""
    names = [*written, "summary.json"]
    summary = summary_dict(scenario, results, names)
    if artifacts:
        artifacts = dict(artifacts)
        for key in ("authority", "acceptance"):  # top-level keys of summary.json
            if key in artifacts:
                summary[key] = artifacts.pop(key)
        if artifacts:
            summary["artifacts"] = artifacts
    text = json.dumps(summary, indent=2, allow_nan=False) + "\n"
    if staging is not None:
        staging.write_text(out.path / "summary.json", text)
        staging.commit()  # summary.json was staged last, so it is renamed last
    else:
        out.write_text("summary.json", text)
    out.finish(names)
    return names


def format_table(results: dict[str, RunResult]) -> str:
    """A short comparison table of the runs (text)."""
    head = (
        f"{'controller':<14}{'termination':<22}{'IAE':>9}{'peak':>9}{'settle':>9}"
        f"{'final':>10}{'peak_u':>9}"
    )
    rows = [head, f"{'':<14}{'':<22}{'[rad s]':>9}{'[rad]':>9}{'[s]':>9}{'[rad]':>10}{'[N m]':>9}"]
    for label, r in results.items():
        m = r.metrics
        st = "-" if m.settling_time is None else f"{m.settling_time:.3f}"
        rows.append(
            f"{label:<14}{r.termination:<22}{m.iae:>9.4f}{m.peak_error:>9.4f}{st:>9}"
            f"{m.final_error:>10.2e}{m.peak_torque:>9.3f}"
        )
    return "\n".join(rows)
