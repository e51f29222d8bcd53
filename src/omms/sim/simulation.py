"""The sampled-data closed loop: a control tick every ``dt_control`` with zero-order hold,
the plant advanced in between.

:func:`simulate` returns a :class:`SimulationResult`; it never plots or prints.
Each control step k at ``t_k = k T`` is one tick of omms.kernels.tick (measure,
law, slaves, actuators, one row of the time series) and then the plant over
``[t_k, t_k + T)`` with the command held: the analytic plant (RK4, inside the
compiled loop) or the MuJoCo twin (omms.sim.plants). The law is the built-in the
scenario names or a Python law (omms.sim.laws), in the same loop.

A non-finite state or command, or a singular arm Jacobian, stops the run with a
message in ``result.status``; what was computed up to then is kept. So does a loss of
tracking (:class:`LostWatch`, ``sim.lost_error``, ``sim.lost_time``): the errors
beyond a bound for a stated time, or det J changing sign (the arm passed through its
singularity between two samples).
"""
from __future__ import annotations

import math
import numbers
import time
from typing import Callable, Mapping

import numpy as np

from .. import engine
from ..config import ConfigError, replace_path
from ..kernels.records import COLUMNS, Status
from ..model.kinds import RunStatus
from ..scenario import Scenario, load, parse_override
from . import laws, pack, plants
from .result import SimulationResult

__all__ = ["SimulationResult", "simulate", "as_scenario", "run_steps", "status_message", "lost_tracking",
           "LostWatch", "COLUMNS", "MAX_STEPS"]

_COL = {n: i for i, n in enumerate(COLUMNS)}
#: Longest run accepted, in control steps (the time series takes about 660 bytes a step).
MAX_STEPS = 10_000_000
#: Pieces a run is cut into when progress is reported.
PROGRESS_CHUNKS = 50
#: Longest piece of a slow run (the twin, a Python law, the reference engine) between two
#: checks for a loss of tracking, s of simulated time. The stop's row does not depend on it
#: (the check scans every row); it bounds what is computed past the stop, and each piece
#: costs a call of the loop (its records boxed and unboxed: ~0.1-0.3 ms).
CHECK_EVERY = 10.0
#: Pieces of a compiled run that has a ``stop`` rule (omms tune's pruning): each piece
#: costs about 0.2 ms, and a run that can stop early does at most a piece past its stop.
STOP_PIECES = 24
#: The errors a loss of tracking is judged on: the platform's tracking and posture errors
#: in metres (the angles follow them, and det J's sign watches the posture).
LOST_COLUMNS = ("e1", "e2", "e4", "e5")


def run_steps(scenario: Scenario, duration: float | None = None) -> int:
    """Number of control periods of a run (``duration`` in s, default the scenario's).

    ``duration`` None or 0 means the scenario's ``sim.duration``, and its 0 the path's
    duration (as ``sim.duration = 0`` does in a scenario file). Raises ConfigError for a
    duration that is negative or not finite, a run shorter than one period or longer than
    MAX_STEPS.
    """
    T = scenario.sim.dt_control
    if duration is not None:
        if isinstance(duration, bool) or not isinstance(duration, numbers.Real):
            raise ConfigError("duration", f"expected a number of seconds, got {duration!r}")
        if not math.isfinite(duration) or duration < 0:
            raise ConfigError("duration", f"must be finite and >= 0 (0: the path's duration), "
                              f"got {duration!r}")
    if not duration:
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
        return RunStatus.COMPLETED.value
    if code == Status.SINGULAR:
        return (f"stopped at t = {t:.3f} s: arm Jacobian singular "
                f"(det J = {row[_COL['detJ']]:.2e} m^2)")
    if code == Status.BAD_COMMAND:
        return f"stopped at t = {t:.3f} s: non-finite control command"
    if code == Status.DIVERGED:
        return f"stopped after t = {t:.3f} s: plant state diverged (non-finite)"
    return f"interrupted at t = {t:.3f} s"


class LostWatch:
    """Loss of tracking over the rows of a run as they come (``sim.lost_*``): the one rule
    of :func:`simulate` (on the true errors) and of the control system's master (on the
    errors it measures, omms.system.master).

    Lost: the largest of |e1|, |e2|, |e4|, |e5| above ``lost_error`` (m) at every row for
    ``lost_time`` (s), or det J of another sign than at the start (and not 0). ``feed``
    (rows of a time series) and ``feed_rows`` (the errors and det J themselves) return the
    index of the row at which it is lost, or -1; :attr:`reason` then says why.
    """

    def __init__(self, sim, T: float):
        self.bound = sim.lost_error
        self.need = int(round(sim.lost_time / T))     # rows in a row beyond the bound
        self.T = T
        self.run = 0                                  # rows beyond the bound so far
        self.sign = 0.0                               # det J's sign at the start
        self.reason = ""

    #: Rows scanned at a time: the scan's temporaries stay about 50 kB, whatever the
    #: run's length (the memory estimate of omms.io.outdir counts the time series only).
    BLOCK = 512

    def feed(self, out: np.ndarray, k0: int, k1: int) -> int:
        """Rows ``k0 <= k < k1`` of the time series ``out`` (``out[column, row]``, columns
        as :data:`COLUMNS`: the true e1, e2, e4, e5 and the measured det J)."""
        rows = [_COL[c] for c in LOST_COLUMNS]
        for b0 in range(k0, k1, self.BLOCK):
            b1 = min(k1, b0 + self.BLOCK)
            k = self.feed_rows(out[rows, b0:b1], out[_COL["detJ"], b0:b1], b0)
            if k >= 0:
                return k
        return -1

    def feed_rows(self, errors: np.ndarray, detJ: np.ndarray, k0: int) -> int:
        """Rows ``k0, k0 + 1, ...``: ``errors`` (4, n), e1, e2, e4, e5 in m, and ``detJ``
        (n,), m^2. Returns the index of the row at which tracking is lost, or -1."""
        d = detJ
        k1 = k0 + d.size
        if self.sign == 0.0:
            nz = np.flatnonzero(d)
            if nz.size:
                self.sign = float(np.sign(d[nz[0]]))
        flip = k1
        if self.sign != 0.0:
            f = np.flatnonzero(np.sign(d) == -self.sign)
            if f.size:
                flip = k0 + int(f[0])
        hit, e = k1, None
        if self.bound > 0.0:
            e = np.max(np.abs(errors), axis=0)
            over = e > self.bound
            # The length of the streak beyond the bound at each row, carried over.
            idx = np.arange(over.size)
            last_ok = np.maximum.accumulate(np.where(over, -1, idx))
            run = np.where(last_ok >= 0, idx - last_ok, self.run + idx + 1)
            hits = np.flatnonzero(run > self.need)
            if hits.size:
                hit = k0 + int(hits[0])
            self.run = int(run[-1])
        if flip < k1 and flip <= hit:            # the earlier of the two, in row order
            self.reason = ("the arm passed through its singularity (det J changed sign: "
                           f"{d[flip - k0]:.2e} m^2)")
            return flip
        if hit < k1:
            self.reason = (f"max(|e1|, |e2|, |e4|, |e5|) above sim.lost_error = "
                           f"{self.bound:g} m for {self.need * self.T:g} s (now "
                           f"{e[hit - k0]:.3g} m)")
            return hit
        return -1


def lost_tracking(result: "SimulationResult") -> tuple[int, str]:
    """Where a finished run lost tracking by its scenario's ``sim.lost_*`` rules (row, why),
    or ``(-1, "")``: the check :func:`simulate` makes while it runs, on a whole result."""
    w = LostWatch(result.scenario.sim, result.scenario.sim.dt_control)
    out = np.ascontiguousarray(result.data.T)
    k = w.feed(out, 0, out.shape[1])
    return k, w.reason


def as_scenario(scenario, seed: int | None = None, overrides=()) -> Scenario:
    """A :class:`Scenario` from a Scenario or a built-in name or TOML file, with ``seed``
    and ``overrides`` (as :func:`omms.scenario.load` takes them) applied; ConfigError (one
    line) for anything else."""
    if isinstance(scenario, str):
        scenario = load(scenario, overrides)
    elif isinstance(scenario, Scenario):
        if isinstance(overrides, str):
            overrides = (overrides,)
        items = (overrides.items() if isinstance(overrides, Mapping) else
                 (parse_override(o) if isinstance(o, str) else (None, o) for o in overrides))
        for key, value in items:
            if key is None:
                raise ConfigError("overrides", f"expected 'KEY=VALUE' strings or a mapping, "
                                  f"got {value!r}")
            scenario = replace_path(scenario, key,
                                    list(value) if isinstance(value, tuple) else value)
    else:
        raise ConfigError("scenario", "expected a Scenario, a built-in scenario's name or a "
                          f"TOML file's path, got {type(scenario).__name__} {scenario!r}")
    if seed is not None:
        scenario = replace_path(scenario, "seed", seed)
    return scenario


def simulate(scenario: Scenario | str, progress: Callable[[float], None] | None = None,
             duration: float | None = None, law=None, *,
             stop: Callable[[np.ndarray, int, int], tuple[int, str]] | None = None,
             seed: int | None = None, overrides=()) -> SimulationResult:
    """Run the closed loop of ``scenario`` with the engine it names (``scenario.engine``).

    ``omms.simulate("paper")``, ``omms.simulate("paper", seed=2)``,
    ``omms.simulate("realistic", overrides={"sim.duration": 10.0})`` or
    ``omms.simulate(omms.load("paper"))``.

    Parameters
    ----------
    scenario : Scenario or str
        The scenario, or a built-in's name or a TOML file (omms.scenario.load).
    seed : int, optional
        The run's seed in place of the scenario's.
    overrides : str, iterable of str, or mapping
        Keys to change, as :func:`omms.scenario.load` takes them (``"sim.duration=10"``,
        or ``{"sim.duration": 10.0}``).
    progress : callable, optional
        Called now and then with the fraction of the run done (0..1).
    duration : float, optional
        Overrides ``scenario.sim.duration`` (s); by default the path's duration.
    law : object, optional
        A control law following omms.sim.laws' contract (``reset``, ``step``), in place of
        the scenario's: by default ``controller.law`` if set, else the built-in
        ``controller.kind``.
    stop : callable, optional
        A rule to end the run early, ``stop(out, k0, k1) -> (row, reason)``: called after
        each piece of the run with the time series so far (``out[column, row]``, columns
        as :data:`omms.kernels.records.COLUMNS`) and the piece's rows ``k0 <= row < k1``;
        a ``row >= 0`` ends the run there with the status ``"stopped at t = ... s:
        reason"`` (omms tune stops a trial's run once it cannot beat the best trial).
        ``(-1, "")`` goes on.

    Returns
    -------
    SimulationResult
    """
    wall0 = time.perf_counter()
    scenario = as_scenario(scenario, seed, overrides)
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
    # Pieces: for the progress, and short enough (CHECK_EVERY) that a loss of tracking
    # stops the run soon after it happens. The state carries over: the numbers do not
    # depend on how the run is cut.
    T = scenario.sim.dt_control
    chunks = PROGRESS_CHUNKS if progress is not None else 1
    if plant is not None or slot is not None or scenario.engine != "compiled":
        # A slow loop (the twin, a Python law, the reference engine: about real time or
        # slower) is checked every CHECK_EVERY s, to stop soon after a loss; the compiled
        # loop on the analytic plant finishes a whole path in a fraction of a second, so
        # what it computes past a stop costs less than cutting it (each piece ~0.2 ms).
        chunks = max(chunks, int(np.ceil((n + 1) * T / CHECK_EVERY)))
    elif stop is not None:
        chunks = max(chunks, STOP_PIECES)
    bounds = np.unique(np.linspace(0, n + 1, chunks + 1).astype(np.int64))
    watch = LostWatch(scenario.sim, T)
    code, last, lost = Status.RUNNING, 0, -1
    stopped, why = -1, ""
    # A diverging run overflows before it is caught; the loop reports it by code.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for k0, k1 in zip(bounds[:-1], bounds[1:]):
            x, st, code, last = run_chunk(int(k0), int(k1), x, st, run, out, plant or 0,
                                          slot or 0)
            if scenario.sim.stop_on_lost:
                # The loop's own stop (divergence, a singular J) at that row comes first.
                lost = watch.feed(out, int(k0), last + 1 if code == Status.RUNNING else last)
            if lost < 0 and stop is not None:
                stopped, why = stop(out, int(k0), last + 1 if code == Status.RUNNING else last)
            if lost >= 0 or stopped >= 0:
                last = lost if lost >= 0 else stopped
                if progress is not None:
                    progress(min(1.0, (last + 1) / (n + 1)))
                break
            if progress is not None:
                progress(min(1.0, (last + 1) / (n + 1)))
            if code != Status.RUNNING:
                break
    data = out[:, :last + 1].T
    wall = time.perf_counter() - wall0
    if lost >= 0:
        t = float(data[last, _COL["t"]])
        return SimulationResult(scenario, data, f"lost tracking at t = {t:.3f} s: "
                                f"{watch.reason}", wall, stop_time=t,
                                stop_reason=f"lost tracking: {watch.reason}")
    if stopped >= 0:
        t = float(data[last, _COL["t"]])
        return SimulationResult(scenario, data, f"stopped at t = {t:.3f} s: {why}", wall,
                                stop_time=t, stop_reason=why)
    status = status_message(code, data[last])
    if code == Status.COMPLETED:
        return SimulationResult(scenario, data, status, wall)
    t = float(data[last, _COL["t"]])
    return SimulationResult(scenario, data, status, wall, stop_time=t,
                            stop_reason=status.split(": ", 1)[-1])
