"""Monte Carlo and grid sweeps of a base scenario, batched, streamed to parquet, resumable.

A sweep file (``sweeps/*.toml``) names a base scenario, a seed, a run count, the controllers
and the parameters to vary. Every run's parameters are drawn up front from one generator seeded
by the sweep (so chunking, resuming or the thread count never change the table); runs go
through :func:`quad_ctrl.batch.run_many` chunk by chunk, and each finished chunk is written to
``DIR/.chunks/`` (atomically) before the next starts, so memory stays flat and ``--resume``
skips finished chunks.

Modules, one job each:

=================================================  ==============================================
:mod:`~quad_ctrl.studies.sweep.schema`             the sweep file, its loading and validation
:mod:`~quad_ctrl.studies.sweep.draws`              every run's parameters and its scenario
:mod:`~quad_ctrl.studies.sweep.chunks`             chunk names, schema, verification, identity
:mod:`~quad_ctrl.studies.sweep.run`                running the chunks (here or on Dask), resume
:mod:`~quad_ctrl.studies.sweep.table`              runs.parquet / runs.csv and summary statistics
:mod:`~quad_ctrl.studies.sweep.plotting`           the sweep's figures
:mod:`~quad_ctrl.studies.sweep.scheduler`          Dask schedulers: address check, probe, client
=================================================  ==============================================

This package (also ``quad_ctrl.sweep``) re-exports every name the single module held;
assigning one here (``monkeypatch.setattr(quad_ctrl.sweep, "figures", ...)``) also sets it in
the submodule that uses it.
"""

from quad_ctrl._compat import forward_patches
from quad_ctrl.studies.sweep.chunks import _chunk_key as _chunk_key
from quad_ctrl.studies.sweep.chunks import _chunk_name as _chunk_name
from quad_ctrl.studies.sweep.chunks import _chunk_ok as _chunk_ok
from quad_ctrl.studies.sweep.chunks import _digest as _digest
from quad_ctrl.studies.sweep.chunks import _schema as _schema
from quad_ctrl.studies.sweep.chunks import _sweep_jobs as _sweep_jobs
from quad_ctrl.studies.sweep.chunks import sweep_identity as sweep_identity
from quad_ctrl.studies.sweep.draws import _PART as _PART
from quad_ctrl.studies.sweep.draws import _apply as _apply
from quad_ctrl.studies.sweep.draws import draw as draw
from quad_ctrl.studies.sweep.draws import scenario_for as scenario_for
from quad_ctrl.studies.sweep.plotting import figures as figures
from quad_ctrl.studies.sweep.plotting import stage_figures as stage_figures
from quad_ctrl.studies.sweep.run import _model_swept as _model_swept
from quad_ctrl.studies.sweep.run import _run_chunk as _run_chunk
from quad_ctrl.studies.sweep.run import _run_sweep as _run_sweep
from quad_ctrl.studies.sweep.run import _success as _success
from quad_ctrl.studies.sweep.run import run_sweep
from quad_ctrl.studies.sweep.scheduler import _ADDRESS as _ADDRESS
from quad_ctrl.studies.sweep.scheduler import SCHEDULER_TIMEOUT_S as SCHEDULER_TIMEOUT_S
from quad_ctrl.studies.sweep.scheduler import _probe_scheduler as _probe_scheduler
from quad_ctrl.studies.sweep.scheduler import open_scheduler as open_scheduler
from quad_ctrl.studies.sweep.scheduler import require_cluster as require_cluster
from quad_ctrl.studies.sweep.schema import _MAX_SWEEP_BYTES as _MAX_SWEEP_BYTES
from quad_ctrl.studies.sweep.schema import MAX_RUNS as MAX_RUNS
from quad_ctrl.studies.sweep.schema import METRICS as METRICS
from quad_ctrl.studies.sweep.schema import Parameter as Parameter
from quad_ctrl.studies.sweep.schema import Success as Success
from quad_ctrl.studies.sweep.schema import Sweep as Sweep
from quad_ctrl.studies.sweep.schema import SweepFile, load_sweep
from quad_ctrl.studies.sweep.schema import _Strict as _Strict
from quad_ctrl.studies.sweep.schema import _with_duration as _with_duration
from quad_ctrl.studies.sweep.schema import total_runs as total_runs
from quad_ctrl.studies.sweep.table import collect as collect

__all__ = ["SweepFile", "load_sweep", "run_sweep"]

forward_patches(__name__)
