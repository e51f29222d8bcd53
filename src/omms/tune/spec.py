"""A tuning study, described: :class:`TuneSpec`, checked whole when it is made.

Every field is checked in ``__post_init__`` (its type, its range, and against the others
and the scenario: the search space's ends give valid scenarios, the objective can judge
the scenario, pruning needs ``worst_ratio``, the runs last past the objective's
transient); a bad one is a :class:`~omms.config.ConfigError` naming it as ``omms tune``'s
option (``--trials: must be >= 1 (got 0)``). What is left to :func:`omms.tune.tune`: optuna
itself, and the folder.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

from .. import batch
from ..config import ConfigError
from ..scenario import Scenario
from .objective import Objective, check_objective
from .space import Param, check_space, parse_space

__all__ = ["SAMPLERS", "TuneSpec"]

#: The samplers, by name: optuna's TPESampler and CmaEsSampler.
SAMPLERS = ("tpe", "cmaes")


def _whole(flag: str, v, lo: int, none_ok: bool = False) -> None:
    if v is None and none_ok:
        return
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(flag, f"must be a whole number >= {lo} (got {v!r})")
    if v < lo:
        raise ConfigError(flag, f"must be >= {lo} (got {v})")


def _real(flag: str, v, none_ok: bool = True) -> None:
    if v is None and none_ok:
        return
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(flag, f"must be a number (got {v!r})")


@dataclass(frozen=True, kw_only=True)
class TuneSpec:
    """What a study is: the scenario, the search, the seeds, the objective, where it runs.

    Attributes
    ----------
    base : Scenario
        The scenario every trial starts from; its ``seed`` is the first tuning seed.
    trials : int
        The study's total number of trials (COMPLETE, FAIL and PRUNED ones count).
    out_dir : str
        The study's folder (a path-like is taken as its string).
    vary : tuple of str
        ``KEY=SPEC``: the search space (omms.tune.space.parse_space; a single string is
        one item). :attr:`space` is it read.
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
        Simulated time per run, s (default, or 0: the scenario's; 0 is kept as None).
    holdout : int, optional
        H, held-out seeds ``base.seed + K .. K+H-1`` for the best trial (default
        ``max(2 K, 5)``, filled in; 0: no validation).
    connect_timeout : float
        How long to try to reach ``scheduler``, s.
    prune : bool
        Stop what cannot beat the best trial (``worst_ratio`` only; omms.tune, "Pruning").
    """

    base: Scenario
    trials: int
    out_dir: str
    vary: tuple[str, ...]
    seeds: int = 3
    objective: Objective = field(default_factory=Objective)
    sampler: str = "tpe"
    workers: int | None = None
    scheduler: str | None = None
    duration: float | None = None
    holdout: int | None = None
    connect_timeout: float = 10.0
    prune: bool = False
    #: The search space, read from :attr:`vary`.
    space: tuple[Param, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        put = object.__setattr__              # a frozen record's fields, filled in once
        if not isinstance(self.base, Scenario):
            raise ConfigError("scenario", f"expected a Scenario (omms.load), got "
                              f"{type(self.base).__name__}")
        if self.sampler not in SAMPLERS:
            raise ConfigError("--sampler", f"must be tpe or cmaes (got {self.sampler!r})")
        _whole("--trials", self.trials, 1)
        _whole("--seeds", self.seeds, 1)
        _whole("--holdout", self.holdout, 0, none_ok=True)
        put(self, "holdout", max(2 * self.seeds, 5) if self.holdout is None else self.holdout)
        _whole("--workers", self.workers, 1, none_ok=True)
        _real("--duration", self.duration)
        _real("--connect-timeout", self.connect_timeout, none_ok=False)
        batch.check_options(1, self.workers, self.duration, self.connect_timeout)
        put(self, "duration", self.duration or None)
        if self.scheduler is not None and not isinstance(self.scheduler, str):
            raise ConfigError("--scheduler", f"must be an address (got {self.scheduler!r})")
        if not isinstance(self.prune, bool):
            raise ConfigError("--prune", f"must be true or false (got {self.prune!r})")
        try:
            put(self, "out_dir", os.fspath(self.out_dir))
        except TypeError:
            raise ConfigError("--out", f"must be a folder's path (got {self.out_dir!r})") from None
        if not isinstance(self.objective, Objective):
            raise ConfigError("--objective", "expected an omms.tune.Objective, got "
                              f"{type(self.objective).__name__}")
        vary = (self.vary,) if isinstance(self.vary, str) else tuple(self.vary)
        if not all(isinstance(v, str) for v in vary):
            raise ConfigError("--vary", f"expected KEY=SPEC strings, got {vary!r}")
        put(self, "vary", vary)
        put(self, "space", parse_space(vary))
        check_space(self.base, self.space, self.duration)
        check_objective(self.base, self.objective)
        if self.prune and self.objective.name != "worst_ratio":
            raise ConfigError("--prune", f"is exact for worst_ratio only (a run above the best "
                              f"bounds the worst over the seeds, not a quantile); got "
                              f"--objective {self.objective.name}")
        ends = self.duration if self.duration is not None else self.base.sim.duration
        if ends and ends <= self.objective.transient:
            raise ConfigError("--duration", f"the runs end at {ends:g} s, before the "
                              f"objective's window starts (--transient "
                              f"{self.objective.transient:g} s); give a longer --duration "
                              "or a shorter --transient")

    @property
    def tuning_seeds(self) -> list[int]:
        """The seeds every trial runs: ``base.seed + 0 .. K-1``."""
        return list(range(self.base.seed, self.base.seed + self.seeds))

    @property
    def holdout_seeds(self) -> list[int]:
        """The best trial's held-out seeds: ``base.seed + K .. K+H-1``."""
        first = self.base.seed + self.seeds
        return list(range(first, first + self.holdout))
