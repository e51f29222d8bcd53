"""Gymnasium environments: the OMMS on the paper's path, one control period per step.

``gymnasium.make("omms/Paper-v0")`` runs the ``paper`` scenario's robot on the
analytic plant, ``"omms/PaperTwin-v0"`` on the MuJoCo twin (``experiment``); both
are registered on ``import omms`` when ``gymnasium`` is installed (the ``gym``
extra). The agent stands where the control law stands: in the loop's law slot
(omms.sim.laws), with the same sensors, actuators, slaves and plant as ``omms run``.

======================  ========  =========================================================
                        shape     content (Type (Unit))
======================  ========  =========================================================
observation             (21,)     float64: the measurement a law gets (omms.sim.laws), then the
                                  reference: q_WC (m, m, rad), dq_WC (m/s, m/s, rad/s),
                                  theta (rad), dtheta (rad/s), q_R (m, m, rad),
                                  V_R (m/s, m/s, rad/s), A_R (m/s^2, m/s^2, rad/s^2); W frame
action                  (6,)      float64: tau1..tau3 (N m), then u1..u3 (V), the order
                                  of a law's command (omms.sim.laws), bounded by the
                                  scenario's actuator limits (or +-15.4 N m and +-100 V
                                  where it sets none); the actuators clip as always
reward                  scalar    ``1 / (1 + d_o + d_p)`` in (0, 1] with
                                  ``d_o = |(e1, e2)| / 1 mm + |e3| / 1 deg`` and
                                  ``d_p = |(e4, e5)| / 1 mm + |e6| / 1 deg``, the errors the
                                  controller measures (Eqs. 19 and 34) after the step: 1 on
                                  the path at the desired posture, 0.5 at 1 mm or 1 deg off
terminated                        the loop stopped (singular Jacobian, non-finite command,
                                  diverged: the observation is then zeros, the reward 0) or
                                  a true tracking error |e1| or |e2| exceeds ``max_error``
                                  (0.05 m)
truncated                         the reference reached the end of the run (the path's
                                  duration, or ``duration``)
info                              ``t`` (s), ``e_meas`` and ``e_true`` (e1..e6, m and rad),
                                  ``status`` (the run's status text)
======================  ========  =========================================================

``reset(seed=s)`` reruns the scenario with seed ``s`` (friction, sensor draws): the
same seed gives the same episode, bit for bit.
"""
from __future__ import annotations

import math

import numpy as np

from . import engine
from .sim import pack, plants
from .model.actuators import joint_torque_limit
from .kernels.records import COLUMNS, Command, Setpoints, Status
from .sim.laws import NAN_LOG
from .scenario import apply_overrides, load
from .sim.simulation import run_steps, status_message

try:
    import gymnasium
    from gymnasium import spaces
except ImportError:  # pragma: no cover - the gym extra
    gymnasium = None

__all__ = ["OMMSEnv", "register"]

_MM, _DEG = 1e-3, math.radians(1.0)
_NAN3 = (math.nan,) * 3


class _ActionSlot:
    """The loop's law slot holding the agent's action for the tick being run."""

    def __init__(self):
        self.cmd = Command((0.0,) * 3, (0.0,) * 3)

    def control(self, t, y, ref, kin, st, ctl):
        return self.cmd, Setpoints(_NAN3, _NAN3, _NAN3, _NAN3), st, NAN_LOG


class OMMSEnv(gymnasium.Env if gymnasium is not None else object):
    """The OMMS tracking a scenario's path; the agent commands the six actuators.

    Parameters
    ----------
    scenario : str
        A built-in scenario or a TOML file; its controller is replaced by the agent.
    overrides : sequence of str
        ``KEY=VALUE`` overrides, as ``omms run --set``.
    duration : float, optional
        Episode length in simulated s (default: the path's duration).
    max_error : float
        m; a true |e1| or |e2| beyond it ends the episode (terminated).
    """

    metadata = {"render_modes": [], "render_fps": 100}

    def __init__(self, scenario: str = "paper", overrides=(), duration: float | None = None,
                 max_error: float = 0.05):
        self.scenario = load(scenario, list(overrides))
        if self.scenario.hierarchy.enabled:
            raise ValueError("hierarchy.enabled: an agent would have to give the slaves "
                             "set-points; use a scenario without the slaves")
        self.duration = duration
        self.max_error = max_error
        act = self.scenario.actuators
        u_max = act.wheel_voltage_limit or 100.0
        tau = tuple(t or joint_torque_limit() for t in act.joint_torque_limit)
        high = np.array(list(tau) + [u_max] * 3)
        self.action_space = spaces.Box(-high, high, dtype=np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(21,), dtype=np.float64)
        self._K = engine.get(self.scenario.engine)
        self._backend = plants.backend(self.scenario.plant)
        self._slot = _ActionSlot()
        self._run_chunk = None

    # -- the loop ---------------------------------------------------------------

    def _observe(self):
        """The measurement and reference at tick ``k`` (pure kernels: nothing advances)."""
        K, run = self._K, self._run
        y = K.tick.observe(self._k, self._x, self._st, run)[0]
        ref = K.tick.reference(run.ref, self._k)
        return y, ref

    def _errors(self, y, ref):
        K, run = self._K, self._run
        m, ctl = run.controller.model, run.controller
        meas = K.endeffector.kinematics(y.q_WC, y.dq_WC, y.theta, y.dtheta, ref.q_R, m.L1,
                                        m.L2, m.L3, ctl.p_P)
        x, rb = self._x, run.plant.robot
        true = K.endeffector.kinematics((x.X_C, x.Y_C, x.Phi_C), (x.dX_C, x.dY_C, x.dPhi_C),
                                        (x.theta1, x.theta2, x.theta3),
                                        (x.dtheta1, x.dtheta2, x.dtheta3), ref.q_R, rb.L1,
                                        rb.L2, rb.L3, run.p_P)
        return (*meas.e_o, *meas.e), (*true.e_o, *true.e)

    def _obs(self, y, ref):
        return np.array((*y.q_WC, *y.dq_WC, *y.theta, *y.dtheta, *ref.q_R, *ref.V_R, *ref.A_R),
                        dtype=np.float64)

    def reset(self, *, seed: int | None = None, options=None):
        super().reset(seed=seed)
        s = self.scenario if seed is None else apply_overrides(self.scenario, [f"seed={seed}"])
        self._n = run_steps(s, self.duration)
        self._run, x, self._st = pack.run_records(s, self._n,
                                                  friction=self._backend.friction_formula)
        self._plant = self._backend.open(s, x)
        self._x = x if self._plant is None else self._plant.state()
        self._run_chunk = engine.loop(s.engine, plant=self._plant is not None, law=True)
        self._out = np.full((len(COLUMNS), self._n + 1), np.nan)
        self._k = 0
        self._status = "running"
        y, ref = self._observe()
        e_meas, e_true = self._errors(y, ref)
        return self._obs(y, ref), {"t": 0.0, "e_meas": e_meas, "e_true": e_true,
                                   "status": self._status}

    def step(self, action):
        if self._run_chunk is None or self._k >= self._n or self._status != "running":
            raise RuntimeError("the episode is over (or not begun): call reset()")
        a = np.asarray(action, dtype=np.float64)
        self._slot.cmd = Command((float(a[3]), float(a[4]), float(a[5])),
                                 (float(a[0]), float(a[1]), float(a[2])))
        k = self._k
        self._x, self._st, code, _ = self._run_chunk(k, k + 1, self._x, self._st, self._run,
                                                     self._out, self._plant or 0, self._slot)
        self._k = k + 1
        info = {"t": self._k * self._run.T}
        if code != Status.RUNNING:
            # The loop stopped at tick k (non-finite command, singular Jacobian, diverged).
            self._status = status_message(code, self._out[:, k])
            nan6 = (math.nan,) * 6
            info.update(e_meas=nan6, e_true=nan6, status=self._status)
            return np.zeros(21), 0.0, True, False, info
        y, ref = self._observe()
        obs = self._obs(y, ref)
        e_meas, e_true = self._errors(y, ref)
        lost = abs(e_true[0]) > self.max_error or abs(e_true[1]) > self.max_error
        terminated = bool(lost or not np.all(np.isfinite(obs)))
        if terminated:
            self._status = "lost tracking" if lost else "non-finite measurement"
        truncated = bool(self._k >= self._n and not terminated)
        info.update(e_meas=e_meas, e_true=e_true, status=self._status)
        return (np.nan_to_num(obs), 0.0 if not np.isfinite(obs).all() else _reward(e_meas),
                terminated, truncated, info)


def _reward(e) -> float:
    """``1 / (1 + d_o + d_p)`` of the errors e1..e6 (module docstring)."""
    d_o = math.hypot(e[0], e[1]) / _MM + abs(e[2]) / _DEG
    d_p = math.hypot(e[3], e[4]) / _MM + abs(e[5]) / _DEG
    return 1.0 / (1.0 + d_o + d_p)


def register() -> None:
    """Register ``omms/Paper-v0`` and ``omms/PaperTwin-v0`` with Gymnasium (if installed)."""
    if gymnasium is None:
        return
    for env_id, scen in (("omms/Paper-v0", "paper"), ("omms/PaperTwin-v0", "experiment")):
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="omms.envs:OMMSEnv",
                               kwargs={"scenario": scen})


# Importing this module is asking for the environments: they are registered then, not by
# ``import omms`` (``gymnasium.make("omms.envs:omms/Paper-v0")`` imports it by itself).
register()
