"""The odometry against the truth over a run: how far the controller's dead reckoning drifts.

:func:`track` runs a scenario's closed loop (either plant, the built-in law) one control
step at a time and keeps, at every tick, the true platform pose, the true wheel angles
and the pose the controller's sensor layer holds (omms.kernels.sensing: odometry, or
odometry corrected by the touch sensor). It also dead-reckons the true wheel angles itself
(Eq. 7 with the controller's ``L`` and ``r``, from the true start pose, without the
encoders' counts and without the touch sensor): the odometry's own drift even on a run
whose controller corrects it. Used by tests/test_slip.py and docs/model.md ("Wheel slip")
to compare the analytic plant's slipping wheels (omms.model.wheels) with the MuJoCo twin's.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.kinds import RunStatus
from .. import engine
from . import pack, plants
from ..config import ConfigError
from ..kernels.estimation import odometry_step
from ..kernels.records import COLUMNS, Status
from .simulation import run_steps

__all__ = ["OdometryTrack", "track"]


@dataclass(frozen=True)
class OdometryTrack:
    """One run's poses at its ticks, SI, in W.

    Attributes
    ----------
    t : (n,) array
        Tick times, s.
    true : (n, 3) array
        The true platform pose ``X_C, Y_C, Phi_C`` (m, m, rad).
    estimate : (n, 3) array
        The controller's pose at the same ticks (its sensor layer's ``q_WC``).
    dead_reckoned : (n, 3) array
        Eq. 7 integrated over the true wheel angles with the controller's ``L, r``, from
        the true start pose.
    wheels : (n, 3) array
        The true wheel angles, rad.
    status : str
        ``"completed"``, or why the run stopped first.
    """

    t: np.ndarray
    true: np.ndarray
    estimate: np.ndarray
    dead_reckoned: np.ndarray
    wheels: np.ndarray
    status: str

    def drift(self, which: str = "estimate") -> tuple[np.ndarray, np.ndarray]:
        """``(position, heading)``: how far the pose ``which`` (``"estimate"`` or
        ``"dead_reckoned"``) has moved from the truth since t = 0, m and rad, (n,) each.

        The error at t = 0 (a start placement error, omms.sensors.calibration) is taken
        off, vectorially: what remains is what the run added.
        """
        est = getattr(self, which)
        err = est - self.true
        err = err - err[0]
        return np.hypot(err[:, 0], err[:, 1]), err[:, 2]


def track(scenario, duration: float | None = None) -> OdometryTrack:
    """Run ``scenario`` (hardware sensors) for ``duration`` s (default: the path's) and
    keep its poses at every tick (:class:`OdometryTrack`).

    One call of the loop per control step, so a compiled run on the analytic plant takes
    about 0.2 ms a step more than :func:`omms.simulate`; the twin is as slow as ever (1-3 s
    per simulated second).
    """
    if scenario.sensors.mode != "hardware":
        raise ConfigError("sensors.mode", "the odometry exists with hardware sensors only "
                          "(ideal sensors give the controller the true pose)")
    n = run_steps(scenario, duration)
    backend = plants.backend(scenario.plant)
    run, x, st = pack.run_records(scenario, n, friction=backend.friction_formula)
    plant = backend.open(scenario, x)
    if plant is not None:
        x = plant.state()
    run_chunk = engine.loop(scenario.engine, plant=plant is not None)
    out = np.full((len(COLUMNS), n + 1), np.nan)
    true = np.empty((n + 1, 3))
    est = np.empty((n + 1, 3))
    wheel = np.empty((n + 1, 3))
    code, last = Status.RUNNING, -1
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for k in range(n + 1):
            x_k = x
            x, st, code, _ = run_chunk(k, k + 1, x, st, run, out, plant or 0, 0)
            # The tick measured x_k: the sensor layer's pose now belongs to it.
            true[k] = (x_k.X_C, x_k.Y_C, x_k.Phi_C)
            wheel[k] = (x_k.wheel1, x_k.wheel2, x_k.wheel3)
            est[k] = st.sensors.q_WC
            last = k
            if code != Status.RUNNING:
                break
    m = last + 1
    model = run.controller.model
    dead = np.empty((m, 3))
    q = tuple(float(v) for v in true[0])
    dead[0] = q
    for k in range(1, m):
        q = odometry_step(q, tuple(float(v) for v in wheel[k] - wheel[k - 1]), model.L,
                          model.r)
        dead[k] = q
    status = (RunStatus.COMPLETED.value if code in (Status.RUNNING, Status.COMPLETED)
              else Status(code).name)
    return OdometryTrack(run.tk[:m].copy(), true[:m], est[:m], dead, wheel[:m],
                         status.lower())
