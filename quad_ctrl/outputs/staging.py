"""Staging: every output is written under a marked temporary name and renamed by the commit.

These methods are part of :class:`quad_ctrl.outputs.folder.OutputDir`.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable
from pathlib import Path

from quad_ctrl import signals
from quad_ctrl.errors import OutputError, escape_text
from quad_ctrl.locking import MARKER
from quad_ctrl.outputs.fileio import _fsync_write, _hash_file


class _StagingMixin:
    """Temporaries for outputs inside the folder, named files elsewhere and whole folders."""

    @signals.critical()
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

    def write_text(self, name: str, text: str) -> Path:
        """Atomically write (stage and commit now) text file ``name``."""
        self.stage_text(name, text)
        self.commit_one(name)
        return self.path / self._key(name)

    @signals.critical()
    def stage_external(self, path: str | Path, option: str) -> Path:
        """A temporary for a file named by ``option`` (``--rrd``, ``--video``) anywhere.

        Inside this folder it is staged like any output; elsewhere it may replace only a file
        this folder's manifest lists with the same size and sha256. The temporary is made in
        this folder when the target is on the same file system (the usual case), else beside
        the target.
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
        if os.stat(parent).st_dev == os.stat(self.path).st_dev:
            # staged inside this folder (renamed across folders on one file system: atomic),
            # so a kill leaves nothing outside --out and recovery never deletes outside it
            n = sum(1 for v in self._staged.values() if v[2])
            tmp = self.path / f".external{n}.{target.stem}.{MARKER}.partial{target.suffix}"
        else:  # another file system: beside the target (journaled, never deleted by recovery)
            self._lock.note_tmpdir(parent)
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

    def sub_key(self, path: str | Path) -> str | None:
        """The key of ``path`` if it names a folder strictly inside this one, else None.

        A run's ``--plots OUT/figures`` is written through ``OUT`` (as ``plot`` writes there):
        its figures are the run's own outputs, listed in its manifest, not a foreign folder.
        """
        target = Path(path)
        for here, there in ((self.path.absolute(), target.absolute()), (None, None)):
            if here is None:  # the same folder reached another way (a symlink, "..")
                here = Path(os.path.realpath(self.path))
                there = Path(os.path.realpath(target))
            try:
                rel = there.relative_to(here)
            except ValueError:
                continue
            if rel.parts and ".." not in rel.parts:
                return self._key(rel)
        return None

    @signals.critical()
    def stage_dir(self) -> Path:
        """A temporary folder for a writer that writes whole folders; see :meth:`adopt_dir`."""
        d = self.path / f".stage{len(self._stage_dirs)}.{MARKER}.partial.d"
        if d.exists():
            shutil.rmtree(d)
        d.mkdir()
        self._stage_dirs.append(d)
        return d

    @signals.critical()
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
