"""The output folder: safe, atomic, locked, owned through its manifest (:class:`OutputDir`).

Safety rules: :class:`OutputDir` (a file is quad-ctrl's only if the folder's manifest,
``.quad_ctrl-outputs.json``, lists it; others are never overwritten or deleted; every output is
staged under a temporary name and renamed when complete, the summary last; a lock).
"""

from __future__ import annotations

import itertools
import os
import shutil
import weakref
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from quad_ctrl import signals
from quad_ctrl.errors import OutputError, escape_text
from quad_ctrl.locking import LOCK_NAME, FolderLock
from quad_ctrl.outputs.fileio import _UMASK, _hash_file, remove_if_empty
from quad_ctrl.outputs.manifest import MANIFEST, _ManifestMixin
from quad_ctrl.outputs.staging import _StagingMixin

__all__ = ["OutputDir", "close_all", "generation"]


#: commands drawn from another's outputs: its commit removes theirs too (stale figures of a run)
_DERIVED: dict[str, tuple[str, ...]] = {"run": ("plot",)}


class OutputDir(_ManifestMixin, _StagingMixin):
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
            removes this command's earlier outputs that it did not write again, and those of
            the commands drawn from it (:data:`_DERIVED`: a ``run`` removes ``plot``'s stale
            figures), never another command's.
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
        self._made_dirs: list[str] = []  # sub-folders this command created (prepare_dir)
        self._lock: FolderLock | None = None
        self.committed = False
        self.generation = next(_COUNTER)
        with signals.critical():  # the lock taken and the folder listed as open, or neither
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

    # ---------------------------------------------------------------------------- manifest
    # _read_manifest, _format1, _recover, _scan, save_manifest: quad_ctrl.outputs.manifest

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

    def still_ours(self, key: str) -> bool:
        """Whether listed file ``key`` is still what quad-ctrl wrote (its sha256 matches).

        Entries without a hash (listed before written, or of the format-1 manifest) count as
        ours: quad-ctrl made the name, nothing records a later edit.
        """
        entry = self.files.get(key)
        target = self.path / key
        if entry is None or not target.is_file() or target.is_symlink():
            return False
        if "sha256" not in entry:
            return True
        size, digest = _hash_file(target)
        return size == entry.get("size") and digest == entry["sha256"]

    def claim(self, names: Iterable[str]) -> None:
        """Refuse (OutputError) if any name would overwrite a file that is not this command's.

        Refused: a file quad-ctrl did not write, or one edited since it wrote it (never
        overwritten, not even with ``force``); a file another command wrote (``run`` and
        ``sweep`` in one folder), unless ``force``.
        """
        clash, edited, other = [], [], []
        for name in names:
            key = self._key(name)
            final = self.path / key
            if final.is_dir() and not final.is_symlink():
                clash.append(f"{key} (a folder)")
            elif not os.path.lexists(final):
                continue
            elif key not in self.files:
                clash.append(key)
            elif not self.still_ours(key):
                edited.append(key)
            elif self.files[key].get("command", "run") != self.command and not self.force:
                other.append(f"{key} (written by {self.files[key].get('command', 'run')})")
        if clash:
            raise self._err(
                f"would overwrite {', '.join(escape_text(c) for c in clash)}, which quad-ctrl "
                "did not write (never overwritten, not even with --force)"
            )
        if edited:
            raise self._err(
                f"would overwrite {', '.join(escape_text(c) for c in edited)}, changed since "
                "quad-ctrl wrote it (never overwritten, not even with --force); move it away "
                "or choose another folder"
            )
        if other:
            raise self._err(
                f"would overwrite {', '.join(escape_text(c) for c in other)}, another "
                f"command's output; choose another folder or pass --force to replace it"
            )

    @signals.critical()
    def declare(self, names: Iterable[str]) -> None:
        """Claim ``names`` and list them as quad-ctrl's now (before they are written)."""
        keys = [self._key(n) for n in names]
        self.claim(keys)
        for k in keys:
            self.files.setdefault(k, {"command": self.command, "pending": True})
            self._declared.add(k)
        self.save_manifest()

    @signals.critical()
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
                d.mkdir()
                self.dirs.add(sub)
                self._made_dirs.append(sub)
                changed = True
        if changed:
            self.save_manifest()
        return d

    # ----------------------------------------------------------------------------- staging
    # stage, is_staged, stage_text, stage_external, temp_for, stage_dir, adopt_dir:
    # quad_ctrl.outputs.staging

    # ------------------------------------------------------------------------------ commit
    @signals.critical()
    def commit_one(self, name: str, *, record: bool = True) -> None:
        """Rename one staged output into place now (a sweep chunk, a single file)."""
        key = self._key(name)
        if record and key not in self.files:
            self.files[key] = {"command": self.command, "pending": True}
            self.save_manifest()  # listed before it has its final name
        self._rename(key)
        if record:
            self.save_manifest()

    @signals.critical()
    def _rename(self, key: str) -> None:
        tmp, final, external = self._staged.pop(key)
        os.chmod(tmp, 0o666 & ~_UMASK)
        size, digest = _hash_file(tmp)
        os.replace(tmp, final)
        entry = {"size": size, "sha256": digest, "command": self.command}
        (self.external if external else self.files)[key] = entry
        self._written.add(key)

    @signals.critical()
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
            if entry.get("command", "run") not in (self.command, *_DERIVED.get(self.command, ())):
                continue
            if not self._inside(target):
                continue
            if self.still_ours(key):
                target.unlink(missing_ok=True)
                remove_if_empty(target.parent, self.path)
            if not os.path.lexists(target) or not self.still_ours(key):
                del self.files[key]  # gone, or the user's now (edited): never deleted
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

    # ---------------------------------------------------------------------------- rollback
    @signals.critical()
    def rollback(self) -> None:
        """Remove every temporary, release the lock, remove created folders if empty.

        Files already committed stay.
        """
        for tmp, _, _ in self._staged.values():
            if tmp.is_file() and not tmp.is_symlink():
                tmp.unlink(missing_ok=True)
        self._staged.clear()
        self._cleanup()

    @signals.critical()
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
        if not self.committed:
            self._undo_made_dirs()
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


signals.register_cleanup(close_all)  # a signal that ends the process rolls every folder back
