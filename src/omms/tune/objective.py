"""What a trial minimises: the bounds, J per run, the objective over the seeds, the lower bound.

Per run, with the true tracking errors e1..e6 after ``transient`` (10 s, as Section
5.2 judges them) and the bounds X_i of :data:`omms.sim.experiment.PAPER_BOUNDS`::

    J_run = max_i max_{t >= transient} |e_i(t)| / X_i      (i over --bounds, default all)
            + saturation_weight * (fraction of control steps with an actuator clipped)
            + chattering_weight * (chattering index, 1/s)

(:func:`run_value`). Over the K seeds (:func:`aggregate`): ``worst_ratio``, the largest
J_run, or ``quantile_ratio``, its :data:`QUANTILE` quantile. A run that stopped early,
failed or gave a non-finite error scores :data:`FAILURE`, and J above it is clipped to it.
:func:`lower_bound` is what a trial's worst_ratio is at least from the runs it has so far
(pruning).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..analysis import TRANSIENT
from ..config import ConfigError
from ..model.kinds import Plant, RunStatus
from ..scenario import Scenario
from ..sim.experiment import PAPER_BOUNDS

__all__ = ["FAILURE", "OBJECTIVES", "QUANTILE", "BOUNDS", "JOINT_BOUNDS", "BOUNDS_OF_E",
           "Objective", "run_value", "aggregate", "lower_bound", "failures", "evaluation",
           "check_objective"]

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
        other three bounds) can be added for a scenario on the MuJoCo twin. Keyword-only.
    """

    name: str = "worst_ratio"
    saturation_weight: float = 0.5
    chattering_weight: float = 0.05
    transient: float = TRANSIENT
    bounds: tuple = field(default=BOUNDS_OF_E, kw_only=True)

    def __post_init__(self):
        if self.name not in OBJECTIVES:
            raise ConfigError("--objective", f"must be one of {', '.join(OBJECTIVES)} "
                              f"(got {self.name!r})")
        for flag, v in (("--saturation-weight", self.saturation_weight),
                        ("--chattering-weight", self.chattering_weight)):
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(flag, f"must be a finite number >= 0 (got {v:g})")
        if not (math.isfinite(self.transient) and self.transient >= 0):
            raise ConfigError("--transient", f"must be a finite time >= 0 s "
                              f"(got {self.transient:g})")
        names = [b[0] for b in BOUNDS + JOINT_BOUNDS]
        bad = [b for b in self.bounds if b not in names]
        if bad or not self.bounds or len(set(self.bounds)) != len(self.bounds):
            raise ConfigError("--bounds", f"must name some of {', '.join(names)}, each once "
                              f"(got {','.join(self.bounds) or 'none'})")
        object.__setattr__(self, "bounds", tuple(sorted(self.bounds, key=names.index)))


def check_objective(base: Scenario, objective: Objective) -> None:
    """Refuse an objective that ``base`` cannot be judged by (ConfigError): a chattering
    penalty needs an actuator limit to count full swings against; a joint-angle bound, a
    plant other than the analytic one to judge against it."""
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


def run_value(row: dict, objective: Objective) -> float:
    """J_run of one run's row (:data:`FAILURE` for a failed or early-stopped run)."""
    if row.get("status") != RunStatus.COMPLETED:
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


def failures(rows: list[dict]) -> list[str]:
    """Up to three distinct ``seed N: why`` of the runs in ``rows``."""
    return sorted({f"seed {r['seed']}: {r.get('reason') or r.get('status')}"
                   for r in rows})[:3]


def evaluation(rows: list[dict], objective: Objective) -> dict:
    """The objective of a set of runs and what it is made of (worst over the runs), as a
    trial's user attributes and validation.json hold it: ``objective``, ``seeds``,
    ``values`` (J_run per seed), ``ratios``, ``saturation``, ``chattering``,
    ``failed_runs``, ``failures``."""
    rows = sorted(rows, key=lambda r: r["seed"])
    values = [run_value(r, objective) for r in rows]
    ok = [r for r in rows if r.get("status") == RunStatus.COMPLETED]

    def worst(key):
        xs = [r[key] for r in ok if isinstance(r.get(key), (int, float))]
        return float(max(xs)) if xs else None
    return {"objective": aggregate(values, objective),
            "seeds": [int(r["seed"]) for r in rows], "values": values,
            "ratios": {b[0]: worst(f"{b[0]}_ratio") for b in BOUNDS + JOINT_BOUNDS
                       if b[0] in BOUNDS_OF_E or any(f"{b[0]}_ratio" in r for r in ok)},
            "saturation": worst("saturation"), "chattering": worst("chattering"),
            "failed_runs": len(rows) - len(ok),
            "failures": failures([r for r in rows if r.get("status") != RunStatus.COMPLETED])}
