"""Run outputs: the per-controller CSV, summary.json, and a safe, atomic, locked output folder.

Safety rules (:class:`OutputDir`): a file is quad-ctrl's only if the folder's manifest
(``.quad_ctrl-outputs.json``) lists it; a folder holding other files is used only with
``force``, which still never overwrites or deletes them. Every output is staged under a
temporary name carrying this process's random marker and renamed when complete, the summary
last; the folder is locked for the command's life.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import platform
import shutil
import stat
import weakref
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from quad_ctrl import signals
from quad_ctrl.errors import OutputError, escape_text
from quad_ctrl.locking import LOCK_NAME, MARKER, FolderLock, temp_pattern
from quad_ctrl.rotations import geodesic_angle, quat_to_rpy
from quad_ctrl.runner import RunResult
from quad_ctrl.scenario import Scenario

__all__ = ["CSV_COLUMNS", "MANIFEST", "OutputDir", "csv_columns", "summary_dict", "write_csv"]

SCHEMA_VERSION = 1
_UMASK = os.umask(0o022)
os.umask(_UMASK)
MANIFEST = ".quad_ctrl-outputs.json"
_MAX_MANIFEST_BYTES = 64 << 20

#: CSV columns always present, with units (rotor columns f1..f4 [N] only when rotors fly).
CSV_COLUMNS: dict[str, str] = {
    "t": "s, time of the control step",
    "roll": "rad, ZYX Euler roll (phi) of the true attitude",
    "pitch": "rad, ZYX Euler pitch (theta)",
    "yaw": "rad, ZYX Euler yaw (psi)",
    "att_err": "rad, geodesic attitude error to the reference (quat_ref_*) given to the law",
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
    "vel_x": "m/s, CoM velocity x (world; 0 on the test stand)",
    "vel_y": "m/s, CoM velocity y (world)",
    "vel_z": "m/s, CoM velocity z (world)",
    "pos_ref_x": "m, position reference x (world)",
    "pos_ref_y": "m, position reference y (world)",
    "pos_ref_z": "m, position reference z (world)",
    "vel_ref_x": "m/s, velocity reference x (world)",
    "vel_ref_y": "m/s, velocity reference y (world)",
    "vel_ref_z": "m/s, velocity reference z (world)",
    "quat_ref_w": "-, attitude reference w given to the law (position flight: the outer loop's)",
    "quat_ref_x": "-, attitude reference x",
    "quat_ref_y": "-, attitude reference y",
    "quat_ref_z": "-, attitude reference z",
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


def _or_zeros(a: Any, n: int, width: int) -> Any:
    return a if a is not None else np.zeros((n, width))


def _csv_text(result: RunResult) -> str:
    rpy = quat_to_rpy(result.quat_wxyz) if len(result.t) else np.zeros((0, 3))
    parts = [
        result.t[:, None],
        rpy,
        geodesic_angle(result.quat_wxyz, result.quat_ref_wxyz)[:, None],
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
        _or_zeros(result.vel_world, n, 3),
        _or_zeros(result.pos_ref_world, n, 3),
        _or_zeros(result.vel_ref_world, n, 3),
        result.quat_ref_wxyz
        if result.quat_ref_wxyz is not None
        else np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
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
    """Write one controller's CSV atomically (temporary beside it, then renamed)."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{MARKER}.partial{path.suffix}")
    try:
        _fsync_write(tmp, _csv_text(result).encode("utf-8"))
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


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
        "vehicle": scenario.vehicle_summary(),
        "versions": versions(),
        "runs": runs,
        "files": files,
    }


def _hash_file(path: Path) -> tuple[int, str]:
    """Size [bytes] and sha256 of a file."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        while block := fh.read(1 << 20):
            h.update(block)
            size += len(block)
    return size, h.hexdigest()


def _fsync_write(path: Path, data: bytes) -> None:
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


class OutputDir:
    """An output folder owned through its manifest, locked for the command's life.

    Rules (each is tested, see README "Reliability"):

    * A file is quad-ctrl's only if ``.quad_ctrl-outputs.json`` (the manifest) lists it; a file
      outside the folder (``--rrd``/``--video`` elsewhere) only if the manifest lists its
      absolute path with the same size and sha256.
    * A folder holding other files is refused unless ``force``; ``force`` only allows writing
      beside them: a foreign file is never overwritten, renamed or deleted. ``resume`` never
      implies ``force``.
    * Every output is staged under ``.<stem>.<marker>.partial<ext>`` (``marker``: this process's
      random :data:`quad_ctrl.locking.MARKER`, journaled in the lock file before any temporary is
      created) and renamed by :meth:`commit`; the manifest lists a name before it is renamed
      into place, so a kill at any point leaves either the old file or the new one, owned.
    * The folder is locked (:class:`quad_ctrl.locking.FolderLock`); a second writer gets
      :class:`~quad_ctrl.errors.FolderLocked` (exit 75) naming the holder's pid.
    * On failure (:meth:`rollback`, also on leaving a ``with`` block by an exception) every
      temporary is removed and folders this command created are removed again if empty.

    Args:
        path: the folder (created if missing; removed again if the command fails before writing).
        force: allow a folder that holds files quad-ctrl did not write (they stay untouched).
        resume: the command continues earlier work here (sweeps); does not imply ``force``.
        command: the command writing (``run``, ``plot``, ``sweep``, ``analyze``); a commit
            removes this command's earlier outputs that it did not write again, never another
            command's.
        option: the option that named the folder, for messages.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        force: bool = False,
        resume: bool = False,
        command: str = "run",
        option: str = "--out",
    ) -> None:
        self.path = Path(path)
        self.force = force
        self.resume = resume
        self.command = command
        self.option = option
        self.files: dict[str, dict[str, Any]] = {}
        self.dirs: set[str] = set()
        self.external: dict[str, dict[str, Any]] = {}
        self.extra: dict[str, Any] = {}
        self.foreign: set[str] = set()
        self._staged: dict[str, tuple[Path, Path, bool]] = {}  # key -> (tmp, final, external)
        self._stage_dirs: list[Path] = []
        self._written: set[str] = set()
        self._declared: set[str] = set()
        self._created: list[Path] = []
        self._lock: FolderLock | None = None
        self.committed = False
        self.generation = next(_COUNTER)
        self._open()
        _OPEN.add(self)

    # ----------------------------------------------------------------------------- opening
    def _err(self, what: str) -> OutputError:
        return OutputError(f"{self.option} {escape_text(self.path)}: {what}")

    def _open(self) -> None:
        p = self.path
        if p.exists() and not p.is_dir():
            raise self._err("exists and is not a folder")
        anc = p.absolute()
        missing: list[Path] = []
        while not os.path.lexists(anc):
            missing.append(anc)
            anc = anc.parent
        if not anc.is_dir():
            raise self._err(f"cannot create folder: {escape_text(anc)} is not a folder")
        if not os.access(anc, os.W_OK | os.X_OK):
            raise self._err(
                "folder is not writable"
                if not missing
                else f"cannot create folder: {escape_text(anc)} is not writable"
            )
        try:
            for d in reversed(missing):
                d.mkdir()
                self._created.append(d)
        except OSError as exc:
            self._remove_created()
            raise self._err(f"cannot create folder: {exc.strerror}") from None
        self._lock = FolderLock(p)
        try:
            self._lock.acquire()
        except BaseException:
            self._lock = None
            self._remove_created()
            raise
        try:
            self._read_manifest()
            self._recover()
            self._scan()
        except BaseException:
            self.rollback()
            raise

    def _read_manifest(self) -> None:
        m = self.path / MANIFEST
        if not os.path.lexists(m):
            return
        try:
            st = os.stat(m, follow_symlinks=False)
            if not stat.S_ISREG(st.st_mode) or st.st_size > _MAX_MANIFEST_BYTES:
                raise ValueError("not a regular file of at most 64 MiB")
            data = json.loads(m.read_text("utf-8"))
            files = data.get("files", {})
            if isinstance(files, list):  # format 1: a list of names, folders among them
                files = self._format1(files)
            self.files = {str(k): dict(v) for k, v in files.items()}
            self.dirs |= {str(d) for d in data.get("dirs", [])}
            for name in [*self.files, *self.dirs]:  # a hostile manifest names nothing outside
                if self._key(name) != name:
                    raise ValueError(f"bad name {name!r}")
            self.external = {str(k): dict(v) for k, v in data.get("external", {}).items()}
            self.extra = {
                k: v for k, v in data.items() if k not in ("format", "files", "dirs", "external")
            }
        except (OSError, ValueError, AttributeError, TypeError, OutputError):
            raise self._err(
                f"{MANIFEST} is unreadable; remove it or choose another folder"
            ) from None

    def _format1(self, names: list[Any]) -> dict[str, dict[str, Any]]:
        """Entries of a format-1 manifest (quad-ctrl 0.1-0.3): a listed folder was wholly ours."""
        command = "sweep" if ".chunks" in names else "run"
        files: dict[str, dict[str, Any]] = {}
        for n in map(str, names):
            p = self.path / n
            if p.is_dir() and not p.is_symlink() and "/" not in n:
                self.dirs.add(n)
                for f in p.iterdir():
                    if f.is_file() and not f.is_symlink():
                        files[f"{n}/{f.name}"] = {"command": command}
            else:
                files[n] = {"command": command}
        return files

    def _recover(self) -> None:
        """Remove the temporaries of a killed earlier holder (exactly those with its marker)."""
        assert self._lock is not None
        folders = [self.path, *(self.path / d for d in sorted(self.dirs))]
        folders += self._lock.dead_dirs
        for marker in self._lock.dead_markers:
            pat = temp_pattern(marker)
            for folder in folders:
                if not folder.is_dir():
                    continue
                for e in folder.iterdir():
                    if not pat.match(e.name) or e.is_symlink():
                        continue
                    if e.is_file():
                        e.unlink(missing_ok=True)
                    elif e.is_dir() and e.name.endswith(".partial.d"):
                        shutil.rmtree(e, ignore_errors=True)

    def _scan(self) -> None:
        ours = {n.split("/", 1)[0] for n in self.files} | {d.split("/", 1)[0] for d in self.dirs}
        ours |= {MANIFEST, LOCK_NAME}
        self.foreign = {e.name for e in self.path.iterdir()} - ours
        if self.foreign and not self.force:
            listed = ", ".join(escape_text(n) for n in sorted(self.foreign)[:5])
            raise self._err(
                f"folder holds files quad-ctrl did not write ({listed}); choose an empty folder "
                "or pass --force (other files are never touched)"
            )

    # --------------------------------------------------------------------------- ownership
    @property
    def previous(self) -> set[str]:
        """Names the manifest listed as quad-ctrl's (inside the folder)."""
        return set(self.files)

    def _key(self, name: str | Path) -> str:
        parts = Path(name).parts
        if (
            not parts
            or Path(name).is_absolute()
            or ".." in parts
            or parts[0]
            in (
                MANIFEST,
                LOCK_NAME,
            )
        ):
            raise self._err(f"bad output name {escape_text(name)!r}")
        return "/".join(parts)

    def _inside(self, target: Path) -> bool:
        """Whether ``target``'s folder really is inside this folder (no symlinked sub-folder)."""
        root = os.path.realpath(self.path)
        return os.path.commonpath([root, os.path.realpath(target.parent)]) == root

    def owns(self, name: str) -> bool:
        """Whether ``name`` (relative to the folder) is listed as quad-ctrl's."""
        return self._key(name) in self.files

    def claim(self, names: Iterable[str]) -> None:
        """Refuse (OutputError) if any name would overwrite a file quad-ctrl did not write."""
        clash = []
        for name in names:
            key = self._key(name)
            final = self.path / key
            if final.is_dir() and not final.is_symlink():
                clash.append(f"{key} (a folder)")
            elif os.path.lexists(final) and key not in self.files:
                clash.append(key)
        if clash:
            raise self._err(
                f"would overwrite {', '.join(escape_text(c) for c in clash)}, which quad-ctrl "
                "did not write (never overwritten, not even with --force)"
            )

    def declare(self, names: Iterable[str]) -> None:
        """Claim ``names`` and list them as quad-ctrl's now (before they are written)."""
        keys = [self._key(n) for n in names]
        self.claim(keys)
        for k in keys:
            self.files.setdefault(k, {"command": self.command, "pending": True})
            self._declared.add(k)
        self.save_manifest()

    def prepare_dir(self, name: str) -> Path:
        """Make sure sub-folder ``name`` exists (created and listed as ours if missing)."""
        key = self._key(name)
        d = self.path
        changed = False
        parts = key.split("/")
        for i, part in enumerate(parts):
            d = d / part
            sub = "/".join(parts[: i + 1])
            if d.is_symlink() or (os.path.lexists(d) and not d.is_dir()):
                raise self._err(f"{escape_text(sub)} exists and is not a folder")
            if not d.exists():
                if sub in self.files:
                    pass
                d.mkdir()
                self.dirs.add(sub)
                changed = True
        if changed:
            self.save_manifest()
        return d

    # ----------------------------------------------------------------------------- staging
    def stage(self, name: str | Path) -> Path:
        """A temporary path for output ``name`` (relative); renamed into place by commit."""
        key = self._key(name)
        if key in self._staged:
            return self._staged[key][0]
        self.claim([key])
        final = self.path / key
        if final.parent != self.path:
            self.prepare_dir(str(Path(key).parent))
        tmp = final.with_name(f".{final.stem}.{MARKER}.partial{final.suffix}")
        tmp.unlink(missing_ok=True)
        self._staged[key] = (tmp, final, False)
        return tmp

    def is_staged(self, name: str | Path) -> bool:
        """Whether ``name`` (relative) is staged in this folder, waiting for the commit."""
        return self._key(name) in self._staged

    def stage_text(self, name: str | Path, text: str) -> Path:
        """Stage a text file (UTF-8, LF); returns the temporary path."""
        tmp = self.stage(name)
        _fsync_write(tmp, text.encode("utf-8"))
        return tmp

    def stage_external(self, path: str | Path, option: str) -> Path:
        """A temporary for a file named by ``option`` (``--rrd``, ``--video``) anywhere.

        Inside this folder it is staged like any output; elsewhere it may replace only a file
        this folder's manifest lists with the same size and sha256.
        """
        target = Path(path)
        shown = escape_text(path)
        if target.is_dir():
            raise OutputError(f"{option} {shown}: is a folder")
        parent = target.parent.absolute()
        if parent.exists() and parent.resolve() == self.path.resolve():
            if os.path.lexists(target) and target.name not in self.files:
                raise OutputError(
                    f"{option} {shown}: exists and quad-ctrl did not write it (never "
                    "overwritten, not even with --force); choose another name"
                )
            return self.stage(target.name)
        key = str(parent.resolve() / target.name) if parent.exists() else str(target.absolute())
        if os.path.lexists(target):
            entry = self.external.get(key)
            ok = entry is not None and target.is_file() and not target.is_symlink()
            if ok:
                size, digest = _hash_file(target)
                ok = size == entry.get("size") and digest == entry.get("sha256")
            if not ok:
                raise OutputError(
                    f"{option} {shown}: exists and quad-ctrl did not write it (or it changed "
                    "since); it is never overwritten: choose another name"
                )
        missing = []
        anc = parent
        while not os.path.lexists(anc):
            missing.append(anc)
            anc = anc.parent
        if not anc.is_dir() or not os.access(anc, os.W_OK | os.X_OK):
            raise OutputError(f"{option} {shown}: folder {escape_text(anc)} is not writable")
        try:
            for d in reversed(missing):
                d.mkdir()
                self._created.append(d)
        except OSError as exc:
            raise OutputError(
                f"{option} {shown}: cannot create folder {escape_text(parent)}: {exc.strerror}"
            ) from None
        if not os.access(parent, os.W_OK | os.X_OK):
            raise OutputError(f"{option} {shown}: folder {escape_text(parent)} is not writable")
        assert self._lock is not None
        self._lock.note_tmpdir(parent)  # journaled before the temporary exists
        tmp = parent / f".{target.stem}.{MARKER}.partial{target.suffix}"
        tmp.unlink(missing_ok=True)
        self._staged[key] = (tmp, Path(key), True)
        return tmp

    def temp_for(self, final: str | Path) -> Path:
        """Staging for a writer given a final path (inside this folder or a named file)."""
        final = Path(final)
        try:
            rel = final.absolute().relative_to(self.path.absolute())
        except ValueError:
            return self.stage_external(final, self.option)
        return self.stage(rel)

    def stage_dir(self) -> Path:
        """A temporary folder for a writer that writes whole folders; see :meth:`adopt_dir`."""
        d = self.path / f".stage{len(self._stage_dirs)}.{MARKER}.partial.d"
        if d.exists():
            shutil.rmtree(d)
        d.mkdir()
        self._stage_dirs.append(d)
        return d

    def adopt_dir(self, tmpdir: Path, names: Iterable[str], prefix: str = "") -> list[str]:
        """Stage files ``names`` written into ``tmpdir`` as ``prefix + name``; returns keys."""
        keys = []
        for name in names:
            src = Path(tmpdir) / name
            if not src.is_file() or src.is_symlink():
                raise self._err(f"staged {escape_text(name)} is missing")
            key = self._key(prefix + str(name))
            os.replace(src, self.stage(key))
            keys.append(key)
        return keys

    # ------------------------------------------------------------------------------ commit
    def commit_one(self, name: str, *, record: bool = True) -> None:
        """Rename one staged output into place now (a sweep chunk, a single file)."""
        key = self._key(name)
        if record and key not in self.files:
            self.files[key] = {"command": self.command, "pending": True}
            self.save_manifest()  # listed before it has its final name
        self._rename(key)
        if record:
            self.save_manifest()

    def _rename(self, key: str) -> None:
        tmp, final, external = self._staged.pop(key)
        os.chmod(tmp, 0o666 & ~_UMASK)
        size, digest = _hash_file(tmp)
        os.replace(tmp, final)
        entry = {"size": size, "sha256": digest, "command": self.command}
        (self.external if external else self.files)[key] = entry
        self._written.add(key)

    def commit(self, keep: Iterable[str] = ()) -> list[str]:
        """Rename every staged output into place (in staging order), then write the manifest.

        This command's earlier outputs that were neither written again nor in ``keep`` are
        removed (only files the manifest lists as this command's). Releases the lock.
        Returns the keys written.
        """
        signals.raise_if_requested()  # the last point where an interrupt rolls everything back
        new = [k for k, v in self._staged.items() if not v[2] and k not in self.files]
        for k in new:
            self.files[k] = {"command": self.command, "pending": True}
        for k, (_, _final, ext) in self._staged.items():
            if ext:
                self.external.setdefault(k, {"command": self.command, "pending": True})
        if new or any(v[2] for v in self._staged.values()):
            self.save_manifest()
        for key in list(self._staged):
            self._rename(key)
        kept = self._written | self._declared | {self._key(k) for k in keep}
        for key, entry in list(self.files.items()):
            target = self.path / key
            if key in kept:
                if entry.get("pending") and target.is_file() and not target.is_symlink():
                    size, digest = _hash_file(target)
                    self.files[key] = {"size": size, "sha256": digest, "command": self.command}
                continue
            if entry.get("command", "run") != self.command:
                continue
            if target.is_file() and not target.is_symlink() and self._inside(target):
                target.unlink(missing_ok=True)
            if not os.path.lexists(target):
                del self.files[key]
        self.save_manifest()
        written = sorted(self._written)
        self.committed = True
        self._cleanup()
        return written

    def finish(self, written: Iterable[str]) -> None:
        """Commit, also owning ``written`` files that legacy writers put straight in place."""
        names = [self._key(w) for w in written]
        for key in names:
            if key in self._staged or key in self.files:
                continue
            if key.split("/", 1)[0] in self.foreign:
                raise self._err(f"{escape_text(key)} was not written by quad-ctrl")
            if (self.path / key).is_file():
                self.files[key] = {"command": self.command, "pending": True}
        self.commit(keep=[k for k in names if k in self.files])

    def save_manifest(self) -> None:
        """Write the manifest atomically (it is the record of what is quad-ctrl's)."""
        data = {
            "format": 2,
            "files": dict(sorted(self.files.items())),
            "dirs": sorted(self.dirs),
            "external": dict(sorted(self.external.items())),
            **self.extra,
        }
        tmp = self.path / f".quad_ctrl-outputs.{MARKER}.partial.json"
        _fsync_write(tmp, (json.dumps(data, indent=2, allow_nan=False) + "\n").encode())
        os.replace(tmp, self.path / MANIFEST)

    def write_text(self, name: str, text: str) -> Path:
        """Atomically write (stage and commit now) text file ``name``."""
        self.stage_text(name, text)
        self.commit_one(name)
        return self.path / self._key(name)

    # ---------------------------------------------------------------------------- rollback
    def rollback(self) -> None:
        """Remove every temporary, release the lock, remove created folders if empty.

        Files already committed stay.
        """
        for tmp, _, _ in self._staged.values():
            if tmp.is_file() and not tmp.is_symlink():
                tmp.unlink(missing_ok=True)
        self._staged.clear()
        self._cleanup()

    def _cleanup(self) -> None:
        _OPEN.discard(self)
        for d in self._stage_dirs:
            shutil.rmtree(d, ignore_errors=True)
        self._stage_dirs.clear()
        if self._lock is not None:
            self._lock.release()
            self._lock = None
        self._remove_created()

    def _remove_created(self) -> None:
        for d in reversed(self._created):
            try:
                d.rmdir()  # only if empty: never removes anything but the folder itself
            except OSError:
                break
        self._created.clear()

    def close(self) -> None:
        """Roll back unless committed (idempotent)."""
        if not self.committed:
            self.rollback()

    def __enter__(self) -> OutputDir:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_OPEN: weakref.WeakSet[OutputDir] = weakref.WeakSet()
_COUNTER = itertools.count()


def generation() -> int:
    """A number below that of every OutputDir opened from now on (see :func:`close_all`)."""
    return next(_COUNTER)


def close_all(since: int = 0) -> None:
    """Roll back every OutputDir opened after ``generation()`` returned ``since`` and still open."""
    for od in list(_OPEN):
        if od.generation > since:
            od.close()


def write_csvs(out: OutputDir, results: dict[str, RunResult], staging: Any = None) -> list[str]:
    """Stage every controller's CSV in ``out`` (renamed by the commit); returns the names.

    ``staging`` is accepted for compatibility and ignored: ``out`` stages.
    """
    names = [f"{label}.csv" for label in results]
    out.claim([*names, "summary.json"])
    for label, r in results.items():
        signals.raise_if_requested()
        out.stage_text(f"{label}.csv", _csv_text(r))
    return names


def write_summary(
    out: OutputDir,
    scenario: Scenario,
    results: dict[str, RunResult],
    written: list[str],
    artifacts: dict[str, Any] | None = None,
    staging: Any = None,
    extra: dict[str, Any] | None = None,
) -> list[str]:
    """Stage summary.json last and commit every staged output of ``out`` (manifest last).

    Args:
        out: the run folder; everything staged in it is renamed into place, summary.json last.
        scenario: the scenario run.
        results: the runs, by label.
        written: names (relative to ``out``) the summary lists as the run's files.
        artifacts: ``authority``/``acceptance`` become top-level keys, the rest ``artifacts``.
        staging: ignored (compatibility).
        extra: more top-level keys of summary.json (e.g. ``mujoco_warnings``).
    """
    names = [*written, "summary.json"]
    summary = summary_dict(scenario, results, names)
    if artifacts:
        artifacts = dict(artifacts)
        for key in ("authority", "acceptance"):  # top-level keys of summary.json
            if key in artifacts:
                summary[key] = artifacts.pop(key)
        if artifacts:
            summary["artifacts"] = artifacts
    if extra:
        summary.update(extra)
    text = json.dumps(summary, indent=2, allow_nan=False) + "\n"
    out.stage_text("summary.json", text)  # staged last, so renamed last
    out.commit()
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
