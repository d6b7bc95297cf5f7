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
from quad_ctrl.outputs.fileio import _fsync_write

__all__ = ["MANIFEST"]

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
        ours = {n.split("/", 1)[0] for n in self.files} | {d.split("/", 1)[0] for d in self.dirs}
        ours |= {MANIFEST, LOCK_NAME}
        self.foreign = {e.name for e in self.path.iterdir()} - ours
        if self.foreign and not self.force:
            listed = ", ".join(escape_text(n) for n in sorted(self.foreign)[:5])
            raise self._err(
                f"folder holds files quad-ctrl did not write ({listed}); choose an empty folder "
                "or pass --force (other files are never touched)"
            )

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
