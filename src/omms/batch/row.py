"""One run of a batch and its row: the job a worker gets, what it runs, the row it returns.

A row is a dict of the columns of ``runs.csv`` (omms.batch.table): ``run``, ``seed``, the
drawn values, ``status``, ``reason``, ``wall_time_s``, ``claims_holding`` and the metrics
(:func:`run_one`); a run that raised, or whose worker died, has a :func:`failed_row`.
"""
from __future__ import annotations

import time
from typing import NamedTuple

from ..model.kinds import RunStatus
from ..scenario import Scenario

__all__ = ["Job", "run_one", "run_job", "flat_metrics", "failed_row"]


class Job(NamedTuple):
    """One run for the executor (omms.batch.executor.execute): the scenario (pickled to a
    worker), its run id, the values drawn for it, and the simulated time (s; None: the
    scenario's). Other jobs (omms.tune's) have these first three fields too."""

    scenario: Scenario
    run: int
    drawn: dict
    duration: float | None = None


def flat_metrics(m: dict) -> dict:
    """:func:`omms.analysis.metrics` as columns: ``NAME_STAT`` for a metric's statistics."""
    out = {}
    for name, val in m.items():
        if isinstance(val, dict):
            for stat, x in val.items():
                out[f"{name}_{stat}"] = x
        else:
            out[name] = val
    return out


def run_one(scen: Scenario, run_id: int, drawn: dict, duration: float | None = None) -> dict:
    """Simulate one run (the Scenario travels to a worker pickled) -> its table row."""
    from ..analysis import claims, columns, count_claims, metrics
    from ..sim.simulation import simulate
    t0 = time.perf_counter()
    res = simulate(scen, duration=duration)
    row = {"run": run_id, "seed": scen.seed, **drawn, "status": res.status, "reason": "",
           "wall_time_s": time.perf_counter() - t0, "claims_holding": 0}
    cols = columns(res)      # read the columns once for both
    row.update(flat_metrics(metrics(cols)))
    row["claims_holding"] = count_claims(claims(cols)).held
    return row


def run_job(job: Job) -> dict:
    """:func:`run_one` of a :class:`Job` (the executor's default work)."""
    return run_one(job.scenario, job.run, job.drawn, job.duration)


def failed_row(run_id: int, seed: int, drawn: dict, reason: str, *, wall: float = 0.0) -> dict:
    """The row of a run that did not complete: ``status`` ``failed`` and why (one line)."""
    return {"run": run_id, "seed": seed, **drawn, "status": RunStatus.FAILED.value,
            "reason": reason, "wall_time_s": wall}
