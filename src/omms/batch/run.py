"""``omms batch``: N variants of a scenario into a folder, resumable, one writer at a time.

Before anything is written, every run is built and checked as ``omms run`` checks
a run (values, and the duration against the control period and
:data:`omms.sim.simulation.MAX_STEPS`); a bad one refuses the whole batch
(:class:`~omms.config.ConfigError`, naming the run).

Output
======
``DIR/batch.lock``
    Held (``fcntl.flock``, exclusive; omms.io.atomic.lock) for the batch's whole life:
    one writer per folder. A second batch into the same folder is refused (ConfigError
    naming the holder's pid; ``omms batch`` exits 2). The file stays; it is free as soon
    as no batch runs (the kernel releases the lock of a killed process).
``DIR/batch.toml``
    The batch (resolved scenario, runs, vary specs, duration), written
    atomically once the inputs are checked and the lock is held; a folder whose
    ``batch.toml`` differs (other than in ``runs``) is refused.
``DIR/runs.csv``
    One row per run as it finishes (omms.batch.table: its columns, and why a kill leaves
    whole rows). ``status`` is the simulation's (``completed``, or why the run stopped
    early, e.g. ``stopped at t = ...``; ``reason`` empty), or ``failed``: the run raised
    (``reason``: the exception on one line, e.g. ``controller.law: Law.step raised ...``)
    or its worker process died twice while running it (omms.batch.executor).
``DIR/summary.json``, ``DIR/summary.md``
    Written atomically at the end of a batch that has all its rows written (also after
    failed runs): runs per status, each metric's median, p10/p90 and worst over the
    completed runs, the distribution of ``claims_holding``, and a note when all
    completed runs gave the same metrics (omms.batch.summary). If they cannot be
    written the batch stops (:class:`BatchStopped`, exit 1); a rerun writes them.

Resume: rerunning the same batch into the same DIR (``runs`` may grow) skips the
runs that have a row (and says how many) and runs the others; ``failed`` rows are
tried again. A damaged table is repaired first (omms.batch.table.repair).

Exit status of ``omms batch``
    0: every run has a row and none failed (runs that stopped early count as done);
    1: some runs failed (rerun to try them again), or the batch stopped because
    ``runs.csv`` could not be written -- a full disk (``ENOSPC``, ``EDQUOT``, or
    ``EFBIG`` from a file size limit) or another ``OSError``
    (:class:`BatchStopped`, one line naming the file, the error and the runs
    kept; the rows written stay and the table can be resumed);
    2: bad input (one line, ``omms: error: FIELD: reason``, before anything is
    written), a folder held by another batch, or holding a different batch.
"""
from __future__ import annotations

import contextlib
import errno
import math
import os
import tomllib
from typing import Callable, Iterable

import tomli_w

from ..config import ConfigError, one_line
from ..io.atomic import Busy, lock, write_atomic
from ..scenario import Scenario, dumps
from .executor import connect, execute, to_stderr
from .row import Job
from .table import Table, base_columns, read_table, repair
from .vary import Variant, expand, parse_specs

__all__ = ["BatchStopped", "check_options", "check_runs", "run_batch"]

_DISK_FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


class BatchStopped(RuntimeError):
    """The batch could not go on (the table cannot be written); the rows done are kept."""


def check_options(n_runs: int, workers: int | None = None, duration: float | None = None,
                  connect_timeout: float | None = None) -> None:
    """Refuse bad batch options (ConfigError): runs, workers, duration (s), timeout (s)."""
    if n_runs < 1:
        raise ConfigError("--runs", f"must be >= 1 (got {n_runs})")
    if workers is not None and workers < 1:
        raise ConfigError("--workers", f"must be >= 1 (got {workers})")
    if duration is not None and not (math.isfinite(duration) and duration >= 0):
        raise ConfigError("--duration", "must be a finite time >= 0 s (0 or omitted: the "
                          f"path's full time), got {duration:g}")
    if connect_timeout is not None and not (math.isfinite(connect_timeout)
                                            and connect_timeout > 0):
        raise ConfigError("--connect-timeout", f"must be a finite number of seconds > 0 "
                          f"(got {connect_timeout:g})")


def check_runs(runs: Iterable[Variant], duration: float | None = None) -> None:
    """Refuse the batch if one of its runs would be refused by ``omms run`` (ConfigError).

    The check of :func:`omms.sim.simulation.run_steps` (the duration, s, against the control
    period and the longest run), on each run with its own ``dt_control``.
    """
    from ..sim.simulation import run_steps
    for i, scen, drawn in runs:
        try:
            run_steps(scen, duration)
        except ConfigError as exc:
            which = ", ".join(f"{k} = {v!r}" for k, v in drawn.items())
            raise ConfigError(exc.path, f"{exc.reason} (run {i}{': ' + which if which else ''})"
                              ) from None


def _hold_folder(stack: contextlib.ExitStack, out_dir: str) -> int:
    """Hold ``out_dir/batch.lock`` (omms.io.atomic.lock) for the stack's life, or refuse
    (ConfigError): one batch per folder. Returns the lock's descriptor."""
    try:
        os.makedirs(out_dir, exist_ok=True)
        return stack.enter_context(lock(os.path.join(out_dir, "batch.lock"), wait=False))
    except Busy as exc:
        raise ConfigError(out_dir, f"another batch (pid {exc.holder or '?'}) is writing into "
                          "this folder; wait for it to end or use another --out") from None
    except OSError as exc:
        raise ConfigError(out_dir, f"cannot be the batch's folder ({exc.strerror})") from None


def _record(base: Scenario, n_runs: int, vary: list, duration: float | None) -> dict:
    """What ``batch.toml`` holds."""
    rec = {"runs": n_runs, "vary": [str(v) for v in vary],
           "scenario": tomllib.loads(dumps(base))}
    if duration is not None:
        rec["duration"] = duration
    return rec


def _check_record(out_dir: str, record: dict) -> None:
    """Refuse a folder whose ``batch.toml`` is another batch's (or cannot be read)."""
    rec_path = os.path.join(out_dir, "batch.toml")
    if not os.path.exists(rec_path):
        return
    try:
        with open(rec_path, "rb") as fh:
            old = tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(rec_path, f"cannot be read ({one_line(exc)}); it records "
                          "the batch in this folder: use another --out") from None
    if {k: v for k, v in old.items() if k != "runs"} != \
            {k: v for k, v in record.items() if k != "runs"}:
        raise ConfigError(out_dir, "holds a different batch (batch.toml differs); "
                          "use another --out")


def run_batch(base: Scenario, n_runs: int, out_dir: str, vary: Iterable[str] = (), *,
              workers: int | None = None, scheduler: str | None = None,
              duration: float | None = None,
              progress: Callable[[int, int], None] | None = None,
              connect_timeout: float = 10.0,
              notify: Callable[[str], None] | None = None) -> list[dict]:
    """Run the batch into ``out_dir`` and return all its rows, sorted by run id.

    Parameters
    ----------
    base : Scenario
        The scenario every run starts from.
    n_runs : int
        Number of runs.
    vary : iterable of str
        ``KEY=SPEC`` items (omms.batch.vary).
    workers : int, optional
        Local worker processes (default: all cores); 1 runs in this process.
    scheduler : str, optional
        Address of a running Dask distributed scheduler; the runs go there instead.
    duration : float, optional
        Simulated time per run, s (default, or 0: the scenario's).
    progress : callable, optional
        Called as ``progress(done, total)`` after each run.
    connect_timeout : float
        How long to try to reach ``scheduler``, s.
    notify : callable, optional
        Called with each message (the start, runs skipped, rows dropped, workers lost);
        by default they go to stderr.

    Raises
    ------
    ConfigError
        Bad inputs, before anything is written (module docstring); another batch holds
        the folder; the folder holds a different batch.
    BatchStopped
        The table could not be written (e.g. a full disk); the rows written are kept.
    """
    say = notify or to_stderr
    vary = list(vary)
    check_options(n_runs, workers, duration, connect_timeout)
    duration = duration or None           # 0 is the scenario's own duration, as omitted
    runs = expand(base, n_runs, vary)          # every variant built and validated
    check_runs(runs, duration)
    vary_cols = [s.column for s in parse_specs(vary)]
    base_cols = base_columns(vary_cols)
    record = _record(base, n_runs, vary, duration)
    rec_path = os.path.join(out_dir, "batch.toml")
    table_path = os.path.join(out_dir, "runs.csv")
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(connect(scheduler, connect_timeout)) if scheduler else None
        lock_fd = _hold_folder(stack, out_dir)
        _check_record(out_dir, record)
        n_local = workers or os.cpu_count() or 1
        where = (f"Dask scheduler {scheduler}" if scheduler else "in this process"
                 if n_local == 1 else f"{min(n_local, n_runs)} local processes")
        say(f"batch of {n_runs} runs of '{base.name}' -> {out_dir} ({where})")
        try:
            header, done = repair(table_path, base_cols, say)
            write_atomic(rec_path, tomli_w.dumps(record).encode())
            table = Table(table_path, header, base_cols)
        except OSError as exc:
            raise BatchStopped(f"{out_dir}: cannot write ({exc.strerror}); the rows written "
                               "are kept, rerun the same command when it can be written") from None
        stack.callback(table.close)
        done_ids = {int(r[0]) for r in done}
        todo = [v for v in runs if v.run not in done_ids]
        count = n_runs - len(todo)
        if count:
            say(f"resuming: {count} of {n_runs} runs already in {table_path}, skipped")
        if progress is not None:
            progress(count, n_runs)
        jobs = [Job(v.scenario, v.run, v.drawn, duration) for v in todo]
        for row in execute(jobs, workers, client=client, notify=say, driver_fds=(lock_fd,)):
            try:
                table.append(row)
            except OSError as exc:
                what = ("the disk is full" if exc.errno in _DISK_FULL else "cannot write")
                raise BatchStopped(
                    f"{table_path}: {what} ({exc.strerror}); {count} of {n_runs} runs kept, "
                    "rerun the same command to resume") from None
            count += 1
            if progress is not None:
                progress(count, n_runs)
        rows = sorted(read_table(table_path), key=lambda r: r["run"])
        # The batch's summary (omms.batch.summary), written while the lock is still held.
        from .summary import write_summary
        try:
            write_summary(out_dir, rows, base_columns=base_cols, scenario=base.name,
                          n_runs=n_runs, vary_columns=vary_cols)
        except OSError as exc:
            raise BatchStopped(
                f"{out_dir}: cannot write summary.json/summary.md ({exc.strerror}); runs.csv "
                f"has its {count} rows, rerun the same command to write them") from None
    return rows
