"""Batch runs: N variants of a scenario, in parallel, one row of metrics per run.

``omms batch SCENARIO --runs N --vary KEY=SPEC ... --out DIR`` (:func:`run_batch`). The
details, by concept:

:mod:`omms.batch.vary`
    The vary-spec language (``uniform(a, b)``, ``choice(...)``, ``grid(a, b, n)``, ...):
    run ``i`` has seed ``base seed + i`` and values drawn from ``(base seed, i, position
    of the KEY)``, independent of the batch's size and of the order runs finish in.
:mod:`omms.batch.run`
    The folder (``batch.lock``, ``batch.toml``, ``runs.csv``, ``summary.*``): inputs
    checked before anything is written, one batch per folder, resume, the exit status.
:mod:`omms.batch.table`
    ``runs.csv``: whole rows appended with ``fsync``, a damaged table repaired on resume.
:mod:`omms.batch.executor`
    The local process pool or Dask cluster that runs the jobs (omms.tune's too), through
    the deaths of worker processes; :mod:`omms.batch.row`, what one job runs.
:mod:`omms.batch.summary`
    ``summary.json`` and ``summary.md``.
"""
from __future__ import annotations

from ..config import ConfigError
from .executor import WORKER_DEATHS, connect, execute, to_stderr
from .row import Job, failed_row, flat_metrics, run_job, run_one
from .run import BatchStopped, check_options, check_runs, run_batch
from .table import ParsedTable, Table, base_columns, cell_value, parse_table, read_table, repair
from .vary import FIXED, RANDOM, Variant, VarySpec, expand, override, parse_specs, parse_vary

__all__ = ["VarySpec", "Variant", "RANDOM", "FIXED", "parse_vary", "parse_specs", "override",
           "expand",
           "BatchStopped", "check_options", "check_runs", "run_batch",
           "Job", "run_one", "run_job", "flat_metrics", "failed_row",
           "WORKER_DEATHS", "execute", "connect", "to_stderr",
           "ParsedTable", "Table", "base_columns", "parse_table", "cell_value", "read_table",
           "repair", "ConfigError"]
