"""One run of a trial (in a worker): what the objective needs of it, and where runs go.

:func:`run_metrics` simulates one run and returns its row (the errors' maxima and ratios
to their bounds, saturation, chattering); :class:`TrialRun` is the job the executor of
``omms batch`` (:func:`omms.batch.execute`) hands a worker, run by :func:`measure`;
:class:`StopAbove` is the stop rule of pruning; :class:`Runner` runs a list of jobs on the
study's workers (local processes or a Dask cluster).
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Callable, Iterable, Iterator, NamedTuple

import numpy as np

from .. import batch
from ..analysis import TRANSIENT
from ..model.kinds import Plant
from ..scenario import Scenario
from .objective import BOUNDS, JOINT_BOUNDS

__all__ = ["StopAbove", "TrialRun", "run_metrics", "measure", "Runner"]


class StopAbove:
    """A run's stop rule for pruning: the first row from ``transient`` s on at which a
    bound's ratio ``|e_i| / X_i`` exceeds ``threshold`` (omms.sim.simulation.simulate's
    ``stop``). J_run is at least the largest such ratio (the penalties are >= 0) and a
    trial's worst_ratio at least its runs' J_run, so past that row the trial cannot beat
    a best trial of objective ``threshold``."""

    def __init__(self, threshold: float, names: Iterable[str], transient: float):
        from ..kernels.records import COLUMNS
        col = {c: i for i, c in enumerate(COLUMNS)}
        scale = {b[0]: b[1] / b[2] for b in BOUNDS}
        self.threshold = float(threshold)
        self.rows = [col[n] for n in names if n in scale]
        self.scale = np.array([[scale[n]] for n in names if n in scale])
        self.t = col["t"]
        self.transient = transient
        self.ratio = float("nan")             # the ratio at the stop

    def __call__(self, out: np.ndarray, k0: int, k1: int) -> tuple[int, str]:
        if k1 <= k0 or not self.rows:
            return -1, ""
        late = np.flatnonzero(out[self.t, k0:k1] >= self.transient)
        if not late.size:
            return -1, ""
        a = k0 + int(late[0])
        r = np.max(np.abs(out[self.rows, a:k1]) / self.scale, axis=0)
        over = np.flatnonzero(r > self.threshold)
        if not over.size:
            return -1, ""
        self.ratio = float(r[over[0]])
        return a + int(over[0]), (f"pruned: a bound's ratio reached {self.ratio:.4g}, above "
                                  f"the best trial's {self.threshold:.4g}")


class TrialRun(NamedTuple):
    """One run of a trial (or of the validation) for the executor: the scenario with its
    seed, a run id, the values drawn (none: a trial's values are in its scenario), the
    simulated time (s; None: the scenario's), the objective's ``transient`` (s), and, for
    pruning, the threshold a run stops above and the bounds it watches."""

    scenario: Scenario
    run: int
    drawn: dict
    duration: float | None
    transient: float = TRANSIENT
    stop_above: float | None = None
    bounds: tuple = ()


def run_metrics(scen: Scenario, run_id: int, drawn: dict, duration: float | None = None, *,
                transient: float = TRANSIENT, stop_above: float | None = None,
                bounds: tuple = ()) -> dict:
    """Simulate one run -> what the objective needs (SI units; omms.tune.objective).

    Keys: ``run``, ``seed``, ``status``, ``reason``, ``wall_time_s``, ``{e}_max`` (max
    |e_i| from ``transient`` s on, m or rad), ``{e}_ratio`` (that over its bound),
    ``saturation`` (fraction of control steps with an actuator clipped) and
    ``chattering`` (1/s). On the MuJoCo twin also ``theta{i}_max`` and ``theta{i}_ratio``:
    max |theta_i - theta_i,sim| (rad) from ``transient`` s on, ``theta_i,sim`` the joint
    angle of the same scenario and seed on the analytic plant (Section 5.2's joint-angle
    bounds, as omms.sim.experiment.experiment_table judges them over a whole run).

    With ``stop_above`` (pruning) the run stops at the first row from ``transient`` on
    where the ratio of one of ``bounds`` (their tracking errors) exceeds it; the row then
    has ``pruned`` True and ``lower_bound``, that ratio: at most what J_run would have
    been, and above ``stop_above``.
    """
    from ..sim.simulation import simulate
    t0 = time.perf_counter()
    rule = None if stop_above is None else StopAbove(stop_above, bounds, transient)
    res = simulate(scen, duration=duration, stop=rule)
    t = np.asarray(res.t)
    late = t >= transient
    row = {"run": run_id, "seed": scen.seed, **drawn, "status": res.status, "reason": ""}
    if rule is not None and math.isfinite(rule.ratio):
        row["pruned"] = True
        row["lower_bound"] = rule.ratio
    for name, bound, scale, _unit in BOUNDS:
        x = np.asarray(res[name])[late]
        m = float(np.max(np.abs(x))) if x.size else float("nan")
        row[f"{name}_max"] = m
        row[f"{name}_ratio"] = m / (bound / scale)
    if scen.plant != Plant.ANALYTIC and t.size and not row.get("pruned"):
        # The simulation the experiment is held against: the analytic plant, same
        # scenario and seed, over the same time (about 1 % of a twin run's cost).
        sim = simulate(dataclasses.replace(scen, plant=Plant.ANALYTIC.value),
                       duration=float(t[-1]))
        n = min(t.size, sim.t.size)
        late_n = late[:n]
        for name, bound, scale, _unit in JOINT_BOUNDS:
            d = (np.asarray(res[name])[:n] - np.asarray(sim[name])[:n])[late_n]
            m = float(np.max(np.abs(d))) if d.size else float("nan")
            row[f"{name}_max"] = m
            row[f"{name}_ratio"] = m / (bound / scale)
    row["saturation"] = float(np.count_nonzero(np.asarray(res["nsat"]) > 0) / max(t.size, 1))
    span = float(t[late][-1] - t[late][0]) if late.sum() > 1 else 0.0
    limits = ([scen.actuators.wheel_voltage_limit] * 3
              + list(scen.actuators.joint_torque_limit))
    chat = []
    for name, lim in zip(("u1", "u2", "u3", "tau1", "tau2", "tau3"), limits):
        if not lim > 0:
            continue                 # no limit (0): nothing to count full swings against
        x = np.asarray(res[name])[late]
        tv = float(np.abs(np.diff(x)).sum()) if x.size > 1 else 0.0
        chat.append(tv / span / lim if span > 0 and lim > 0 else float("nan"))
    row["chattering"] = float(np.mean(chat)) if chat else float("nan")
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def measure(job: TrialRun) -> dict:
    """:func:`run_metrics` of a :class:`TrialRun` (what a worker runs)."""
    return run_metrics(job.scenario, job.run, job.drawn, job.duration, transient=job.transient,
                       stop_above=job.stop_above, bounds=job.bounds)


@dataclass(frozen=True)
class Runner:
    """Where a study's runs go: ``workers`` local processes (1: this process), or the Dask
    ``client``'s cluster (``workers``: its threads); ``say`` takes the executor's messages
    (a worker lost); ``where`` says it in words."""

    workers: int
    client: object | None
    say: Callable[[str], None]
    where: str

    def run(self, jobs: Iterable[TrialRun]) -> Iterator[dict]:
        """The rows of ``jobs`` as they finish (omms.batch.execute, :func:`measure`)."""
        return batch.execute(jobs, self.workers, client=self.client, notify=self.say,
                             fn=measure)
