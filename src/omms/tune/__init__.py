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

Modules
=======
:mod:`omms.tune.spec` (:class:`TuneSpec`, the study described and checked),
:mod:`omms.tune.space` (the search space), :mod:`omms.tune.objective` (J per run, the
objective, the lower bound), :mod:`omms.tune.runs` (one run in a worker, the pruning stop
rule), :mod:`omms.tune.study` (the optuna study: folder, ask, run, tell),
:mod:`omms.tune.outputs` (the files), :mod:`omms.tune.run` (:func:`tune`). Python use::

    from omms import load
    from omms.tune import TuneSpec, tune
    spec = TuneSpec(base=load("realistic"), trials=50, out_dir="study",
                    vary=("controller.gains.Q=loguniform(10,200)",), seeds=5)
    result = tune(spec)
"""

from __future__ import annotations

from .objective import (BOUNDS, BOUNDS_OF_E, FAILURE, JOINT_BOUNDS, OBJECTIVES, QUANTILE,
                        Objective, aggregate, evaluation, lower_bound, run_value)
from .outputs import MIN_IMPORTANCE_TRIALS, TuneResult
from .run import tune
from .runs import Runner, StopAbove, TrialRun, measure, run_metrics
from .space import SEARCHABLE, Param, parse_space, scenario_of
from .spec import SAMPLERS, TuneSpec
from .study import MAX_IN_FLIGHT, SQLITE_TIMEOUT, StudyStats, TuneProgress

__all__ = ["FAILURE", "OBJECTIVES", "QUANTILE", "BOUNDS", "JOINT_BOUNDS", "BOUNDS_OF_E",
           "Objective", "run_value", "aggregate", "lower_bound", "evaluation",
           "SEARCHABLE", "Param", "parse_space", "scenario_of",
           "StopAbove", "TrialRun", "run_metrics", "measure", "Runner",
           "SAMPLERS", "TuneSpec", "TuneProgress", "StudyStats", "MAX_IN_FLIGHT",
           "SQLITE_TIMEOUT", "MIN_IMPORTANCE_TRIALS", "TuneResult", "tune"]
