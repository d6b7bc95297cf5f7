"""The process's environment as ``quad-ctrl`` needs it: a writable stdout, a working directory.

A full or closed stdout (``quad-ctrl list --json > /dev/full``) and a deleted working
directory end the command with one line on stderr and exit 74 (:data:`EXIT_IO`), never a
traceback or Python's "Exception ignored" at shutdown.
"""

from __future__ import annotations

import contextlib
import errno
import os
import sys
from typing import Any

from quad_ctrl.errors import QuadCtrlError, escape_text

__all__ = [
    "EnvironmentFailed",
    "GuardedStdout",
    "TolerantStderr",
    "check_cwd",
    "close_stdout",
    "open_std_fds",
]


class EnvironmentFailed(QuadCtrlError):
    """stdout cannot be written, or the working directory is gone (exit 74)."""


def _reason(exc: OSError) -> str:
    if exc.errno == errno.ENOSPC:
        return "no space left on the device"
    return escape_text(exc.strerror or type(exc).__name__)


class GuardedStdout:
    """A stdout whose write errors are :class:`EnvironmentFailed` (a stand-in for sys.stdout).

    A reader that left (EPIPE: ``| head``) is not an error: further output is dropped.
    """

    def __init__(self, stream: Any) -> None:
        self._stream = stream
        self.reader_left = False

    def _guard(self, exc: OSError) -> None:
        _silence(self._stream)
        if exc.errno == errno.EPIPE:
            self.reader_left = True
            return
        raise EnvironmentFailed(f"cannot write to stdout: {_reason(exc)}") from None

    def write(self, text: str) -> int:
        """Write ``text`` (dropped once the reader left)."""
        if self.reader_left:
            return len(text)
        if self._stream is None:  # started with stdout closed
            raise EnvironmentFailed("cannot write to stdout: it is closed")
        try:
            return int(self._stream.write(text))
        except OSError as exc:
            self._guard(exc)
            return len(text)

    def writelines(self, lines: Any) -> None:
        """Write each of ``lines``."""
        for line in lines:
            self.write(line)

    def flush(self) -> None:
        """Flush (dropped once the reader left)."""
        if self.reader_left or self._stream is None:
            return
        try:
            self._stream.flush()
        except OSError as exc:
            self._guard(exc)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


class TolerantStderr:
    """A stderr whose write errors are dropped: a lost diagnostic never changes the exit code.

    Started with descriptor 2 closed (``2>&-``, then /dev/null: :func:`open_std_fds`), Python's
    ``sys.stderr`` is None and ``print(file=None)`` would write to stdout; this writes to
    descriptor 2 instead.
    """

    def __init__(self, stream: Any) -> None:
        if stream is None:
            stream = open(2, "w", closefd=False, errors="backslashreplace")
        self._stream = stream

    def write(self, text: str) -> int:
        """Write ``text``; a full or broken stderr drops it."""
        try:
            return int(self._stream.write(text))
        except (OSError, ValueError):
            return len(text)

    def flush(self) -> None:
        """Flush; a full or broken stderr drops the buffer."""
        with contextlib.suppress(OSError, ValueError):
            self._stream.flush()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _silence(stream: Any) -> None:
    """Point the stream's descriptor at /dev/null and drop its buffer: no noise at shutdown."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        fd = stream.fileno()
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, fd)
        os.close(null)
    with contextlib.suppress(OSError, ValueError, AttributeError):
        stream.flush()  # the buffer goes to /dev/null now


def close_stdout() -> str | None:
    """Flush stdout at the end of a command; the error line if it cannot be written."""
    try:
        sys.stdout.flush()
    except EnvironmentFailed as exc:
        return str(exc)
    except OSError as exc:
        _silence(sys.stdout)
        return None if exc.errno == errno.EPIPE else f"cannot write to stdout: {_reason(exc)}"
    return None


def check_cwd() -> None:
    """EnvironmentFailed if the working directory no longer exists (deleted under us)."""
    try:
        os.getcwd()
    except OSError as exc:
        raise EnvironmentFailed(
            f"the working directory is gone ({_reason(exc)}); cd to an existing folder"
        ) from None


def open_std_fds() -> None:
    """Open /dev/null on a closed descriptor 0, 1 or 2 (``quad-ctrl >&-``).

    Otherwise the next file opened (the folder lock, an output) would get that number, and
    whatever writes to "stdout" (a child process too) would write into it.
    """
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)
