"""The executor of ``omms batch`` and ``omms tune``: jobs run in parallel, rows as they finish.

:func:`execute` runs each job with ``fn(job) -> row`` (default
:func:`omms.batch.row.run_job`) in this process (one worker), in local worker processes
(forked where the platform forks: they start with the modules and the compiled kernels
loaded), or on a Dask cluster (:func:`connect`). A job is a record whose first fields are
``scenario``, ``run`` and ``drawn`` (:class:`omms.batch.row.Job`, or omms.tune's); an
exception in ``fn``, or a worker that dies on a job, gives a ``failed`` row for it
(:func:`omms.batch.row.failed_row`), and the others go on.

Worker processes: at most two runs per local worker are handed out at a time (one
running, one queued, so that no worker idles while the driver writes a row), so
that a worker's death (killed, out of memory, a crash in a Python law) is known
to concern the runs then in flight. They are run again, one at a time, in new
workers; a run in flight at :data:`WORKER_DEATHS` (2) deaths, the last time
alone, becomes a ``failed`` row, and the batch goes on. Each death is reported in
one line. Workers leave by themselves when the driver is killed. On Dask the
scheduler handles lost workers (its ``allowed-failures``), and a run that raises
or is lost is a ``failed`` row.
"""
from __future__ import annotations

import collections
import contextlib
import dataclasses
import functools
import multiprocessing
import operator
import os
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Callable, Iterable, Iterator

from ..config import ConfigError, install_hint, one_line
from ..model.kinds import Plant
from ..scenario import Scenario
from .row import failed_row, run_job, run_one

__all__ = ["WORKER_DEATHS", "execute", "connect", "to_stderr"]

#: Worker deaths a run may be in flight for before it is recorded as failed.
WORKER_DEATHS = 2
#: Seconds between a worker's checks that the driver still lives.
_PARENT_POLL_S = 0.5

Fn = Callable[..., dict]


def to_stderr(msg: str) -> None:
    """The default of every ``notify``: ``omms: MSG`` on stderr."""
    print(f"omms: {msg}", file=sys.stderr, flush=True)


class _Args(tuple):
    """A job given as a plain tuple ``(scenario, run id, drawn, *rest)``, the form before
    job records: run as ``fn(*job)``."""

    scenario = property(operator.itemgetter(0))
    run = property(operator.itemgetter(1))
    drawn = property(operator.itemgetter(2))


def _star(fn: Fn, job: tuple) -> dict:
    return fn(*job)


def execute(jobs: Iterable, workers: int | None = None, *, client=None,
            notify: Callable[[str], None] | None = None, fn: Fn | None = None,
            driver_fds: tuple[int, ...] = ()) -> Iterator[dict]:
    """Run ``jobs`` in parallel as ``omms batch`` does; yield their rows as they finish.

    Parameters
    ----------
    jobs : iterable of job records
        :class:`omms.batch.row.Job` (or a record with its first fields: ``scenario``,
        ``run``, ``drawn``), each run as ``fn(job)``. A plain tuple ``(scenario, run id,
        drawn, ...)`` is run as ``fn(*job)``.
    workers : int, optional
        Local worker processes (default: all cores; 1: in this process). Ignored with
        ``client``.
    client : distributed.Client, optional
        Run on this Dask cluster instead (see :func:`connect`).
    notify : callable, optional
        Called with each message (a worker process lost); by default stderr.
    fn : callable, optional
        What a worker runs, ``fn(job) -> row`` (default :func:`omms.batch.row.run_job`).
        It must be importable by the workers (a module-level function) and should not
        raise; an exception, or a worker that dies twice on a job, gives a ``failed`` row
        (``status = "failed"``, ``reason``) for that job.
    driver_fds : tuple of int
        Descriptors a local worker process closes when it starts (the folder's lock:
        it goes with the driver).
    """
    jobs = list(jobs)
    if not jobs:
        return
    if not all(hasattr(j, "run") for j in jobs):
        jobs = [_Args(j) for j in jobs]
        fn = functools.partial(_star, fn or run_one)
    fn = fn or run_job
    say = notify or to_stderr
    if client is not None:
        yield from _execute_dask(jobs, client, fn)
        return
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        for job in jobs:
            yield _attempt(fn, job)
        return
    # Even one job goes to a worker process when processes were asked for: a run that
    # kills its process (e.g. one retried after doing so) must not take the driver along.
    yield from _execute_pool(jobs, workers=min(workers, len(jobs)), say=say,
                             driver_fds=tuple(driver_fds), fn=fn)


def connect(address: str, timeout: float = 10.0):
    """Context manager: a Dask client of the scheduler at ``address`` (s of ``timeout``),
    or a ConfigError("--scheduler", ...) in one line."""
    return _connect(address, timeout)


@contextlib.contextmanager
def _connect(address: str, timeout: float):
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError("--scheduler", "needs dask.distributed: "
                          + install_hint("batch")) from None
    try:
        client = Client(address, timeout=timeout)
    except ValueError as exc:             # not an address (a missing port, no scheme...)
        raise ConfigError("--scheduler", f"{address!r} is not a scheduler address "
                          f"({one_line(exc)})") from None
    except Exception as exc:              # noqa: BLE001 -- OSError, TimeoutError...
        raise ConfigError("--scheduler", f"cannot connect to {address!r} within {timeout:g} s "
                          f"({one_line(exc)})") from None
    try:
        yield client
    finally:
        client.close()


def _failed(job, reason: str, wall: float = 0.0) -> dict:
    return failed_row(job.run, job.scenario.seed, job.drawn, reason, wall=wall)


def _attempt(fn: Fn, job) -> dict:
    """``fn(job)``, an exception turned into a ``failed`` row (in the worker)."""
    t0 = time.perf_counter()
    try:
        return fn(job)
    except Exception as exc:          # noqa: BLE001 -- the batch goes on; the row says why
        return _failed(job, one_line(exc), time.perf_counter() - t0)


def _worker_init(parent: int, driver_fds: tuple[int, ...]) -> None:
    """Worker initializer: drop the driver's files, and leave when the driver is gone.

    A forked worker holds copies of the driver's descriptors: closed here, the folder's
    lock goes with the driver (a killed driver's lock is free even while its orphaned
    workers finish a run). An orphan would wait for work forever (it holds the pool's
    pipes itself): a thread ends it once its parent has changed.
    """
    for fd in driver_fds:
        with contextlib.suppress(OSError):
            os.close(fd)

    def watch():
        while os.getppid() == parent:
            time.sleep(_PARENT_POLL_S)
        os._exit(1)
    threading.Thread(target=watch, daemon=True, name="omms-parent-watch").start()


def _warm_up(scen: Scenario) -> None:
    """Load the compiled kernels here, once, for forked workers to start with them.

    A worker's first run otherwise spends ~1 s (more on a busy machine) loading them from
    numba's cache, every worker and again in each new pool. Only where workers are forked,
    and without the plant or law that could run user code or hold a context (a
    MuJoCo twin, a Python law): a one-step run of the built-in loop.
    """
    if multiprocessing.get_start_method(allow_none=False) != "fork":
        return
    if scen.plant != Plant.ANALYTIC:
        return
    warm = dataclasses.replace(scen, controller=dataclasses.replace(scen.controller, law=""))
    with contextlib.suppress(Exception):  # a worker meets any real problem itself
        run_one(warm, -1, {}, warm.sim.dt_control)


def _death_message(lost: list, dead: list) -> str:
    """The one line that says a worker died, which runs it took, and what becomes of them."""
    ids = ", ".join(str(j.run) for j in lost)
    again = len(lost) - len(dead)
    msg = (f"a worker process died while run{'s' if len(lost) != 1 else ''} {ids}"
           f" {'were' if len(lost) != 1 else 'was'} running" if lost else
           "a worker process died between runs; starting new workers")
    if again:
        them = ("it" if len(lost) == 1 else "them" if not dead else f"{again} of them")
        msg += f"; running {them} again, one at a time"
    if dead:
        msg += (f"; run{'s' if len(dead) != 1 else ''} {', '.join(str(j.run) for j in dead)}"
                f" recorded as failed (in flight at {WORKER_DEATHS} deaths)")
    return msg


def _execute_pool(jobs: list, *, workers: int, say: Callable[[str], None],
                  driver_fds: tuple[int, ...], fn: Fn) -> Iterator[dict]:
    """:func:`execute` on local processes, through the deaths of worker processes.

    At most two jobs per worker are in the pool, so that the jobs a dead worker may have
    been running are known (a broken pool fails all it holds). Those become suspects,
    run again one at a time in a new pool: an innocent one completes, and a run that
    kills its worker again, alone, is recorded as ``failed`` (:data:`WORKER_DEATHS`).
    """
    pending = collections.deque(jobs)
    suspects: collections.deque = collections.deque()
    deaths: dict[int, int] = {}
    _warm_up(jobs[0].scenario)
    while pending or suspects:
        # The platform's start method (fork on Linux: the workers start with the modules
        # loaded, and a script calling run_batch needs no ``__main__`` guard).
        pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_init,
                                   initargs=(os.getpid(), driver_fds))
        inflight: dict = {}
        alone = False                     # a suspect is running by itself
        broken = ok = False
        try:
            while pending or suspects or inflight:
                # Two jobs a worker: one to run, one waiting in its queue, so that no worker
                # idles while the driver writes a row (a death makes both suspects).
                while not alone and (suspects and not inflight or not suspects and pending
                                     and len(inflight) < 2 * workers):
                    queue = suspects or pending
                    job = queue.popleft()
                    try:
                        inflight[pool.submit(_attempt, fn, job)] = job
                    except BrokenProcessPool:   # a worker died since the last wait
                        queue.appendleft(job)
                        broken = True
                        break
                    alone = queue is suspects
                if broken:
                    break
                finished, _ = wait(inflight, return_when=FIRST_COMPLETED)
                for fut in finished:
                    try:
                        row = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    except Exception as exc:  # noqa: BLE001 -- e.g. a result that cannot be pickled
                        row = _failed(inflight[fut], one_line(exc))
                    inflight.pop(fut)
                    alone = False
                    yield row
                if broken:
                    break
            ok = True
        finally:
            if not ok and not broken:
                # Stopped from outside (disk full, Ctrl-C): do not wait for runs in flight;
                # the pool has no public way to stop its workers.
                for p in list((getattr(pool, "_processes", None) or {}).values()):
                    with contextlib.suppress(Exception):
                        p.terminate()
            pool.shutdown(wait=True, cancel_futures=True)
        if not broken:
            continue
        # Shut down, the pool has resolved every future: those that finished before the
        # death are rows, the others were lost with it.
        for fut in list(inflight):
            if fut.cancelled() or not fut.done():
                continue
            exc = fut.exception()
            if not isinstance(exc, BrokenProcessPool):
                job = inflight.pop(fut)
                yield fut.result() if exc is None else _failed(job, one_line(exc))
        lost = sorted(inflight.values(), key=lambda j: j.run)
        dead = []
        for job in lost:
            deaths[job.run] = deaths.get(job.run, 0) + 1
            if deaths[job.run] >= WORKER_DEATHS:
                dead.append(job)
            else:
                suspects.append(job)
        say(_death_message(lost, dead))
        for job in dead:
            yield _failed(job, f"its worker process died {WORKER_DEATHS} times while it ran, "
                          "the last time alone (killed, or crashed, e.g. out of memory)")


def _execute_dask(jobs: list, client, fn: Fn) -> Iterator[dict]:
    from distributed import as_completed as dask_completed
    futures = {client.submit(_attempt, fn, job, pure=False): job for job in jobs}
    try:
        for fut in dask_completed(list(futures)):
            try:
                row = fut.result()
            except Exception as exc:  # noqa: BLE001 -- KilledWorker, a lost scheduler...
                row = _failed(futures[fut], one_line(exc))
            yield row
    finally:
        client.cancel(list(futures))
