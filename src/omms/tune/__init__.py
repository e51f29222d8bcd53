"""Gain tuning: an optuna study over scenario keys, each trial a few seeds of the closed loop.

``omms tune SCENARIO --trials N [--seeds K] --vary KEY=SPEC ...`` searches the keys
given with ``--vary`` (``uniform(a, b)``, ``loguniform(a, b)``, ``choice(...)``; ``KEY[i]``
for one component of a vector) for the smallest objective, each trial running the
scenario on the K tuning seeds ``seed + 0 .. seed + K-1`` in parallel through
``omms batch``'s executor (:func:`omms.batch.execute`: forked local processes, or a
Dask cluster with ``--scheduler``). The best gains are then rerun on ``H`` held-out seeds
``seed + K .. seed + K+H-1`` that the study never saw.

Objective (minimised; docs/tuning.md)
=====================================
Per run, with the true tracking errors e1..e6 after ``transient`` (10 s, as Section
5.2 judges them) and the bounds X_i of :data:`omms.sim.experiment.PAPER_BOUNDS`::

    J_run = max_i max_{t >= transient} |e_i(t)| / X_i      (i over --bounds, default all)
            + saturation_weight * (fraction of control steps with an actuator clipped)
            + chattering_weight * (chattering index, 1/s)

The chattering index is the total variation per second, after the transient, of each
actuator command (u1..u3 in V, tau1..tau3 in N m) divided by its limit
(``actuators.wheel_voltage_limit``, ``actuators.joint_torque_limit``), averaged over the
six: how many full-range swings per second an actuator makes. Over the K seeds:

``worst_ratio`` (default)
    the largest J_run;
``quantile_ratio``
    the 80 % quantile of J_run (numpy's linear interpolation).

A trial with a run that stops early (lost tracking, a limit), fails (raises, its
worker dies) or gives a non-finite error has the objective :data:`FAILURE` (1e3);
J above it is clipped to it. A J below 1 (with zero weights) means every bound held
on every seed.

Pruning (``--prune``, worst_ratio only)
=======================================
J_run is at least the largest ratio a run has reached so far (the penalties are >= 0),
and worst_ratio is the largest J_run, so a trial one of whose runs passes the best
trial's objective can no longer be the best. With ``--prune`` one seed of a trial runs
first (the one the best trial did worst on) and the others only if the trial can still
beat the best; every run stops at the row where a ratio (of ``--bounds``' tracking errors,
from the transient on) passes the best objective (omms.sim.simulation.simulate's ``stop``,
checked every 1/24 of the run). Such a
trial ends PRUNED, its ``lower_bound`` (the largest of its finished runs' J_run and its
stopped runs' ratios, above the best's) reported to optuna as its intermediate value.
The best trial is the one the same trials would give without pruning; the sampler's
path is not (TPE ranks pruned trials below the complete ones, by that value).

Study and folder
================
``DIR/study.db`` is optuna's RDB storage (SQLite); the study is named after the
scenario. ``--trials N`` is the study's total: COMPLETE and FAIL trials count, so a
rerun of a finished study runs none, of a killed one the rest. A trial is owned by the
process that asked for it (user attribute ``owner``, ``host:pid``); a RUNNING trial
whose owner on this host is gone (killed) is marked FAIL when a study resumes, and
others' RUNNING trials are left to them (two processes can work on one study).
``DIR/tune.toml`` records the study (scenario, search space, seeds, objective,
duration, sampler); a folder whose record differs is refused.
Trials are asked a few at a time (enough for their runs to keep the workers busy)
and told when all their seeds have run.

Outputs: ``best.toml`` (the scenario with the best parameters, for ``omms run``),
``trials.csv``, ``validation.json``/``.md``, ``figures/history.png``,
``figures/importance.png`` (fANOVA with scikit-learn, else optuna's PED-ANOVA; skipped
below :data:`MIN_IMPORTANCE_TRIALS` complete trials), ``summary.json``.
"""
from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import math
import os
import socket
import time
from dataclasses import dataclass
from typing import Callable, Iterable

import numpy as np
import tomli_w
import tomllib

from ..io.atomic import lock, write_atomic
from ..model.kinds import Plant
from .. import batch
from ..analysis import TRANSIENT
from ..config import ConfigError
from ..sim.experiment import PAPER_BOUNDS
from ..scenario import Scenario, apply_overrides, dumps

__all__ = ["FAILURE", "OBJECTIVES", "BOUNDS", "JOINT_BOUNDS", "Objective", "Param",
           "TuneResult", "parse_space", "run_metrics", "run_value", "lower_bound", "aggregate",
           "tune"]

#: Objective of a trial with a failed or early-stopped run (and the most any trial gets).
FAILURE = 1e3
#: The objectives, by name.
OBJECTIVES = ("worst_ratio", "quantile_ratio")
#: Quantile of ``quantile_ratio``.
QUANTILE = 0.8
#: Section 5.2's bounds on the tracking errors (name, bound, display scale, unit).
BOUNDS = tuple(b for b in PAPER_BOUNDS if b[0].startswith("e"))
#: Section 5.2's bounds on the joint angles, against the analytic simulation of the same
#: scenario: judged on the MuJoCo twin only (on the analytic plant the run is the simulation).
JOINT_BOUNDS = tuple(b for b in PAPER_BOUNDS if b[0].startswith("theta"))
#: The tracking errors' names (always in a trial's ratios; the joint angles only on the twin).
BOUNDS_OF_E = tuple(b[0] for b in BOUNDS)
#: Fewest complete trials for an importance plot.
MIN_IMPORTANCE_TRIALS = 5
#: Most trials in flight at once (their runs share the workers).
MAX_IN_FLIGHT = 4
#: How long (s) a process waits for the study's SQLite file when another one writes it.
SQLITE_TIMEOUT = 120.0
SEARCHABLE = ("uniform", "loguniform", "choice")


@dataclass(frozen=True)
class Objective:
    """What a trial minimises (module docstring).

    Attributes
    ----------
    name : str
        ``worst_ratio`` or ``quantile_ratio``.
    saturation_weight : float
        Weight of the fraction of control steps with an actuator clipped (dimensionless).
    chattering_weight : float
        Weight of the chattering index, s (the index is in 1/s).
    transient : float
        Errors are judged from this time on, s.
    bounds : tuple of str
        The errors whose ratios J_run takes the largest of (default all six, e1..e6): a
        bound that no gain can move (a start placement that odometry cannot see) would
        otherwise hide the rest (docs/tuning.md). The validation still reports all six.
        ``theta1..3`` (the joint angles against the analytic simulation, Section 5.2's
        other three bounds) can be added for a scenario on the MuJoCo twin.
    """

    name: str = "worst_ratio"
    saturation_weight: float = 0.5
    chattering_weight: float = 0.05
    transient: float = TRANSIENT
    bounds: tuple = tuple(b[0] for b in BOUNDS)

    def __post_init__(self):
        if self.name not in OBJECTIVES:
            raise ConfigError("--objective", f"must be one of {', '.join(OBJECTIVES)} "
                              f"(got {self.name!r})")
        for field, v in (("--saturation-weight", self.saturation_weight),
                         ("--chattering-weight", self.chattering_weight)):
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(field, f"must be a finite number >= 0 (got {v:g})")
        if not (math.isfinite(self.transient) and self.transient >= 0):
            raise ConfigError("--transient", f"must be a finite time >= 0 s "
                              f"(got {self.transient:g})")
        names = [b[0] for b in BOUNDS + JOINT_BOUNDS]
        bad = [b for b in self.bounds if b not in names]
        if bad or not self.bounds or len(set(self.bounds)) != len(self.bounds):
            raise ConfigError("--bounds", f"must name some of {', '.join(names)}, each once "
                              f"(got {','.join(self.bounds) or 'none'})")
        object.__setattr__(self, "bounds", tuple(sorted(self.bounds, key=names.index)))


@dataclass(frozen=True)
class Param:
    """One searched key: the ``--vary`` spec (``uniform``, ``loguniform`` or ``choice``)."""

    spec: batch.VarySpec

    @property
    def name(self) -> str:
        return self.spec.column

    def distribution(self):
        from optuna.distributions import CategoricalDistribution, FloatDistribution
        if self.spec.kind == "choice":
            return CategoricalDistribution(self.spec.args)
        a, b = (float(x) for x in self.spec.args)
        return FloatDistribution(a, b, log=self.spec.kind == "loguniform")

    def override(self, base: Scenario, value) -> str:
        return batch._override(base, self.spec, value)


def parse_space(items: Iterable[str]) -> tuple[Param, ...]:
    """The search space of ``--vary`` items; ConfigError for anything that is not a range.

    ``uniform(a, b)`` and ``loguniform(a, b)`` need a < b (and a > 0 for ``loguniform``);
    ``choice(...)`` at least two values. A fixed value, ``grid``/``values``, a drawn
    ``normal``/``lognormal`` and ``seed`` are refused: there is nothing to search.
    """
    params = []
    for item in items:
        key, sep, spec = item.partition("=")
        if key.strip() == "seed":
            raise ConfigError("--vary seed", "is not searched: the tuning seeds are seed + 0 .. "
                              "seed + K-1 (--seeds K), the held-out ones follow (--holdout H)")
        s = spec.strip()
        if sep and s and "(" not in s:
            raise ConfigError(f"--vary {key.strip()}", f"{s!r} is a fixed value: nothing to "
                              "search (give uniform(a,b), loguniform(a,b) or choice(...); "
                              "set fixed values in the scenario)")
        try:
            p = batch.parse_vary(item)
        except ConfigError as exc:     # batch allows a == b (a constant); a search does not
            raise ConfigError(exc.path, exc.reason.replace("needs a <= b", "needs a < b")
                              ) from None
        where = f"--vary {p.column}"
        if p.kind not in SEARCHABLE:
            what = ("a list of fixed values" if p.kind in ("grid", "values")
                    else "a distribution to draw from, not a range")
            raise ConfigError(where, f"{p.kind}(...) is {what}: nothing to search (give "
                              "uniform(a,b), loguniform(a,b) or choice(...))")
        if p.kind != "choice":
            a, b = p.args
            if not a < b:
                raise ConfigError(where, f"{p.kind}(a, b) needs a < b (got {a:g}, {b:g})")
            if p.kind == "loguniform" and not a > 0:
                raise ConfigError(where, f"loguniform(a, b) needs a > 0 (got {a:g})")
        elif len(set(p.args)) < 2:
            raise ConfigError(where, "choice(...) needs two different values or more")
        params.append(Param(p))
    if not params:
        raise ConfigError("--vary", "give at least one KEY=SPEC to search, e.g. "
                          "--vary 'controller.gains.Q=loguniform(10,100)'")
    names = [p.name for p in params]
    for n in names:
        if names.count(n) > 1:
            raise ConfigError(f"--vary {n}", "given twice")
    return tuple(params)


# --- one run (in a worker) -----------------------------------------------------------------

class _Above:
    """A run's stop rule for pruning: the first row from ``transient`` s on at which a
    bound's ratio ``|e_i| / X_i`` exceeds ``threshold`` (omms.sim.simulation.simulate's
    ``stop``). J_run is at least the largest such ratio (the penalties are >= 0) and a
    trial's worst_ratio at least its runs' J_run, so past that row the trial cannot beat
    a best trial of objective ``threshold``."""

    def __init__(self, threshold: float, names, transient: float):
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


def run_metrics(scen: Scenario, run_id: int, drawn: dict, duration: float | None,
                transient: float, stop_above: float | None = None,
                bounds: tuple = ()) -> dict:
    """Simulate one run -> what the objective needs (SI units; module docstring).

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
    rule = None if stop_above is None else _Above(stop_above, bounds, transient)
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
        sim = simulate(dataclasses.replace(scen, plant=Plant.ANALYTIC.value), duration=float(t[-1]))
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


def run_value(row: dict, objective: Objective) -> float:
    """J_run of one run's row (:data:`FAILURE` for a failed or early-stopped run)."""
    if row.get("status") != "completed":
        return FAILURE
    ratios = [row.get(f"{b[0]}_ratio", float("nan")) for b in BOUNDS]
    if not all(math.isfinite(r) for r in ratios):   # max() would pass over a NaN
        return FAILURE
    ratios = [row.get(f"{b}_ratio", float("nan")) for b in objective.bounds]
    if not all(math.isfinite(r) for r in ratios):   # a joint bound the run did not judge
        return FAILURE
    j = max(ratios)
    # A penalty of weight 0 is left out, not multiplied: its index may be undefined (the
    # chattering index of a scenario whose actuators have no limits is NaN).
    for w, key in ((objective.saturation_weight, "saturation"),
                   (objective.chattering_weight, "chattering")):
        if w:
            j += w * row.get(key, float("nan"))
    return float(min(j, FAILURE)) if math.isfinite(j) else FAILURE


def aggregate(values: list[float], objective: Objective) -> float:
    """The objective over the seeds' J_run: the worst, or the 80 % quantile; a failure
    among them makes it :data:`FAILURE`."""
    if not values or any(v >= FAILURE for v in values):
        return FAILURE
    if objective.name == "worst_ratio":
        return float(max(values))
    return float(np.quantile(values, QUANTILE))


def lower_bound(rows: list[dict], objective: Objective) -> float:
    """What a trial's worst_ratio is at least, from the runs it has so far: the largest
    J_run of its finished runs and ``lower_bound`` of its pruned ones (-inf for none)."""
    return max((r["lower_bound"] if r.get("pruned") else run_value(r, objective)
                for r in rows), default=-math.inf)


def _failures(rows: list[dict]) -> list[str]:
    """Up to three distinct ``seed N: why`` of the runs in ``rows``."""
    return sorted({f"seed {r['seed']}: {r.get('reason') or r.get('status')}"
                   for r in rows})[:3]


def _evaluation(rows: list[dict], objective: Objective) -> dict:
    """The objective of a set of runs and what it is made of (worst over the runs)."""
    rows = sorted(rows, key=lambda r: r["seed"])
    values = [run_value(r, objective) for r in rows]
    ok = [r for r in rows if r.get("status") == "completed"]

    def worst(key):
        xs = [r[key] for r in ok if isinstance(r.get(key), (int, float))]
        return float(max(xs)) if xs else None
    return {"objective": aggregate(values, objective),
            "seeds": [int(r["seed"]) for r in rows], "values": values,
            "ratios": {b[0]: worst(f"{b[0]}_ratio") for b in BOUNDS + JOINT_BOUNDS
                       if b[0] in BOUNDS_OF_E or any(f"{b[0]}_ratio" in r for r in ok)},
            "saturation": worst("saturation"), "chattering": worst("chattering"),
            "failed_runs": len(rows) - len(ok),
            "failures": _failures([r for r in rows if r.get("status") != "completed"])}


# --- the study -----------------------------------------------------------------------------

@dataclass(frozen=True)
class TuneResult:
    """What :func:`tune` did: the folder, trials run now and in all, the best and validation."""

    out_dir: str
    trials_run: int
    trials_total: int
    best_trial: int
    best_value: float
    best_params: dict
    validation: dict | None
    summary: dict


def _require_optuna(sampler: str):
    try:
        import optuna
    except ImportError:
        raise ConfigError("tune", "needs optuna: pip install 'omms[tune]'") from None
    if sampler not in ("tpe", "cmaes"):
        raise ConfigError("--sampler", f"must be tpe or cmaes (got {sampler!r})")
    if sampler == "cmaes":
        try:
            import cmaes  # noqa: F401
        except ImportError:
            raise ConfigError("--sampler", "cmaes needs the cmaes package: pip install "
                              "'omms[tune]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def _record(base: Scenario, params, seeds: int, objective: Objective, duration, sampler) -> dict:
    rec = {"scenario": tomllib.loads(dumps(base)), "vary": [str(p.spec) for p in params],
           "seeds": seeds, "objective": dataclasses.asdict(objective), "sampler": sampler}
    # All six bounds is the default, recorded as before the option (older studies resume).
    if objective.bounds == Objective().bounds:
        del rec["objective"]["bounds"]
    else:
        rec["objective"]["bounds"] = list(objective.bounds)
    if duration is not None:
        rec["duration"] = duration
    return rec


def _owner() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _stale(owner: str | None) -> bool:
    """Whether a RUNNING trial's owner is gone: no owner (killed between ask and mark) or
    a process of this host that no longer exists. Another host's: not known, kept."""
    if not owner:
        return True
    host, _, pid = owner.rpartition(":")
    if host != socket.gethostname() or not pid.isdigit():
        return False
    if int(pid) == os.getpid():
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def _scenario_of(base: Scenario, params, values: dict) -> Scenario:
    overrides = [p.override(base, values[p.name]) for p in params]
    return apply_overrides(base, overrides)


def _check_space(base: Scenario, params, duration) -> None:
    """Every key exists and both ends of each range give a valid scenario (ConfigError)."""
    from ..sim.simulation import run_steps
    for p in params:
        for v in p.spec.args:            # a range's ends, or every choice
            item = p.override(base, v)    # an unknown key or index: batch's own error
            try:
                apply_overrides(base, [item])
            except ConfigError as exc:
                raise ConfigError(f"--vary {p.name}", f"{v!r} is refused: {exc}") from None
    run_steps(base, duration)


def _check_objective(base: Scenario, objective: Objective) -> None:
    """A chattering penalty needs an actuator limit to count full swings against; a
    joint-angle bound, a plant other than the analytic one to judge against it."""
    joints = [b for b in objective.bounds if b.startswith("theta")]
    if joints and base.plant == Plant.ANALYTIC:
        raise ConfigError("--bounds", f"{','.join(joints)}: Section 5.2 judges the joint "
                          "angles against the analytic simulation, and on "
                          f"plant = 'analytic' '{base.name}' is that simulation; they are "
                          "for a scenario on the MuJoCo twin")
    a = base.actuators
    if objective.chattering_weight and not (a.wheel_voltage_limit > 0
                                            or any(v > 0 for v in a.joint_torque_limit)):
        raise ConfigError("--chattering-weight", f"{objective.chattering_weight:g} s, but "
                          f"'{base.name}' has no actuator limits (actuators."
                          "wheel_voltage_limit and joint_torque_limit are 0): the chattering "
                          "index counts full-range swings; give --chattering-weight 0")


def _check_out(out_dir: str) -> None:
    """A study's folder: new, empty, or one with ``tune.toml``; never someone else's files."""
    if os.path.isdir(out_dir) and os.listdir(out_dir) and not (
            os.path.exists(os.path.join(out_dir, "tune.toml"))
            or os.path.exists(os.path.join(out_dir, "study.db"))):
        raise ConfigError(out_dir, "holds files that are not a study's (no tune.toml); "
                          "use another --out")


def tune(base: Scenario, trials: int, out_dir: str, vary: Iterable[str], seeds: int = 3,
         objective: Objective = Objective(), sampler: str = "tpe", workers: int | None = None,
         scheduler: str | None = None, duration: float | None = None,
         holdout: int | None = None, connect_timeout: float = 10.0,
         progress: Callable[[dict], None] | None = None,
         notify: Callable[[str], None] | None = None, prune: bool = False) -> TuneResult:
    """Run (or resume) the study into ``out_dir`` and write its outputs (module docstring).

    Parameters
    ----------
    base : Scenario
        The scenario every trial starts from; its ``seed`` is the first tuning seed.
    trials : int
        The study's total number of trials (COMPLETE and FAIL ones count).
    out_dir : str
        The study's folder.
    vary : iterable of str
        ``KEY=SPEC``: the search space (:func:`parse_space`).
    seeds : int
        K, tuning seeds per trial: ``base.seed + 0 .. K-1``.
    objective : Objective
        What a trial minimises.
    sampler : str
        ``tpe`` (optuna's TPESampler) or ``cmaes`` (CmaEsSampler, on the cmaes package).
    workers : int, optional
        Local worker processes (default: the cores; 1: in this process).
    scheduler : str, optional
        A Dask scheduler's address: the runs go there.
    duration : float, optional
        Simulated time per run, s (default, or 0: the scenario's).
    holdout : int, optional
        H, held-out seeds ``base.seed + K .. K+H-1`` for the best trial (default
        ``max(2 K, 5)``; 0: no validation).
    progress : callable, optional
        Called after each trial with ``{"done", "total", "best", "best_trial",
        "runs_per_s", "pruned"}``.
    notify : callable, optional
        Called with each message (by default stderr).
    prune : bool
        Stop what cannot beat the best trial (``worst_ratio`` only; module docstring,
        "Pruning"): a trial's seed that the best did worst on runs first, a run stops
        once a ratio exceeds the best's objective, and such a trial ends PRUNED.

    Raises
    ------
    ConfigError
        Bad inputs (before anything is written), optuna missing, a folder holding another
        study or other files.
    """
    say = notify or batch._to_stderr
    optuna = _require_optuna(sampler)
    if trials < 1:
        raise ConfigError("--trials", f"must be >= 1 (got {trials})")
    if seeds < 1:
        raise ConfigError("--seeds", f"must be >= 1 (got {seeds})")
    if holdout is not None and holdout < 0:
        raise ConfigError("--holdout", f"must be >= 0 (got {holdout})")
    holdout = max(2 * seeds, 5) if holdout is None else holdout
    batch.check_options(1, workers, duration, connect_timeout)
    duration = duration or None
    params = parse_space(list(vary))
    _check_space(base, params, duration)
    _check_objective(base, objective)
    if prune and objective.name != "worst_ratio":
        raise ConfigError("--prune", f"is exact for worst_ratio only (a run above the best "
                          f"bounds the worst over the seeds, not a quantile); got "
                          f"--objective {objective.name}")
    ends = duration if duration is not None else base.sim.duration
    if ends and ends <= objective.transient:
        raise ConfigError("--duration", f"the runs end at {ends:g} s, before the objective's "
                          f"window starts (--transient {objective.transient:g} s); give a "
                          "longer --duration or a shorter --transient")
    _check_out(out_dir)
    record = _record(base, params, seeds, objective, duration, sampler)
    if prune:
        record["prune"] = True
    rec_path = os.path.join(out_dir, "tune.toml")
    if os.path.exists(rec_path):
        try:
            with open(rec_path, "rb") as fh:
                old = tomllib.load(fh)
        except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(rec_path, f"cannot be read ({batch._one_line(exc)}); use "
                              "another --out") from None
        if old != record:
            diff = sorted(k for k in set(old) | set(record) if old.get(k) != record.get(k))
            raise ConfigError(out_dir, f"holds a different study (tune.toml differs in "
                              f"{', '.join(diff)}); use another --out")
    t_start = time.perf_counter()
    with contextlib.ExitStack() as stack:
        client = (stack.enter_context(batch.connect(scheduler, connect_timeout))
                  if scheduler else None)
        try:
            os.makedirs(out_dir, exist_ok=True)
            with _outputs_lock(out_dir):  # a second process of the study may be here too
                if not os.path.exists(rec_path):
                    write_atomic(rec_path, tomli_w.dumps(record).encode())
        except OSError as exc:
            raise ConfigError(out_dir, f"cannot be the study's folder ({exc.strerror})") from None
        # SQLite takes one writer at a time; a process that finds the file locked waits up
        # to SQLITE_TIMEOUT s instead of sqlite3's 5 s (a loaded 2-core host once gave
        # "database is locked" to one of two processes on a study; optuna issue #820).
        storage = optuna.storages.RDBStorage(
            f"sqlite:///{os.path.abspath(os.path.join(out_dir, 'study.db'))}",
            engine_kwargs={"connect_args": {"timeout": SQLITE_TIMEOUT}})
        samp = (optuna.samplers.TPESampler(seed=base.seed) if sampler == "tpe"
                else optuna.samplers.CmaEsSampler(seed=base.seed, warn_independent_sampling=False))
        TS = optuna.trial.TrialState
        # Opening the study and marking a killed process's trials is one step under the
        # claim lock, as asking is: two processes started together do not collide here.
        with _outputs_lock(out_dir, "claim.lock"):
            study = optuna.create_study(storage=storage, study_name=base.name,
                                        direction="minimize", sampler=samp,
                                        load_if_exists=True)
            stale = [t.number for t in study.get_trials(deepcopy=False, states=(TS.RUNNING,))
                     if _stale(t.user_attrs.get("owner"))]
            for n in stale:
                study.tell(n, state=TS.FAIL, skip_if_finished=True)
        if stale:
            say(f"resuming: trial{'s' if len(stale) != 1 else ''} "
                f"{', '.join(map(str, stale))} left running by a killed process marked FAIL")
        if client is not None:
            n_workers = max(1, sum(client.nthreads().values()))
            where = f"Dask scheduler {scheduler}"
        else:
            n_workers = workers or os.cpu_count() or 1
            where = "in this process" if n_workers == 1 else f"{n_workers} local processes"
        per_wave = min(MAX_IN_FLIGHT, max(1, n_workers // math.gcd(n_workers, seeds)))
        if prune:
            # A pruning wave first runs one seed of each trial: two trials a worker keep
            # the workers busy when a run stops early.
            per_wave = min(MAX_IN_FLIGHT, 2 * n_workers)
        dists = {p.name: p.distribution() for p in params}
        finished = (TS.COMPLETE, TS.FAIL, TS.PRUNED)
        done0 = len(study.get_trials(deepcopy=False, states=finished))
        if done0 < trials:
            say(f"tuning '{base.name}': {trials - done0} of {trials} trials x {seeds} seeds "
                f"-> {out_dir} ({where})" + (f"; resuming after {done0}" if done0 else ""))
        else:
            say(f"study in {out_dir} has its {trials} trials ({done0} done); none to run")
        ran = runs = pruned = cut_runs = 0
        run_id = 0
        t_runs = time.perf_counter()
        while True:
            # Counting what is left and asking for it is one step under the study's claim
            # lock: a second process on the study counts only after these trials are in
            # the database as RUNNING, so together they run --trials, not more.
            with _outputs_lock(out_dir, "claim.lock"):
                all_t = study.get_trials(deepcopy=False)
                n_done = sum(1 for t in all_t if t.state in finished)
                n_running = sum(1 for t in all_t if t.state == TS.RUNNING)
                want = min(per_wave, trials - n_done - n_running)
                wave = []
                for _ in range(max(want, 0)):
                    trial = study.ask(dists)
                    trial.set_user_attr("owner", _owner())
                    wave.append(trial)
            if want <= 0:
                if n_running:
                    say(f"{n_running} trial{'s' if n_running != 1 else ''} still running in "
                        "another process; not waited for")
                break
            where_of, bad, scen_of = {}, {}, {}
            for trial in wave:
                try:
                    scen_of[trial.number] = _scenario_of(base, params, trial.params)
                except ConfigError as exc:
                    bad[trial.number] = str(exc)
            rows: dict[int, list] = {t.number: [] for t in wave}
            alive = [t for t in wave if t.number not in bad]
            cut: dict[int, float] = {}             # pruned trial -> its lower bound
            # Without pruning one stage runs every seed; with it one seed of each trial runs
            # first, the one the best trial did worst on (the likeliest to show that a
            # trial cannot beat it: on `realistic` the worst seed is the hand placement's
            # largest error, whatever the gains), and only the trials that can still beat
            # the best run the rest (every run also stops once it cannot).
            best_now = _best(study, TS) if prune else None
            first = _hardest_seed(best_now, seeds)
            stages = ([[first], [j for j in range(seeds) if j != first]]
                      if prune and seeds > 1 else [range(seeds)])
            try:
                for i, stage in enumerate(stages):
                    if prune and i:               # another process may have told since
                        best_now = _best(study, TS)
                    above = best_now.value if best_now is not None else None
                    jobs = []
                    for trial in alive:
                        for j in stage:
                            s = dataclasses.replace(scen_of[trial.number], seed=base.seed + j)
                            jobs.append((s, run_id, {}, duration, objective.transient,
                                         above, objective.bounds))
                            where_of[run_id] = trial.number
                            run_id += 1
                    for row in batch.execute(jobs, n_workers, client, say, run_metrics):
                        rows[where_of[row["run"]]].append(row)
                        runs += 1
                        cut_runs += bool(row.get("pruned"))
                    if above is not None:
                        for trial in alive:
                            lb = lower_bound(rows[trial.number], objective)
                            if lb > above:
                                cut[trial.number] = lb
                        alive = [t for t in alive if t.number not in cut]
            except BaseException:
                # Interrupted (Ctrl-C, a lost scheduler): the wave's trials end as FAIL
                # here, not RUNNING under this process's name (a kill leaves them to the
                # next resume).
                for trial in wave:
                    with contextlib.suppress(Exception):
                        study.tell(trial, state=TS.FAIL, skip_if_finished=True)
                raise
            for trial in wave:
                if trial.number in bad:
                    ev = {"objective": FAILURE, "failed_runs": seeds,
                          "failures": [bad[trial.number]], "ratios": {}}
                else:
                    ev = _evaluation(rows[trial.number], objective)
                for k in ("ratios", "values", "saturation", "chattering", "failed_runs",
                          "failures"):
                    if k in ev and trial.number not in cut:
                        trial.set_user_attr(k, ev[k])
                if trial.number in cut:
                    # Its worst_ratio is at least the lower bound, above the best's: it
                    # cannot be the best (optuna's TPE ranks pruned trials by it).
                    lb = cut[trial.number]
                    trial.set_user_attr("lower_bound", lb)
                    # A run that failed or stopped on its own (not pruned) is still said.
                    own = [r for r in rows[trial.number]
                           if r.get("status") != "completed" and not r.get("pruned")]
                    if own:
                        trial.set_user_attr("failed_runs", len(own))
                        trial.set_user_attr("failures", _failures(own))
                    trial.set_user_attr("runs", len(rows[trial.number]))
                    trial.report(lb, len(rows[trial.number]) - 1)
                    study.tell(trial, state=TS.PRUNED)
                    pruned += 1
                else:
                    study.tell(trial, ev["objective"])
                ran += 1
                if progress is not None:
                    best = _best(study, TS)
                    el = time.perf_counter() - t_runs
                    progress({"done": n_done + wave.index(trial) + 1,
                              "total": trials, "best": best.value if best else None,
                              "best_trial": best.number if best else None,
                              "runs_per_s": runs / el if el > 0 else 0.0,
                              "pruned": pruned})
        wall = time.perf_counter() - t_start
        best = _best(study, TS)
        if best is None:
            raise ConfigError("tune", f"no trial of the study in {out_dir} has completed; "
                              "rerun with more --trials")
        # Two processes of one study may end together: one writes the outputs at a time.
        with _outputs_lock(out_dir):
            return _write_outputs(study, TS, base, params, seeds, objective, duration,
                                  holdout, out_dir, n_workers, client, say, ran, runs, wall,
                                  trials, {"prune": prune, "pruned_now": pruned,
                                           "stopped_runs_now": cut_runs})


@contextlib.contextmanager
def _outputs_lock(out_dir: str, name: str = "tune.lock"):
    """Hold ``out_dir/name`` (omms.io.atomic.lock, waiting for it): ``tune.lock`` while
    outputs are written, ``claim.lock`` while trials are counted and asked for."""
    with lock(os.path.join(out_dir, name), wait=True):
        yield


def _hardest_seed(best, seeds: int) -> int:
    """The tuning seed (0 .. seeds-1) on which trial ``best`` had its largest J_run (0
    without a best trial or its runs' values)."""
    values = (best.user_attrs.get("values") if best is not None else None) or []
    if len(values) != seeds:
        return 0
    return int(np.argmax(values))


def _best(study, TS):
    complete = study.get_trials(deepcopy=False, states=(TS.COMPLETE,))
    return min(complete, key=lambda t: (t.value, t.number)) if complete else None


# --- outputs -----------------------------------------------------------------------------

def _write_outputs(study, TS, base, params, seeds, objective, duration, holdout, out_dir,
                   n_workers, client, say, ran, runs, wall, trials,
                   pruning: dict | None = None) -> TuneResult:
    best = _best(study, TS)
    all_t = study.get_trials(deepcopy=False)
    best_scen = _scenario_of(base, params, best.params)
    tuned = dataclasses.replace(
        best_scen, name=f"{base.name}_tuned",
        description=(f"{base.description} -- tuned by omms tune: trial {best.number}, "
                     f"{objective.name} {best.value:.4g} on seeds {base.seed}.."
                     f"{base.seed + seeds - 1}").strip(" -"))
    write_atomic(os.path.join(out_dir, "best.toml"), dumps(tuned).encode())
    _write_trials(os.path.join(out_dir, "trials.csv"), all_t, params)
    fig_dir = os.path.join(out_dir, "figures")
    os.makedirs(fig_dir, exist_ok=True)
    _history_figure(all_t, TS, os.path.join(fig_dir, "history.png"), objective)
    importance = _importance(study, TS, os.path.join(fig_dir, "importance.png"))
    if "note" in importance:
        say(f"importance: {importance['note']}")
    tuning_eval = {k: best.user_attrs.get(k) for k in ("ratios", "saturation", "chattering",
                                                       "failed_runs", "values")}
    tuning_eval["objective"] = best.value
    tuning_eval["seeds"] = list(range(base.seed, base.seed + seeds))
    validation = None
    if holdout:
        validation = _validate(best, best_scen, base, seeds, holdout, objective, duration,
                               out_dir, n_workers, client, say, tuning_eval)
        runs += validation.pop("_runs", 0)
    counts = {s.name: sum(1 for t in all_t if t.state == s) for s in TS}
    summary = {
        "scenario": base.name, "out": out_dir, "sampler": study.sampler.__class__.__name__,
        "objective": dataclasses.asdict(objective) | {"failure": FAILURE,
                                                      "quantile": QUANTILE},
        "search_space": [str(p.spec) for p in params],
        "seeds": tuning_eval["seeds"], "duration_s": duration,
        "trials": {"total": trials, "in_study": len(all_t), "run_now": ran,
                   **{k.lower(): v for k, v in counts.items() if v}},
        "best": {"trial": best.number, "value": best.value, "params": best.params,
                 "ratios": best.user_attrs.get("ratios")},
        "validation": None if validation is None else {
            "seeds": validation["holdout"]["seeds"],
            "objective": validation["holdout"]["objective"],
            "untuned_objective": (validation.get("untuned_holdout") or {}).get("objective"),
            "bounds_held": validation["bounds_held"]},
        "importance": importance,
        "pruning": pruning or {"prune": False},
        "runs_now": runs, "wall_time_s": wall,
        "runs_per_s": runs / wall if wall > 0 and runs else None,
        "workers": n_workers,
    }
    write_atomic(os.path.join(out_dir, "summary.json"),
                        (json.dumps(summary, indent=2, default=str) + "\n").encode())
    return TuneResult(out_dir, ran, len(all_t), best.number, best.value, dict(best.params),
                      validation, summary)


def _write_trials(path: str, all_t, params) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    names = [p.name for p in params]
    # The joint angles' columns only where a trial judged them (a study on the twin).
    bounds = [b[0] for b in BOUNDS] + [b[0] for b in JOINT_BOUNDS if any(
        b[0] in (t.user_attrs.get("ratios") or {}) for t in all_t)]
    lb = any("lower_bound" in t.user_attrs for t in all_t)      # a study with --prune
    w.writerow(["number", "state", "objective", *names, *[f"{b}_ratio" for b in bounds],
                "saturation", "chattering", "failed_runs", "duration_s",
                *(["lower_bound"] if lb else [])])
    for t in all_t:
        r = t.user_attrs.get("ratios") or {}
        dur = (t.datetime_complete - t.datetime_start).total_seconds() \
            if t.datetime_complete and t.datetime_start else ""
        w.writerow([t.number, t.state.name, "" if t.value is None else repr(t.value),
                    *[t.params.get(n, "") for n in names],
                    *["" if r.get(b) is None else repr(r[b]) for b in bounds],
                    t.user_attrs.get("saturation", ""), t.user_attrs.get("chattering", ""),
                    t.user_attrs.get("failed_runs", ""), dur,
                    *([repr(t.user_attrs["lower_bound"]) if "lower_bound" in t.user_attrs
                       else ""] if lb else [])])
    write_atomic(path, buf.getvalue().encode())


def _history_figure(all_t, TS, path: str, objective: Objective) -> None:
    from matplotlib.figure import Figure
    done = [t for t in all_t if t.state == TS.COMPLETE]
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.add_subplot()
    if done:
        n = [t.number for t in done]
        v = [t.value for t in done]
        ok = [x < FAILURE for x in v]
        ax.plot([a for a, k in zip(n, ok) if k], [b for b, k in zip(v, ok) if k], "o",
                ms=4, label="trial")
        if not all(ok):
            ax.plot([a for a, k in zip(n, ok) if not k], [FAILURE] * (len(ok) - sum(ok)),
                    "x", color="tab:red", label=f"failed run ({FAILURE:g})")
        cut = [t for t in all_t if t.state == TS.PRUNED and "lower_bound" in t.user_attrs]
        if cut:
            ax.plot([t.number for t in cut],
                    [min(t.user_attrs["lower_bound"], FAILURE) for t in cut], "v", ms=3,
                    color="0.6", label="pruned (its lower bound)")
        ax.step(n, np.minimum.accumulate(v), where="post", color="k", label="best so far")
        if max(v) / max(min(v), 1e-12) > 20:
            ax.set_yscale("log")
    ax.axhline(1.0, color="tab:green", lw=0.8, ls="--", label="every bound just held")
    ax.set_xlabel("trial")
    ax.set_ylabel(f"{objective.name} (-)")
    ax.set_title("optimisation history")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)


def _importance(study, TS, path: str) -> dict:
    """The parameters' importance (fANOVA, or PED-ANOVA without scikit-learn) and its plot."""
    from matplotlib.figure import Figure
    from optuna import importance as imp
    done = study.get_trials(deepcopy=False, states=(TS.COMPLETE,))
    if len(done) < MIN_IMPORTANCE_TRIALS:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
        return {"note": f"skipped: {len(done)} complete trials, fewer than "
                        f"{MIN_IMPORTANCE_TRIALS}"}
    try:
        import sklearn  # noqa: F401
        evaluator, method = imp.FanovaImportanceEvaluator(seed=0), "fANOVA"
    except ImportError:
        evaluator, method = imp.PedAnovaImportanceEvaluator(), \
            "PED-ANOVA (fANOVA needs scikit-learn)"
    try:
        values = imp.get_param_importances(study, evaluator=evaluator)
    except Exception as exc:  # noqa: BLE001 -- e.g. all values equal: the study stands
        return {"note": f"skipped: {method} failed ({batch._one_line(exc)})"}
    fig = Figure(figsize=(7, 0.5 + 0.4 * max(len(values), 1)), layout="constrained")
    ax = fig.add_subplot()
    names = list(values)[::-1]
    ax.barh(names, [values[n] for n in names])
    ax.set_xlabel("importance (-)")
    ax.set_title(f"parameter importance, {method}")
    fig.savefig(path, dpi=120)
    return {"method": method, "values": {k: float(v) for k, v in values.items()}}


def _validate(best, best_scen, base, seeds, holdout, objective, duration, out_dir,
              n_workers, client, say, tuning_eval) -> dict:
    """The best trial on the held-out seeds (reused from validation.json when it is the
    same trial, gains and seeds)."""
    path = os.path.join(out_dir, "validation.json")
    hold = list(range(base.seed + seeds, base.seed + seeds + holdout))
    key = {"trial": best.number, "params": best.params, "holdout_seeds": hold}
    if os.path.exists(path):
        with contextlib.suppress(OSError, ValueError):
            with open(path, encoding="utf-8") as fh:
                old = json.load(fh)
            if {k: old.get(k) for k in key} == json.loads(json.dumps(key)):
                say(f"validation: the best trial's held-out runs are in {path} already")
                return old
    say(f"validation: trial {best.number} and the untuned scenario on {holdout} held-out "
        f"seeds {hold[0]}..{hold[-1]}")
    # The scenario's own gains on the same seeds: before and after tuning, side by side.
    jobs = [(dataclasses.replace(sc, seed=s), i + j * holdout, {}, duration,
             objective.transient)
            for j, sc in enumerate((best_scen, base)) for i, s in enumerate(hold)]
    rows = list(batch.execute(jobs, n_workers, client, say, run_metrics))
    ev = _evaluation([r for r in rows if r["run"] < holdout], objective)
    ev_base = _evaluation([r for r in rows if r["run"] >= holdout], objective)
    held = {b: (ev["ratios"][b] is not None and ev["ratios"][b] <= 1.0) for b in ev["ratios"]}
    out = {**key, "objective": objective.name, "tuning": tuning_eval, "holdout": ev,
           "untuned_holdout": ev_base, "bounds_held": held}
    write_atomic(path, (json.dumps(out, indent=2) + "\n").encode())
    write_atomic(os.path.join(out_dir, "validation.md"), _validation_md(out).encode())
    return {**out, "_runs": len(rows)}


def _validation_md(v: dict) -> str:
    tu, ho = v["tuning"], v["holdout"]
    un = v.get("untuned_holdout") or {"ratios": {}, "failed_runs": None}

    def f(x):
        return "-" if x is None else f"{x:.4g}"
    seeds = f"{tu['seeds'][0]}..{tu['seeds'][-1]}"
    hseeds = f"{ho['seeds'][0]}..{ho['seeds'][-1]}" if ho["seeds"] else "-"
    lines = [f"# Validation of trial {v['trial']} on held-out seeds", "",
             "Gains: " + ", ".join(f"`{k} = {x:.6g}`" if isinstance(x, float) else
                                   f"`{k} = {x}`" for k, x in v["params"].items()), "",
             f"| | tuned, tuning seeds {seeds} | untuned, held-out seeds {hseeds} | "
             f"tuned, held-out seeds {hseeds} | bound | tuned holds held out |",
             "|---|---|---|---|---|---|",
             f"| {v['objective']} | {f(tu['objective'])} | {f(un.get('objective'))} | "
             f"{f(ho['objective'])} | | |"]
    for name, bound, _scale, unit in BOUNDS + JOINT_BOUNDS:
        if name not in v["bounds_held"]:
            continue                            # a joint angle, on the analytic plant
        ht = (tu.get("ratios") or {}).get(name)
        hh = ho["ratios"].get(name)
        hu = un["ratios"].get(name)
        lines.append(f"| worst {name} / bound | {f(ht)} | {f(hu)} | {f(hh)} | {bound} {unit} | "
                     f"{'yes' if v['bounds_held'][name] else 'no'} |")
    lines += [f"| saturation (fraction) | {f(tu.get('saturation'))} | "
              f"{f(un.get('saturation'))} | {f(ho.get('saturation'))} | | |",
              f"| chattering (1/s) | {f(tu.get('chattering'))} | "
              f"{f(un.get('chattering'))} | {f(ho.get('chattering'))} | | |",
              f"| failed runs | {tu.get('failed_runs')} | {un.get('failed_runs')} | "
              f"{ho['failed_runs']} | | |", "",
              "Ratios are max |e_i| after the transient (true errors) over Section 5.2's bound; "
              "below 1 the bound holds on every seed. The untuned column is the study's "
              "scenario with its own gains on the same held-out seeds."
              + (" The joint angles' ratios are max |theta_i - theta_i,sim| after the "
                 "transient, theta_i,sim from the analytic plant on the same seed."
                 if any(k.startswith("theta") for k in v["bounds_held"]) else ""), ""]
    if ho.get("failures"):
        lines += ["Held-out failures: " + "; ".join(ho["failures"]), ""]
    return "\n".join(lines)
