"""The sampled-data closed loop: controller every ``dt_control`` with zero-order hold,
the continuous plant integrated by fixed-step RK4 in between.

:func:`simulate` returns a :class:`SimulationResult`; it never plots or prints.
Each control step k at ``t_k = k T``:

1. the sensor model turns the true state into the measurement ``y_k``
   (the core uses the ideal sensor: ``y_k = x(t_k)``);
2. the controller computes the command from ``y_k``, the reference and, only
   in "disturbance known" mode, the true disturbance at ``t_k``;
3. the plant is integrated over ``[t_k, t_k + T)`` with the command and the
   friction sample of period k held.

A non-finite state or a singular arm Jacobian stops the run with a message in
``result.status``; what was computed up to then is kept.  The loop itself is
:func:`omms.loop.run_chunk`, run by the engine the scenario names.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import controllers, engine, loop, plant
from .actuators import pack_actuators
from .hierarchy import HS_SIZE, pack_hierarchy
from .sensors import sensor_setup, touch_setup
from .disturbance import draw_friction_samples
from .endeffector import platform_pose_for
from .loop import COLUMNS
from .path import Path
from .config import ConfigError
from .scenario import Scenario

__all__ = ["SimulationResult", "simulate", "initial_plant_state", "COLUMNS"]

_COL = {n: i for i, n in enumerate(COLUMNS)}
#: Longest run accepted, in control steps (the time series takes about 600 bytes a step).
MAX_STEPS = 10_000_000


@dataclass
class SimulationResult:
    """Time series of one closed-loop run.

    Attributes
    ----------
    scenario : Scenario
        The resolved scenario that produced it.
    data : (n, len(COLUMNS)) float array
        One row per control step; see :data:`COLUMNS`.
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


def initial_plant_state(scenario: Scenario) -> np.ndarray:
    """Plant state at t = 0 from Table 2: the end-effector pose, the joint angles, at rest."""
    a = scenario.robot.arm
    ini = scenario.initial
    th = scenario.theta0
    qE = np.array([ini.X_E, ini.Y_E, math.radians(ini.Phi_E_deg)])
    x = np.zeros(plant.NX)
    x[0:3] = platform_pose_for(qE, th, a.L1, a.L2, a.L3)
    x[3:6] = th
    return x


def run_steps(scenario: Scenario, duration: float | None = None) -> int:
    """Number of control periods of a run (``duration`` in s, default the scenario's).

    Raises ConfigError for a run shorter than one period or longer than MAX_STEPS.
    """
    T = scenario.sim.dt_control
    if duration is None:
        duration = scenario.sim.duration or Path(scenario.path).duration
    steps = duration / T
    if steps < 0.5:
        raise ConfigError("sim.duration", f"{duration:g} s is shorter than one control period "
                          f"({T:g} s)")
    if steps > MAX_STEPS:
        raise ConfigError("sim.duration", f"{duration:.4g} s at {T:g} s is {steps:.3g} control "
                          f"steps; at most {MAX_STEPS:.0e} (shorten the run or the path, or raise "
                          "the speed)")
    return int(round(steps))


def simulate(scenario: Scenario, progress: Callable[[float], None] | None = None,
             duration: float | None = None) -> SimulationResult:
    """Run the closed loop of ``scenario`` with the engine it names (``scenario.engine``).

    Parameters
    ----------
    scenario : Scenario
    progress : callable, optional
        Called now and then with the fraction of the run done (0..1).
    duration : float, optional
        Overrides ``scenario.sim.duration`` (s); by default the path's duration.

    Returns
    -------
    SimulationResult
    """
    if scenario.plant == "mujoco":
        from .twin.run import simulate_twin
        return simulate_twin(scenario, progress=progress, duration=duration)
    wall0 = time.perf_counter()
    run = engine.get(scenario.engine).run_chunk
    T = scenario.sim.dt_control
    nsub = scenario.sim.substeps
    path = Path(scenario.path)
    n = run_steps(scenario, duration)
    tk = np.arange(n + 1) * T
    ref = path.reference(tk)
    rng = np.random.default_rng(scenario.seed)
    samples = draw_friction_samples(scenario.disturbance, n + 1, rng, T)

    p = plant.pack_params(scenario.robot, scenario.disturbance)
    mp = plant.pack_params(scenario.model_robot)
    gains = controllers.pack_gains(scenario.controller.gains, scenario.controller.pid)
    opts = controllers.pack_options(scenario.controller)
    act = pack_actuators(scenario.actuators)
    held = np.zeros(6)
    last = np.zeros(12)

    x = initial_plant_state(scenario)
    xc = controllers.initial_state()
    # The sensors draw from a stream of their own, so that they leave the disturbance draws alone.
    rng_s = np.random.default_rng([scenario.seed, 1])
    sp, xs = sensor_setup(scenario.sensors, x, T, rng_s)
    tt, tn, tsp = touch_setup(scenario.sensors, path, n + 1, rng_s)
    hp = pack_hierarchy(scenario.hierarchy, scenario.model_robot, scenario.controller_theta_d)
    hs = np.zeros(HS_SIZE)
    out = np.full((n + 1, len(COLUMNS)), np.nan)
    status = np.zeros(2)  # [code, index of the last row written]
    chunks = 50 if progress is not None else 1
    bounds = np.linspace(0, n + 1, chunks + 1).astype(np.int64)
    # A diverging run overflows before it is caught; the loop reports it by code.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for k0, k1 in zip(bounds[:-1], bounds[1:]):
            run(int(k0), int(k1), n, x, xc, held, last, xs, hs, out, status, tk, ref, samples, p,
                mp, gains, opts, act, sp, hp, T, nsub, tt, tn, tsp)
            if progress is not None:
                progress(min(1.0, k1 / (n + 1)))
            if status[0] != loop.RUNNING:
                break
    last = int(status[1])
    msg = loop.status_message(int(status[0]), out[last])
    return SimulationResult(scenario, out[:last + 1], msg, time.perf_counter() - wall0)
