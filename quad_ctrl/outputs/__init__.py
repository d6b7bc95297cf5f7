"""Run outputs: the output folder, the per-controller CSV, summary.json, recordings, figures.

Modules, one job each:

=====================================  ==========================================================
:mod:`~quad_ctrl.outputs.folder`       :class:`OutputDir`: a locked folder owned through its
                                       manifest; :func:`generation`, :func:`close_all`
:mod:`~quad_ctrl.outputs.manifest`     reading (format 1 and 2), recovery and saving of the
                                       manifest ``.quad_ctrl-outputs.json``
:mod:`~quad_ctrl.outputs.staging`      marked temporaries, renamed into place by the commit
:mod:`~quad_ctrl.outputs.fileio`       fsync'd writes, hashes, the umask
:mod:`~quad_ctrl.outputs.csvfile`      the CSV columns (with units) and writers
:mod:`~quad_ctrl.outputs.summary`      summary.json and the versions that fix a run's numbers
:mod:`~quad_ctrl.outputs.table`        the comparison table printed on the terminal
:mod:`~quad_ctrl.outputs.recording`    Rerun recordings
:mod:`~quad_ctrl.outputs.video`        offscreen videos
:mod:`~quad_ctrl.outputs.plots`        a run's figures
:mod:`~quad_ctrl.outputs.figdata`      a run's plotted series, from results or a run folder
:mod:`~quad_ctrl.outputs.figrun`       which figures a run gets; position path, moving RMS
:mod:`~quad_ctrl.outputs.figstyle`     rules every figure follows: styles, units
:mod:`~quad_ctrl.outputs.figrange`     a figure's axis range: the bulk, and an inset beyond
:mod:`~quad_ctrl.outputs.figkeys`      scenario keys in figures: file names, units
=====================================  ==========================================================

The names in ``__all__`` (the package's public API) are imported on first use (PEP 562), so
``import quad_ctrl.outputs.figstyle`` stays light; everything else is imported from the module
that defines it.
"""

import importlib

#: the public names, and the submodule defining each
_LAZY = {
    "CSV_COLUMNS": "csvfile",
    "csv_columns": "csvfile",
    "write_csv": "csvfile",
    "OutputDir": "folder",
    "MANIFEST": "manifest",
    "summary_dict": "summary",
}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = ["CSV_COLUMNS", "MANIFEST", "OutputDir", "csv_columns", "summary_dict", "write_csv"]
