"""The ``quad-ctrl`` command line: run, list, validate, bench.

Exit codes: 0 every run completed; 1 a run ended abnormally; 2 bad input (scenario, arguments,
paths, caps); 74 stdout cannot be written (full, closed) or the working directory is gone; 75 the
output folder is locked by another quad-ctrl process (its pid is named); 130 interrupted
(SIGINT); 143 terminated (SIGTERM).

Modules: :mod:`~quad_ctrl.cli.parser` (the argument parser), one per command
(:mod:`~quad_ctrl.cli.run`, :mod:`~quad_ctrl.cli.sweep`, :mod:`~quad_ctrl.cli.analyze`,
:mod:`~quad_ctrl.cli.plot`, :mod:`~quad_ctrl.cli.catalog` for ``list`` and ``validate``,
:mod:`~quad_ctrl.cli.bench`) and :mod:`~quad_ctrl.cli.exits` (the codes). Each command imports
what it needs when it runs, so importing this package stays light (no MuJoCo): the signal
handlers are installed before anything heavy loads. ``python -m quad_ctrl.cli`` runs
:func:`entry` (``__main__.py``).
"""

from __future__ import annotations

import contextlib
import errno
import sys

from quad_ctrl import progress
from quad_ctrl.cli.analyze import _cmd_analyze
from quad_ctrl.cli.bench import _cmd_bench
from quad_ctrl.cli.catalog import _cmd_list, _cmd_validate
from quad_ctrl.cli.compare import _cmd_compare
from quad_ctrl.cli.exits import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_IO, EXIT_LOCKED
from quad_ctrl.cli.parser import _parser
from quad_ctrl.cli.plot import _cmd_plot
from quad_ctrl.cli.report import _cmd_report
from quad_ctrl.cli.run import _cmd_run
from quad_ctrl.cli.sweep import _cmd_sweep
from quad_ctrl.cli.tune import _cmd_tune
from quad_ctrl.errors import ConfigError, QuadCtrlError

__all__ = ["main"]


def entry() -> None:
    """The ``quad-ctrl`` console script: :func:`main`, then exit with its code.

    Here a SIGINT/SIGTERM acts at once (:func:`quad_ctrl.signals.install` with
    ``act_at_once``): whatever runs (a plugin's Python, an import, a figure, a render), the
    open outputs roll back, the lock is released and the process ends with 130 / 143 within the
    signal's arrival. The handlers stay installed to the end of the process.
    """
    from quad_ctrl.cli.streams import GuardedStdout, TolerantStderr, close_stdout, open_std_fds

    open_std_fds()
    sys.stdout = GuardedStdout(sys.stdout)  # type: ignore[assignment]
    sys.stderr = TolerantStderr(sys.stderr)  # type: ignore[assignment]
    code = main(restore_handlers=False, act_at_once=True)
    failed = close_stdout()
    if failed is not None:
        with contextlib.suppress(OSError):
            print(f"quad-ctrl: error: {failed}", file=sys.stderr)
        code = EXIT_IO
    sys.exit(code)


def main(
    argv: list[str] | None = None, *, restore_handlers: bool = True, act_at_once: bool = False
) -> int:
    """Entry point of ``quad-ctrl``; returns the exit code.

    ``restore_handlers`` puts back the caller's SIGINT/SIGTERM handlers on return (for
    in-process callers such as tests; the console script keeps ours). ``act_at_once``: a signal
    ends the process from its handler (the console script); otherwise it is a flag polled at
    safe points, and :func:`main` returns 130 / 143.
    """
    from quad_ctrl import signals

    # first: a signal from here on acts (or is a flag), never a traceback
    installed = signals.install(act_at_once=act_at_once)
    try:
        return _main(argv)
    except signals.Interrupted as exc:
        print(signals.message(exc.signum), file=sys.stderr)
        return signals.exit_code(exc.signum)
    except KeyboardInterrupt:
        print("quad-ctrl: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if installed and restore_handlers:
            signals.restore()


#: errors of the machine, not of the input or the code: a write failed (exit 74)
_ENVIRONMENT_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EROFS, errno.EFBIG})


def _main(argv: list[str] | None) -> int:
    from quad_ctrl import signals
    from quad_ctrl.cli.streams import EnvironmentFailed, _reason, check_cwd
    from quad_ctrl.errors import FolderLocked, escape_text

    parser = _parser()
    if not (sys.argv[1:] if argv is None else argv):
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    try:
        args = parser.parse_args(argv)
        check_cwd()  # every command resolves paths against it
        quiet_before = progress.is_quiet()
        progress.set_quiet(quiet_before or args.quiet)
        handler = {
            "run": _cmd_run,
            "plot": _cmd_plot,
            "sweep": _cmd_sweep,
            "tune": _cmd_tune,
            "report": _cmd_report,
            "compare": _cmd_compare,
            "analyze": _cmd_analyze,
            "list": _cmd_list,
            "validate": _cmd_validate,
            "bench": _cmd_bench,
        }
        from quad_ctrl import compile_notice, mjlog
        from quad_ctrl.outputs import folder

        mjlog.install()  # MuJoCo's warnings into our messages, never MUJOCO_LOG.TXT
        compile_notice.install()  # a line whenever numba compiles (a first run is not silent)
        since = folder.generation()
        try:
            code = handler[args.cmd](args)
        finally:
            progress.set_quiet(quiet_before)
            folder.close_all(since)  # a folder not committed: temporaries gone, lock released
        signals.raise_if_requested()  # a signal during the last step still ends 130 / 143
        return code
    except EnvironmentFailed as exc:
        signals.raise_if_requested()
        print(f"quad-ctrl: error: {exc}", file=sys.stderr)
        return EXIT_IO
    except ConfigError as exc:
        signals.raise_if_requested()  # an error caused by the signal (a cut wait) ends 130 / 143
        for message in exc.messages or (str(exc),):  # every error of a file, one per line
            print(f"quad-ctrl: error: {escape_text(message)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except FolderLocked as exc:
        signals.raise_if_requested()
        print(f"quad-ctrl: error: {escape_text(exc)}", file=sys.stderr)
        return EXIT_LOCKED
    except QuadCtrlError as exc:  # OutputError and the rest
        signals.raise_if_requested()
        print(f"quad-ctrl: error: {escape_text(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        if exc.errno not in _ENVIRONMENT_ERRNOS:
            raise  # not the machine's fault: a bug, which a traceback should show
        # the machine failed a write (a full disk, quota, I/O): the folder was rolled back
        # (quad_ctrl.outputs.folder.close_all above), one line and EX_IOERR
        signals.raise_if_requested()
        where = f": {escape_text(exc.filename)}" if exc.filename else ""
        print(f"quad-ctrl: error: {_reason(exc)}{where}; nothing was kept", file=sys.stderr)
        return EXIT_IO
