"""Exit codes of ``quad-ctrl`` (see :mod:`quad_ctrl.cli`)."""

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INTERRUPTED",
    "EXIT_IO",
    "EXIT_LOCKED",
    "EXIT_OK",
    "EXIT_RUN_FAILED",
    "EXIT_TERMINATED",
]

EXIT_OK, EXIT_RUN_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143
#: another quad-ctrl process holds the output folder's lock (EX_TEMPFAIL: try again later)
EXIT_LOCKED = 75
#: the environment failed the command: stdout cannot be written (full disk, closed), or the
#: working directory was deleted (EX_IOERR)
EXIT_IO = 74
