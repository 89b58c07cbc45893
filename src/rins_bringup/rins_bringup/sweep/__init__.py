"""
``rins sweep``: Monte Carlo and scheme sweeps as tasks on ``dask.distributed``.

Every run of the sweep (one scheme, mounting and seed) is one batch simulation through the
code of ``rins simulate`` (:func:`simulate_summary`: ``build_run_config``, then
``batch_cli.execute_run``, then ``report.summary_dict``), submitted as a task to a Dask
cluster: a :class:`~distributed.LocalCluster` on this machine by default (one process per
core, one thread each), or an existing cluster with ``--scheduler ADDRESS``. The configurations
are built and validated on the client, before anything is submitted, and go to the workers as
pickled :class:`~rins_core.batch.RunConfig` objects, so workers need the code, not the files.

Results store, under ``--out DIR``:

- ``runs/<run_id>.parquet``: one row per run, written as the run finishes. ``run_id`` hashes
  the run's key (scheme, mount, errors, seed, hours, rate_hz and the SHA-256 of the params
  file and of a scheme file), so re-running the same sweep skips the runs that finished
  ``ok`` and an interrupted sweep resumes. Failed runs are run again on the next sweep.
- ``results.parquet``: all rows together (rewritten at the end and by ``--aggregate-only``).
- ``aggregate.csv``, ``final_errors.png``, ``envelopes.png``: statistics and plots.

The runs that differ only in seed (and drawn errors) share their truth: they go to a
worker in groups (:func:`~rins_bringup.sweep.execute.truth_groups`) that compute each chunk
of the truth once (:func:`rins_core.batch.run_batch_group`), with each run's figures bit
for bit those of its own run (``--no-shared-truth`` runs them one by one). The runs of a
group also share their encoder readings and the truth at the output times, and (without a
filter) reduce their error series as the chunks come
(:func:`rins_core.batch.run_batch_group_reduced`), so a worker's memory does not grow with
the runs' length. A group's rows are stored when it ends.

A run that fails is resubmitted once; if it fails again it is recorded with ``status`` =
``failed``, its error text and ``attempts`` = 2, and the sweep carries on.

Modules, in the order a sweep uses them: :mod:`.plan` (options to validated runs),
:mod:`.task` (what a worker does for one run), :mod:`.execute` (the cluster and the
retries), :mod:`.store` (the Parquet rows), :mod:`.aggregate` (statistics and figures) and
:mod:`.command` (the ``rins sweep`` options).
"""

from rins_bringup.sweep.aggregate import AGGREGATE_FIGURES, aggregate, write_aggregates
from rins_bringup.sweep.command import add_arguments, run
from rins_bringup.sweep.execute import MAX_ATTEMPTS, execute_sweep
from rins_bringup.sweep.plan import RunSpec, SweepError, parse_seeds, plan_runs
from rins_bringup.sweep.store import read_rows
from rins_bringup.sweep.task import flatten_summary, run_task, simulate_summary

__all__ = [
    'AGGREGATE_FIGURES', 'MAX_ATTEMPTS', 'RunSpec', 'SweepError', 'add_arguments',
    'aggregate', 'execute_sweep', 'flatten_summary', 'parse_seeds', 'plan_runs', 'read_rows',
    'run', 'run_task', 'simulate_summary', 'write_aggregates',
]
