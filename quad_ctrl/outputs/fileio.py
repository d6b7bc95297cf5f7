"""Low-level file writing shared by the output writers: the umask, fsync'd writes, hashes."""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable
from pathlib import Path

#: the process's umask, read once (files are renamed into place with mode 0o666 & ~umask)
_UMASK = os.umask(0o022)
os.umask(_UMASK)


def _hash_file(path: Path) -> tuple[int, str]:
    """Size [bytes] and sha256 of a file."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        while block := fh.read(1 << 20):
            h.update(block)
            size += len(block)
    return size, h.hexdigest()


def _fsync_write(path: Path, data: bytes | Iterable[bytes]) -> None:
    """Write ``data`` (bytes, or chunks of bytes) to ``path`` and fsync it."""
    with open(path, "wb") as fh:
        if isinstance(data, bytes):
            fh.write(data)
        else:
            for chunk in data:
                fh.write(chunk)
        fh.flush()
        os.fsync(fh.fileno())


def remove_if_empty(folder: Path, root: Path) -> None:
    """Remove ``folder`` and its empty parents below ``root`` (left by removed outputs)."""
    root = root.absolute()
    folder = folder.absolute()
    while folder != root and root in folder.parents:
        try:
            folder.rmdir()
        except OSError:  # not empty (a foreign file stays), or gone
            return
        folder = folder.parent
