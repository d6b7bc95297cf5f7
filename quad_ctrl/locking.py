"""An advisory folder lock that doubles as the journal of the holder's temporary files.

``DIR/.quad_ctrl.lock`` is held with ``fcntl.flock(LOCK_EX | LOCK_NB)`` for the life of a
command. Its text names the holder and, before any temporary file is created, the holder's
per-process random marker and every other folder it will put temporaries in::

    quad_ctrl lock
    pid 12345
    marker 3f9a0c1d2e4b5a69
    tmpdir /home/me/recordings

A second writer fails at once with :class:`FolderLocked` (CLI exit 75, EX_TEMPFAIL) naming the
holder's pid. The next holder after a killed one reads the dead holder's markers and removes
exactly the temporaries that carry them: a file is never removed because its name merely looks
like a temporary. The lock file is removed when the holder releases it, so a folder written by
a command that finished holds no lock file.
"""

from __future__ import annotations

import errno
import fcntl
import os
import re
import secrets
from dataclasses import dataclass, field
from pathlib import Path

from quad_ctrl import signals
from quad_ctrl.errors import FolderLocked, OutputError

__all__ = ["LOCK_NAME", "MARKER", "FolderLock", "temp_pattern"]

LOCK_NAME = ".quad_ctrl.lock"
#: this process's marker; every temporary quad-ctrl creates carries it in its name
MARKER = secrets.token_hex(8)
_HEADER = "quad_ctrl lock"
_MAX_LOCK_BYTES = 1 << 20


def temp_pattern(marker: str) -> re.Pattern[str]:
    """Names of temporaries with ``marker``: ``.<stem>.<marker>.partial[.<ext>]`` (or ``.d``)."""
    return re.compile(r"^\..*\." + re.escape(marker) + r"\.partial(\.[A-Za-z0-9]+)?$")


@dataclass
class FolderLock:
    """The lock of one folder (which must exist).

    Attributes:
        folder: the locked folder.
        dead_markers: markers of an earlier holder that died without releasing.
        dead_dirs: extra folders where that holder had put temporaries.
    """

    folder: Path
    dead_markers: list[str] = field(default_factory=list)
    dead_dirs: list[Path] = field(default_factory=list)
    _fd: int | None = None

    @property
    def path(self) -> Path:
        """The lock file."""
        return self.folder / LOCK_NAME

    @signals.critical()
    def acquire(self) -> None:
        """Take the lock or raise FolderLocked (another live holder) / OutputError."""
        for _ in range(20):  # retry when the file was removed under us by a releasing holder
            try:
                fd = os.open(
                    self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644
                )
            except OSError as exc:
                raise OutputError(
                    f"{self.folder}: cannot create {LOCK_NAME}: {exc.strerror}"
                ) from None
            try:
                st = os.fstat(fd)
                if not _is_regular(st.st_mode):
                    raise OutputError(
                        f"{self.path}: not a regular file; quad-ctrl did not write it"
                    )
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError as exc:
                    if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                        raise OutputError(f"{self.path}: cannot lock: {exc.strerror}") from None
                    holder = _holder_pid(_read(fd))
                    raise FolderLocked(
                        f"{self.folder}: in use by another quad-ctrl process (pid {holder}); "
                        "wait for it to finish or choose another folder"
                    ) from None
                try:
                    same = os.stat(self.path, follow_symlinks=False).st_ino == st.st_ino
                except FileNotFoundError:
                    same = False
                if not same:
                    os.close(fd)
                    continue
                old = _read(fd)
                if old.strip() and not old.startswith(_HEADER):
                    fcntl.flock(fd, fcntl.LOCK_UN)
                    raise OutputError(
                        f"{self.path}: exists and quad-ctrl did not write it; remove it or "
                        "choose another folder"
                    )
                for line in old.splitlines():
                    key, _, value = line.partition(" ")
                    if key == "marker" and re.fullmatch(r"[0-9a-f]{16}", value):
                        self.dead_markers.append(value)
                    elif key == "tmpdir" and value.startswith("/"):
                        self.dead_dirs.append(Path(value))
                os.ftruncate(fd, 0)
                os.lseek(fd, 0, os.SEEK_SET)
                os.write(fd, f"{_HEADER}\npid {os.getpid()}\nmarker {MARKER}\n".encode())
                os.fsync(fd)
            except BaseException:
                os.close(fd)
                raise
            self._fd = fd
            return
        raise OutputError(f"{self.folder}: the lock file keeps changing; try again")

    @signals.critical()
    def note_tmpdir(self, folder: Path) -> None:
        """Journal ``folder`` as a place where temporaries will be created (before creating)."""
        assert self._fd is not None
        line = f"tmpdir {Path(folder).resolve()}\n"
        if line in _read(self._fd):
            return
        os.lseek(self._fd, 0, os.SEEK_END)
        os.write(self._fd, line.encode())
        os.fsync(self._fd)

    @signals.critical()
    def release(self) -> None:
        """Remove the lock file and release the lock (idempotent)."""
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)
        finally:
            os.close(self._fd)  # closing releases the flock
            self._fd = None

    @property
    def held(self) -> bool:
        """Whether this object holds the lock."""
        return self._fd is not None


def _is_regular(mode: int) -> bool:
    import stat

    return stat.S_ISREG(mode)


def _read(fd: int) -> str:
    os.lseek(fd, 0, os.SEEK_SET)
    data = os.read(fd, _MAX_LOCK_BYTES)
    return data.decode("utf-8", "replace")


def _holder_pid(text: str) -> str:
    m = re.search(r"^pid (\d+)$", text, re.MULTILINE)
    return m.group(1) if m else "unknown"
