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
:mod:`~quad_ctrl.outputs.recording`    Rerun recordings (also ``quad_ctrl.recording``)
:mod:`~quad_ctrl.outputs.video`        offscreen videos (also ``quad_ctrl.video``)
:mod:`~quad_ctrl.outputs.plots`        a run's figures (also ``quad_ctrl.plots``)
:mod:`~quad_ctrl.outputs.figstyle`     rules every figure follows (also ``quad_ctrl.figstyle``)
=====================================  ==========================================================

This package re-exports, on first use (PEP 562), every name the single module
``quad_ctrl.outputs`` held, so ``import quad_ctrl.outputs.figstyle`` stays as light as it was.
Assigning one of these names here (``monkeypatch.setattr``) also sets it in the submodule that
uses it. The recording, video and figure modules are not re-exported: import them by name.
"""

import importlib

from quad_ctrl._compat import forward_patches

#: every name the single module ``quad_ctrl.outputs`` held, and the submodule holding it now
_LAZY = {
    "CSV_COLUMNS": "csvfile",
    "ROTOR_COLUMNS": "csvfile",
    "_csv_text": "csvfile",
    "_or_zeros": "csvfile",
    "csv_columns": "csvfile",
    "write_csv": "csvfile",
    "write_csvs": "csvfile",
    "_UMASK": "fileio",
    "_fsync_write": "fileio",
    "_hash_file": "fileio",
    "_COUNTER": "folder",
    "_OPEN": "folder",
    "OutputDir": "folder",
    "close_all": "folder",
    "generation": "folder",
    "MANIFEST": "manifest",
    "_MAX_MANIFEST_BYTES": "manifest",
    "SCHEMA_VERSION": "summary",
    "_jsonable": "summary",
    "summary_dict": "summary",
    "versions": "summary",
    "write_summary": "summary",
    "format_table": "table",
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

forward_patches(__name__)
