"""The optuna study: its folder and record, trials asked a wave at a time, run, told, pruned.

``DIR/study.db`` is optuna's RDB storage (SQLite, shared by processes on the study); the
study is named after the scenario. ``DIR/tune.toml`` records the study
(:func:`record_of`); a folder whose record differs is refused (:func:`check_folder`).
Counting what is left and asking for it is one step under ``DIR/claim.lock``
(:func:`hold`), so that processes sharing a study run ``--trials`` between them; a trial
is owned by the process that asked for it (user attribute ``owner``, ``host:pid``), and
a RUNNING trial whose owner on this host is gone is marked FAIL when a study opens
(:func:`open_study`). :func:`run_study` asks, runs and tells the trials until the study
has its total.
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import socket
import time
import tomllib
from dataclasses import dataclass
from typing import Callable, Iterator, NamedTuple

import numpy as np
import tomli_w

from ..config import ConfigError, install_hint, one_line
from ..io.atomic import lock, write_atomic
from ..model.kinds import RunStatus
from ..scenario import dumps
from .objective import FAILURE, Objective, evaluation, failures, lower_bound
from .runs import Runner, TrialRun
from .space import scenario_of
from .spec import TuneSpec

__all__ = ["MAX_IN_FLIGHT", "SQLITE_TIMEOUT", "CLAIM_LOCK", "OUTPUTS_LOCK", "TuneProgress",
           "StudyStats", "require_optuna", "record_of", "check_folder", "make_folder", "hold",
           "open_study", "best_trial", "hardest_seed", "run_study"]

#: Most trials in flight at once (their runs share the workers).
MAX_IN_FLIGHT = 4
#: How long (s) a process waits for the study's SQLite file when another one writes it.
SQLITE_TIMEOUT = 120.0
#: Held while trials are counted and asked for (and while a study opens).
CLAIM_LOCK = "claim.lock"
#: Held while the outputs (and tune.toml) are written.
OUTPUTS_LOCK = "tune.lock"


class TuneProgress(NamedTuple):
    """After each trial: trials done of the total, the best objective and its trial (None
    before one completes), runs per second so far, trials pruned now."""

    done: int
    total: int
    best: float | None
    best_trial: int | None
    runs_per_s: float
    pruned: int


@dataclass(kw_only=True)
class StudyStats:
    """What this process has done in the study: trials told, runs run, trials pruned, runs
    stopped by pruning; ``next_run`` is the next run id."""

    ran: int = 0
    runs: int = 0
    pruned: int = 0
    cut_runs: int = 0
    next_run: int = 0


class _WaveRuns(NamedTuple):
    """A wave's runs: the rows of each trial, the pruned trials' lower bounds, and the
    trials whose values gave no valid scenario (why)."""

    rows: dict[int, list[dict]]
    cut: dict[int, float]
    bad: dict[int, str]


def require_optuna(sampler: str | None = None):
    """optuna (its logging quieted), or ConfigError; the cmaes package for ``cmaes``."""
    try:
        import optuna
    except ImportError:
        raise ConfigError("tune", "needs optuna: " + install_hint("tune")) from None
    if sampler == "cmaes":
        try:
            import cmaes  # noqa: F401
        except ImportError:
            raise ConfigError("--sampler", "cmaes needs the cmaes package: "
                              + install_hint("tune")) from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def record_of(spec: TuneSpec) -> dict:
    """What ``tune.toml`` holds of the study."""
    rec = {"scenario": tomllib.loads(dumps(spec.base)), "vary": [str(p.spec) for p in spec.space],
           "seeds": spec.seeds, "objective": dataclasses.asdict(spec.objective),
           "sampler": spec.sampler}
    # All six bounds is the default, recorded as before the option (older studies resume).
    if spec.objective.bounds == Objective().bounds:
        del rec["objective"]["bounds"]
    else:
        rec["objective"]["bounds"] = list(spec.objective.bounds)
    if spec.duration is not None:
        rec["duration"] = spec.duration
    if spec.prune:
        rec["prune"] = True
    return rec


def check_folder(spec: TuneSpec, record: dict) -> None:
    """Refuse a folder that holds another study, or files that are not a study's
    (ConfigError, before anything is written): new, empty, or this study's."""
    out_dir = spec.out_dir
    rec_path = os.path.join(out_dir, "tune.toml")
    if os.path.isdir(out_dir) and os.listdir(out_dir) and not (
            os.path.exists(rec_path) or os.path.exists(os.path.join(out_dir, "study.db"))):
        raise ConfigError(out_dir, "holds files that are not a study's (no tune.toml); "
                          "use another --out")
    if not os.path.exists(rec_path):
        return
    try:
        with open(rec_path, "rb") as fh:
            old = tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(rec_path, f"cannot be read ({one_line(exc)}); use "
                          "another --out") from None
    if old != record:
        diff = sorted(k for k in set(old) | set(record) if old.get(k) != record.get(k))
        raise ConfigError(out_dir, f"holds a different study (tune.toml differs in "
                          f"{', '.join(diff)}); use another --out")


def make_folder(spec: TuneSpec, record: dict) -> None:
    """The study's folder, with its ``tune.toml`` (written once, under the outputs' lock:
    a second process of the study may be here too); ConfigError if it cannot be."""
    try:
        os.makedirs(spec.out_dir, exist_ok=True)
        with hold(spec.out_dir):
            rec_path = os.path.join(spec.out_dir, "tune.toml")
            if not os.path.exists(rec_path):
                write_atomic(rec_path, tomli_w.dumps(record).encode())
    except OSError as exc:
        raise ConfigError(spec.out_dir, f"cannot be the study's folder ({exc.strerror})"
                          ) from None


@contextlib.contextmanager
def hold(out_dir: str, name: str = OUTPUTS_LOCK) -> Iterator[None]:
    """Hold ``out_dir/name`` (omms.io.atomic.lock, waiting for it): :data:`OUTPUTS_LOCK`
    while outputs are written, :data:`CLAIM_LOCK` while trials are counted and asked for."""
    with lock(os.path.join(out_dir, name), wait=True):
        yield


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


def open_study(spec: TuneSpec, optuna, say: Callable[[str], None]):
    """The study in ``spec.out_dir`` (made or loaded), a killed process's trials marked
    FAIL (and said)."""
    # SQLite takes one writer at a time; a process that finds the file locked waits up
    # to SQLITE_TIMEOUT s instead of sqlite3's 5 s (a loaded 2-core host once gave
    # "database is locked" to one of two processes on a study; optuna issue #820).
    storage = optuna.storages.RDBStorage(
        f"sqlite:///{os.path.abspath(os.path.join(spec.out_dir, 'study.db'))}",
        engine_kwargs={"connect_args": {"timeout": SQLITE_TIMEOUT}})
    seed = spec.base.seed
    sampler = (optuna.samplers.TPESampler(seed=seed) if spec.sampler == "tpe"
               else optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False))
    TS = optuna.trial.TrialState
    # Opening the study and marking a killed process's trials is one step under the
    # claim lock, as asking is: two processes started together do not collide here.
    with hold(spec.out_dir, CLAIM_LOCK):
        study = optuna.create_study(storage=storage, study_name=spec.base.name,
                                    direction="minimize", sampler=sampler,
                                    load_if_exists=True)
        stale = [t.number for t in study.get_trials(deepcopy=False, states=(TS.RUNNING,))
                 if _stale(t.user_attrs.get("owner"))]
        for n in stale:
            study.tell(n, state=TS.FAIL, skip_if_finished=True)
    if stale:
        say(f"resuming: trial{'s' if len(stale) != 1 else ''} "
            f"{', '.join(map(str, stale))} left running by a killed process marked FAIL")
    return study


def _states():
    from optuna.trial import TrialState
    return TrialState


def best_trial(study):
    """The COMPLETE trial of the smallest objective (the first of equals), or None."""
    complete = study.get_trials(deepcopy=False, states=(_states().COMPLETE,))
    return min(complete, key=lambda t: (t.value, t.number)) if complete else None


def hardest_seed(best, seeds: int) -> int:
    """The tuning seed (0 .. seeds-1) on which trial ``best`` had its largest J_run (0
    without a best trial or its runs' values)."""
    values = (best.user_attrs.get("values") if best is not None else None) or []
    if len(values) != seeds:
        return 0
    return int(np.argmax(values))


def run_study(study, spec: TuneSpec, runner: Runner, *, say: Callable[[str], None],
              progress: Callable[[TuneProgress], None] | None = None) -> StudyStats:
    """Ask, run and tell trials until the study has ``spec.trials`` (omms.tune, "Study and
    folder", "Pruning"); what this process did."""
    TS = _states()
    n_workers = runner.workers
    per_wave = min(MAX_IN_FLIGHT, max(1, n_workers // math.gcd(n_workers, spec.seeds)))
    if spec.prune:
        # A pruning wave first runs one seed of each trial: two trials a worker keep
        # the workers busy when a run stops early.
        per_wave = min(MAX_IN_FLIGHT, 2 * n_workers)
    dists = {p.name: p.distribution() for p in spec.space}
    finished = (TS.COMPLETE, TS.FAIL, TS.PRUNED)
    done0 = len(study.get_trials(deepcopy=False, states=finished))
    if done0 < spec.trials:
        say(f"tuning '{spec.base.name}': {spec.trials - done0} of {spec.trials} trials x "
            f"{spec.seeds} seeds -> {spec.out_dir} ({runner.where})"
            + (f"; resuming after {done0}" if done0 else ""))
    else:
        say(f"study in {spec.out_dir} has its {spec.trials} trials ({done0} done); "
            "none to run")
    stats = StudyStats()
    t_runs = time.perf_counter()
    while True:
        # Counting what is left and asking for it is one step under the study's claim
        # lock: a second process on the study counts only after these trials are in
        # the database as RUNNING, so together they run --trials, not more.
        with hold(spec.out_dir, CLAIM_LOCK):
            all_t = study.get_trials(deepcopy=False)
            n_done = sum(1 for t in all_t if t.state in finished)
            n_running = sum(1 for t in all_t if t.state == TS.RUNNING)
            want = min(per_wave, spec.trials - n_done - n_running)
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
        runs = _run_wave(study, wave, spec=spec, runner=runner, stats=stats)
        for k, trial in enumerate(wave):
            _tell(study, trial, runs, spec=spec, stats=stats)
            if progress is not None:
                best = best_trial(study)
                el = time.perf_counter() - t_runs
                progress(TuneProgress(done=n_done + k + 1, total=spec.trials,
                                      best=best.value if best else None,
                                      best_trial=best.number if best else None,
                                      runs_per_s=stats.runs / el if el > 0 else 0.0,
                                      pruned=stats.pruned))
    return stats


def _run_wave(study, wave: list, *, spec: TuneSpec, runner: Runner,
              stats: StudyStats) -> _WaveRuns:
    """Run the seeds of a wave's trials; with pruning, one seed of each first (the one the
    best trial did worst on: on `realistic` the worst seed is the hand placement's largest
    error, whatever the gains), then the rest of the trials that can still beat the best
    (every run also stops once it cannot). Interrupted (Ctrl-C, a lost scheduler), the
    wave's trials end as FAIL here, not RUNNING under this process's name (a kill leaves
    them to the next resume)."""
    objective = spec.objective
    scen_of, bad = {}, {}
    for trial in wave:
        try:
            scen_of[trial.number] = scenario_of(spec.base, spec.space, trial.params)
        except ConfigError as exc:
            bad[trial.number] = str(exc)
    rows: dict[int, list] = {t.number: [] for t in wave}
    alive = [t for t in wave if t.number not in bad]
    cut: dict[int, float] = {}             # pruned trial -> its lower bound
    where_of: dict[int, int] = {}          # run id -> trial number
    best_now = best_trial(study) if spec.prune else None
    first = hardest_seed(best_now, spec.seeds)
    stages = ([[first], [j for j in range(spec.seeds) if j != first]]
              if spec.prune and spec.seeds > 1 else [range(spec.seeds)])
    try:
        for i, stage in enumerate(stages):
            if spec.prune and i:               # another process may have told since
                best_now = best_trial(study)
            above = best_now.value if best_now is not None else None
            jobs = []
            for trial in alive:
                for j in stage:
                    s = dataclasses.replace(scen_of[trial.number], seed=spec.base.seed + j)
                    jobs.append(TrialRun(scenario=s, run=stats.next_run, drawn={},
                                         duration=spec.duration,
                                         transient=objective.transient, stop_above=above,
                                         bounds=objective.bounds))
                    where_of[stats.next_run] = trial.number
                    stats.next_run += 1
            for row in runner.run(jobs):
                rows[where_of[row["run"]]].append(row)
                stats.runs += 1
                stats.cut_runs += bool(row.get("pruned"))
            if above is not None:
                for trial in alive:
                    lb = lower_bound(rows[trial.number], objective)
                    if lb > above:
                        cut[trial.number] = lb
                alive = [t for t in alive if t.number not in cut]
    except BaseException:
        TS = _states()
        for trial in wave:
            with contextlib.suppress(Exception):
                study.tell(trial, state=TS.FAIL, skip_if_finished=True)
        raise
    return _WaveRuns(rows, cut, bad)


def _tell(study, trial, runs: _WaveRuns, *, spec: TuneSpec, stats: StudyStats) -> None:
    """Tell the study a trial's end: its objective and what it is made of (user
    attributes), or PRUNED with its lower bound."""
    n = trial.number
    if n in runs.bad:
        ev = {"objective": FAILURE, "failed_runs": spec.seeds, "failures": [runs.bad[n]],
              "ratios": {}}
    else:
        ev = evaluation(runs.rows[n], spec.objective)
    for k in ("ratios", "values", "saturation", "chattering", "failed_runs", "failures"):
        if k in ev and n not in runs.cut:
            trial.set_user_attr(k, ev[k])
    if n in runs.cut:
        # Its worst_ratio is at least the lower bound, above the best's: it
        # cannot be the best (optuna's TPE ranks pruned trials by it).
        lb = runs.cut[n]
        trial.set_user_attr("lower_bound", lb)
        # A run that failed or stopped on its own (not pruned) is still said.
        own = [r for r in runs.rows[n] if r.get("status") != RunStatus.COMPLETED
               and not r.get("pruned")]
        if own:
            trial.set_user_attr("failed_runs", len(own))
            trial.set_user_attr("failures", failures(own))
        trial.set_user_attr("runs", len(runs.rows[n]))
        trial.report(lb, len(runs.rows[n]) - 1)
        study.tell(trial, state=_states().PRUNED)
        stats.pruned += 1
    else:
        study.tell(trial, ev["objective"])
    stats.ran += 1
