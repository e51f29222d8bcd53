"""The sampled-data closed loop: a control tick every ``dt_control`` with zero-order hold,
the plant advanced in between.

:func:`simulate` returns a :class:`SimulationResult`; it never plots or prints.
Each control step k at ``t_k = k T`` is one tick of omms.kernels.tick (measure,
law, slaves, actuators, one row of the time series) and then the plant over
``[t_k, t_k + T)`` with the command held: the analytic plant (RK4, inside the
compiled loop) or the MuJoCo twin (omms.plants). The law is the built-in the
scenario names or a Python law (omms.laws), in the same loop.

A non-finite state or command, or a singular arm Jacobian, stops the run with a
message in ``result.status``; what was computed up to then is kept.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import engine, laws, pack, plants
from .config import ConfigError
from .kernels.records import COLUMNS, Status
from .scenario import Scenario

__all__ = ["SimulationResult", "simulate", "run_steps", "status_message", "COLUMNS",
           "MAX_STEPS"]

_COL = {n: i for i, n in enumerate(COLUMNS)}
#: Longest run accepted, in control steps (the time series takes about 660 bytes a step).
MAX_STEPS = 10_000_000
#: Pieces a run is cut into when progress is reported.
PROGRESS_CHUNKS = 50


@dataclass
class SimulationResult:
    """Time series of one closed-loop run.

    Attributes
    ----------
    scenario : Scenario
        The resolved scenario that produced it.
    data : (n, len(COLUMNS)) float array
        One row per control step; see :data:`COLUMNS`. Stored column by column
        (Fortran order), so that ``result["e1"]`` is contiguous.
    status : str
        ``"completed"`` or the reason the run stopped early.
    wall_time : float
        Seconds of wall-clock time the loop took.
    """

    scenario: Scenario
    data: np.ndarray
    status: str = "completed"
    wall_time: float = 0.0
    columns: tuple = field(default=COLUMNS)

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    @property
    def t(self) -> np.ndarray:
        return self.data[:, 0]

    def __getitem__(self, name: str) -> np.ndarray:
        """Column ``name`` of the time series."""
        return self.data[:, _COL[name]]

    def to_csv(self, path) -> None:
        """Write the time series as CSV with a header row (full float precision)."""
        np.savetxt(path, self.data, delimiter=",", header=",".join(self.columns), comments="",
                   fmt="%.17g")


def run_steps(scenario: Scenario, duration: float | None = None) -> int:
    """Number of control periods of a run (``duration`` in s, default the scenario's).

    Raises ConfigError for a run shorter than one period or longer than MAX_STEPS.
    """
    T = scenario.sim.dt_control
    if duration is None:
        duration = scenario.sim.duration or scenario.path_model.duration
    steps = duration / T
    if steps < 0.5:
        raise ConfigError("sim.duration", f"{duration:g} s is shorter than one control period "
                          f"({T:g} s)")
    if steps > MAX_STEPS:
        raise ConfigError("sim.duration", f"{duration:.4g} s at {T:g} s is {steps:.3g} control "
                          f"steps; at most {MAX_STEPS:.0e} (shorten the run or the path, or raise "
                          "the speed)")
    return int(round(steps))


def status_message(code: int, row: np.ndarray) -> str:
    """Human-readable status of a run from its Status code and its last row."""
    t = row[_COL["t"]]
    if code == Status.COMPLETED:
        return "completed"
    if code == Status.SINGULAR:
        return (f"stopped at t = {t:.3f} s: arm Jacobian singular "
                f"(det J = {row[_COL['detJ']]:.2e} m^2)")
    if code == Status.BAD_COMMAND:
        return f"stopped at t = {t:.3f} s: non-finite control command"
    if code == Status.DIVERGED:
        return f"stopped after t = {t:.3f} s: plant state diverged (non-finite)"
    return f"interrupted at t = {t:.3f} s"


def simulate(scenario: Scenario, progress: Callable[[float], None] | None = None,
             duration: float | None = None, law=None) -> SimulationResult:
    """Run the closed loop of ``scenario`` with the engine it names (``scenario.engine``).

    Parameters
    ----------
    scenario : Scenario
    progress : callable, optional
        Called now and then with the fraction of the run done (0..1).
    duration : float, optional
        Overrides ``scenario.sim.duration`` (s); by default the path's duration.
    law : object, optional
        A control law following omms.laws' contract (``reset``, ``step``), in place of
        the scenario's: by default ``controller.law`` if set, else the built-in
        ``controller.kind``.

    Returns
    -------
    SimulationResult
    """
    wall0 = time.perf_counter()
    n = run_steps(scenario, duration)
    backend = plants.backend(scenario.plant)
    run, x, st = pack.run_records(scenario, n, friction=backend.friction_formula)
    if law is None and scenario.controller.law:
        law = laws.load(scenario.controller.law)
    slot = laws.LawSlot(law, scenario, run) if law is not None else None
    plant = backend.open(scenario, x)
    if plant is not None:
        x = plant.state()
    run_chunk = engine.loop(scenario.engine, plant=plant is not None, law=slot is not None)
    # One row per column: each signal contiguous; data is its transpose (a view).
    out = np.full((len(COLUMNS), n + 1), np.nan)
    chunks = PROGRESS_CHUNKS if progress is not None else 1
    bounds = np.linspace(0, n + 1, chunks + 1).astype(np.int64)
    code, last = Status.RUNNING, 0
    # A diverging run overflows before it is caught; the loop reports it by code.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for k0, k1 in zip(bounds[:-1], bounds[1:]):
            x, st, code, last = run_chunk(int(k0), int(k1), x, st, run, out, plant or 0,
                                          slot or 0)
            if progress is not None:
                progress(min(1.0, k1 / (n + 1)))
            if code != Status.RUNNING:
                break
    data = out[:, :last + 1].T
    return SimulationResult(scenario, data, status_message(code, data[last]),
                            time.perf_counter() - wall0)
