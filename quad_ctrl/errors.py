"""The exception hierarchy: every error a user can cause is a QuadCtrlError with a clear message."""

from __future__ import annotations

import re

__all__ = [
    "ConfigError",
    "FolderLocked",
    "MixerError",
    "MuJoCoBindingError",
    "OutputError",
    "PluginError",
    "QuadCtrlError",
    "ResourceLimitError",
    "UnknownPluginError",
    "escape_text",
]


class QuadCtrlError(Exception):
    """Base class of quad_ctrl's errors."""


class ConfigError(QuadCtrlError):
    """A scenario or argument is invalid (CLI exit code 2).

    The message names the file, the key path and the bad value, with a line number when known.
    A scenario with several errors raises one ConfigError carrying all of them: ``messages``
    holds one line per error (``str(exc)`` joins them with newlines).

    Attributes:
        messages: every error message, the most telling first.
    """

    messages: tuple[str, ...]

    def __init__(self, *args: object) -> None:
        super().__init__(*args)
        self.messages = (str(args[0]),) if args else ()

    @classmethod
    def from_messages(cls, messages: list[str] | tuple[str, ...]) -> ConfigError:
        """One error carrying ``messages`` (at least one), e.g. every problem of a file."""
        if not messages:
            raise ValueError("ConfigError.from_messages needs at least one message")
        exc = cls("\n".join(messages))
        exc.messages = tuple(messages)
        return exc


class UnknownPluginError(ConfigError, KeyError):
    """A controller or disturbance name is not registered; the message lists the valid names."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class PluginError(ConfigError):
    """A plugin's own code raised (not a validation error) while its entry was checked (exit 2).

    The message names the scenario key, the plugin and the exception; in a sweep it makes that
    run ``controller_error`` instead of ending the sweep.
    """


class OutputError(QuadCtrlError):
    """An output folder or file cannot be used (CLI exit code 2)."""


class FolderLocked(QuadCtrlError):
    """Another quad-ctrl process holds the output folder's lock (CLI exit code 75, EX_TEMPFAIL)."""


class ResourceLimitError(ConfigError):
    """A run or sweep would exceed a stated cap (rows, physics steps, memory or disk; exit 2).

    The message gives the estimate, the cap and the flag that raises it.
    """


class MuJoCoBindingError(QuadCtrlError):
    """The installed mujoco is not one quad_ctrl's C binding was written for (CLI exit code 2).

    The message names the installed and the supported versions, or the struct that differs.
    """


class MixerError(QuadCtrlError, ValueError):
    """A mixer request is non-finite or the allocation is singular."""


_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e\u2066-\u2069]")


def escape_text(text: object) -> str:
    r"""``text`` with control characters escaped (``\x1b``, ``\u202e``), newlines and tabs kept.

    Every message quad-ctrl prints goes through this, so a scenario key or file name holding
    terminal escape sequences is shown, not executed by the terminal.
    """

    def esc(m: re.Match[str]) -> str:
        c = ord(m.group(0))
        return f"\\x{c:02x}" if c < 0x100 else f"\\u{c:04x}"

    return _CONTROL.sub(esc, str(text))
