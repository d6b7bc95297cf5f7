"""The manifest of an output folder: reading it (and format 1), recovery after a kill, saving.

The manifest (``.quad_ctrl-outputs.json``) is the record of which files are quad-ctrl's; see
:class:`quad_ctrl.outputs.folder.OutputDir`, which these methods are part of.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import sys
from pathlib import Path
from typing import Any

from quad_ctrl import signals
from quad_ctrl.errors import OutputError, escape_text
from quad_ctrl.locking import LOCK_NAME, MARKER, temp_pattern
from quad_ctrl.outputs import strictjson
from quad_ctrl.outputs.fileio import _fsync_write, _hash_file

__all__ = ["MANIFEST", "only_manifest"]

MANIFEST = ".quad_ctrl-outputs.json"
_MAX_MANIFEST_BYTES = 64 << 20


class _ManifestMixin:
    """Manifest reading, recovery, the scan for foreign files and saving (of :class:`OutputDir`)."""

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
        except (OSError, ValueError, AttributeError, TypeError, RecursionError, OutputError):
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

    @signals.critical()
    def _recover(self) -> None:
        """Remove the temporaries of a killed earlier holder: exactly those with its marker.

        Only inside this folder and its own sub-folders (real folders inside it, never through
        a symlink): quad-ctrl never deletes outside ``--out``. A temporary the dead holder left
        beside a ``--rrd``/``--video`` file elsewhere (only when that is on another file
        system) is named in a warning for the user to remove.
        """
        assert self._lock is not None
        root = os.path.realpath(self.path)
        folders = [self.path]
        for d in sorted(self.dirs):
            sub = self.path / d
            real = os.path.realpath(sub)
            if sub.is_dir() and os.path.commonpath([root, real]) == root and real != root:
                folders.append(sub)
        for marker in self._lock.dead_markers:
            pat = temp_pattern(marker)
            for folder in folders:
                if not folder.is_dir() or folder.is_symlink():
                    continue
                for e in folder.iterdir():
                    if not pat.match(e.name) or e.is_symlink():
                        continue
                    if e.is_file():
                        e.unlink(missing_ok=True)
                    elif e.is_dir() and e.name.endswith(".partial.d"):
                        shutil.rmtree(e, ignore_errors=True)
            for folder in self._lock.dead_dirs:
                if os.path.commonpath([root, os.path.realpath(folder)]) == root:
                    continue  # inside: handled above
                left = sorted(e for e in _listdir(folder) if pat.match(e.name))
                for e in left:
                    print(
                        f"quad-ctrl: warning: {escape_text(e)} may be a temporary of a killed "
                        "quad-ctrl; it is outside the output folder, so it is left for you to "
                        "remove",
                        file=sys.stderr,
                    )

    def _scan(self) -> None:
        present = {e.name for e in self.path.iterdir()}
        holding = {n.split("/", 1)[0] for n in self.files}  # folders holding a listed file
        adopted = {n for n in sorted(present - holding) if self._adopt_plots(n)}
        ours = holding | {d.split("/", 1)[0] for d in self.dirs} | {MANIFEST, LOCK_NAME}
        self.foreign = present - ours - adopted
        if self.foreign and not self.force:
            listed = ", ".join(escape_text(n) for n in sorted(self.foreign)[:5])
            raise self._err(
                f"folder holds files quad-ctrl did not write ({listed}); choose an empty folder "
                "or pass --force (other files are never touched)"
            )

    def _adopt_plots(self, name: str) -> bool:
        """Own sub-folder ``name`` if it is the figures of an earlier ``run --plots OUT/name``.

        quad-ctrl 0.8.0 wrote them as an output folder of their own (its own manifest), which
        the next run into OUT took for a foreign folder. Adopted only exactly that: a folder
        holding its manifest and the PNG files it lists as ``run``'s, each unchanged (sha256),
        nothing else; they become this folder's (the manifest too, removed as a stale output).
        """
        d = self.path / name
        m = d / MANIFEST
        try:
            if d.is_symlink() or not d.is_dir() or m.is_symlink() or not m.is_file():
                return False
            if m.stat().st_size > 1 << 20:
                return False
            files = json.loads(m.read_text("utf-8")).get("files", {})
            listing = {e.name for e in d.iterdir()}
        except (OSError, ValueError, AttributeError):
            return False
        if not isinstance(files, dict) or listing != {*files, MANIFEST}:
            return False
        entries: dict[str, dict[str, Any]] = {}
        for k, v in files.items():
            f = d / str(k)
            if not (str(k).endswith(".png") and "/" not in str(k) and isinstance(v, dict)):
                return False
            if v.get("command") != "run" or f.is_symlink() or not f.is_file():
                return False
            size, digest = _hash_file(f)
            if (size, digest) != (v.get("size"), v.get("sha256")):
                return False  # edited since: the user's now
            entries[f"{name}/{k}"] = {"size": size, "sha256": digest, "command": "run"}
        size, digest = _hash_file(m)
        entries[f"{name}/{MANIFEST}"] = {"size": size, "sha256": digest, "command": "run"}
        self.files.update(entries)
        self.dirs.add(name)
        return True

    def _undo_made_dirs(self) -> None:
        """Undo a failed command's folders: nothing half-written is left.

        The sub-folders it made go if empty, and so does the manifest of a folder it made
        that now holds nothing else.
        """
        for sub in reversed(self._made_dirs):
            try:
                (self.path / sub).rmdir()
            except OSError:
                continue
            self.dirs.discard(sub)
        self._made_dirs.clear()
        if self._created and only_manifest(self.path):
            (self.path / MANIFEST).unlink(missing_ok=True)

    @signals.critical()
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
        _fsync_write(tmp, (strictjson.dumps(data, indent=2) + "\n").encode())
        os.replace(tmp, self.path / MANIFEST)


def _listdir(folder: Path) -> list[Path]:
    try:
        return [e for e in Path(folder).iterdir() if e.is_file() and not e.is_symlink()]
    except OSError:
        return []


def only_manifest(path: Path) -> bool:
    """Whether folder ``path`` holds nothing but quad-ctrl's manifest (of no file)."""
    try:
        return {e.name for e in path.iterdir()} == {MANIFEST}
    except OSError:
        return False
