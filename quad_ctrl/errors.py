"""The exception hierarchy: every error a user can cause is a QuadCtrlError with a clear message."""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "MixerError",
    "OutputError",
    "QuadCtrlError",
    "UnknownPluginError",
]


class QuadCtrlError(Exception):
    """Base class of quad_ctrl's errors."""


class ConfigError(QuadCtrlError):
    """A scenario or argument is invalid (CLI exit code 2).

    The message names the file, the key path and the bad value, with a line number when known.
    """


class UnknownPluginError(ConfigError, KeyError):
    """A controller or disturbance name is not registered; the message lists the valid names."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class OutputError(QuadCtrlError):
    """An output folder or file cannot be used (CLI exit code 2)."""


class MixerError(QuadCtrlError, ValueError):
    """A mixer request is non-finite or the allocation is singular."""
