"""Run the closed loop on the MuJoCo twin (``plant = "mujoco"``).

The same controller step, sensor models, actuator limits and time-series rows
as the analytic loop (their compiled versions from :mod:`omms.engine`); only the
plant differs. Every control period the controller's command is held, and the
twin is stepped ``dt_control / timestep`` times. The arm disturbance
``tau_1d(t)`` of the scenario acts on the arm joints. The wheel friction is not
a formula here: it comes from the contacts, so the time series' ``fd`` columns
are zero, and "disturbance known" mode can pass on only ``tau_1d``.

With ``hierarchy.enabled`` the slaves (omms.hierarchy) run between the master's
ticks, every ``dt_control / slave_steps`` s, reading the twin's state.
"""
from __future__ import annotations

import math
import time

import numpy as np

from .. import controllers, engine, plant
from ..actuators import pack_actuators
from ..config import ConfigError
from ..endeffector import target_point_local
from ..loop import COLUMNS, COMPLETED, DIVERGED, SINGULAR, BAD_COMMAND, status_message
from ..path import Path
from ..sensors import sensor_setup, touch_setup
from ..hierarchy import HS_SIZE, pack_hierarchy
from .model import ARM_JOINTS, WHEEL_JOINTS, build_mjcf

__all__ = ["TwinPlant", "simulate_twin"]


class TwinPlant:
    """The MuJoCo model and data of a scenario's robot, read in omms's state layout."""

    def __init__(self, scenario, x0: np.ndarray):
        import mujoco
        self._mj = mujoco
        act = scenario.actuators
        lim_u = act.wheel_voltage_limit or 1e6
        lim_t = max(act.joint_torque_limit) or 1e6
        xml = build_mjcf(scenario.robot, scenario.twin, start=tuple(x0[0:3]),
                         theta0=tuple(x0[3:6]),
                         theta_d=tuple(np.radians(scenario.controller.gains.theta_d_deg)),
                         voltage_limit=lim_u, joint_torque_limit=lim_t)
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, 0)
        m = self.model
        self._arm_q = [m.jnt_qposadr[m.joint(j).id] for j in ARM_JOINTS]
        self._arm_v = [m.jnt_dofadr[m.joint(j).id] for j in ARM_JOINTS]
        self._wheel_q = [m.jnt_qposadr[m.joint(j).id] for j in WHEEL_JOINTS]
        self._yaw = float(x0[2])
        self._reaction = scenario.twin.motor_reaction
        self._platform = m.body("platform").id
        mujoco.mj_forward(self.model, self.data)

    def state(self) -> np.ndarray:
        """Plant state ``x`` (omms.plant layout) of the twin now."""
        q, v = self.data.qpos, self.data.qvel
        w, qx, qy, qz = q[3], q[4], q[5], q[6]
        yaw = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        # Keep the heading continuous across +-pi, as the analytic plant's is.
        self._yaw += (yaw - self._yaw + math.pi) % (2.0 * math.pi) - math.pi
        R = self.data.body("platform").xmat.reshape(3, 3)
        wz = float(R[2] @ v[3:6])          # body angular velocity -> world z
        x = np.zeros(plant.NX)
        x[0], x[1], x[2] = q[0], q[1], self._yaw
        x[6], x[7], x[8] = v[0], v[1], wz
        for i in range(3):
            x[3 + i] = q[self._arm_q[i]]
            x[9 + i] = v[self._arm_v[i]]
            x[12 + i] = q[self._wheel_q[i]]
        return x

    def _command(self, cmd):
        self.data.ctrl[:] = cmd
        if not self._reaction:
            # Joint 1's motor torque acts on link 1 and, by reaction, -tau1 on the platform
            # about the vertical; this cancels the platform's share.
            self.data.xfrc_applied[self._platform, 5] = self.data.ctrl[3]

    def advance(self, cmd: np.ndarray, t: float, T: float, p: np.ndarray, slave=None,
                stride: int = 1) -> bool:
        """Hold ``cmd`` (V, N m) for ``T`` seconds from time ``t``, with the arm disturbance.

        ``slave(j)``, if given, is called every ``stride`` MuJoCo steps (from the second
        slave period on) and returns the command for the next ones.
        Returns False if MuJoCo found the accelerations non-finite (it then resets
        its state by itself, so the run must stop here).
        """
        m, d = self.model, self.data
        self._command(cmd)
        h = m.opt.timestep
        bad = self._mj.mjtWarning.mjWARN_BADQACC
        before = d.warning[bad].number
        for j in range(int(round(T / h))):
            if slave is not None and j > 0 and j % stride == 0:
                self._command(slave(j // stride))
            taud = plant.arm_disturbance(t + j * h, p)
            for i in range(3):
                d.qfrc_applied[self._arm_v[i]] = -taud[i]
            self._mj.mj_step(m, d)
            if d.warning[bad].number > before:
                return False
        return True


def simulate_twin(scenario, progress=None, duration=None):
    """Closed loop of ``scenario`` on the twin; returns an omms.simulation.SimulationResult."""
    from ..simulation import SimulationResult, initial_plant_state, run_steps
    wall0 = time.perf_counter()
    k_ = engine.get(scenario.engine).__dict__      # compiled (or reference) kernels
    ctrl, sens, act_mod = k_["controllers"], k_["hardware_measurement"], k_["saturate"]
    ideal, write_row, plant_k = k_["ideal_measurement"], k_["write_row"], k_["plant"]
    touch_fix = k_["touch_correction"]
    setpoints, slave_step = k_["slave_setpoints"], k_["slave_step"]
    T = scenario.sim.dt_control
    n = run_steps(scenario, duration)
    tk = np.arange(n + 1) * T
    ref = Path(scenario.path).reference(tk)
    p = plant.pack_params(scenario.robot, scenario.disturbance)
    mp = plant.pack_params(scenario.model_robot)
    gains = controllers.pack_gains(scenario.controller.gains, scenario.controller.pid)
    opts = controllers.pack_options(scenario.controller)
    act = pack_actuators(scenario.actuators)
    x = initial_plant_state(scenario)
    twin = TwinPlant(scenario, x)
    xc = controllers.initial_state()
    rng_s = np.random.default_rng([scenario.seed, 1])
    sp, xs = sensor_setup(scenario.sensors, x, T, rng_s)
    tt, tn, tsp = touch_setup(scenario.sensors, Path(scenario.path), n + 1, rng_s)
    touch = scenario.sensors.tracking == "touch"
    hardware = scenario.sensors.mode == "hardware"
    pP = target_point_local(gains[controllers.G_THD], p[plant.P_L1], p[plant.P_L2], p[plant.P_L3])
    known = opts[controllers.O_DIST] == controllers.D_KNOWN
    out = np.full((n + 1, len(COLUMNS)), np.nan)
    held = np.zeros(6)
    last = np.zeros(12)
    d_known = np.zeros(6)
    fd = np.zeros(3)
    code, k_last = COMPLETED, n
    slaves = scenario.hierarchy.enabled
    hp = pack_hierarchy(scenario.hierarchy, scenario.model_robot, scenario.controller_theta_d)
    hs = np.zeros(HS_SIZE)
    ns = scenario.hierarchy.slave_steps if slaves else 1
    steps = int(round(T / twin.model.opt.timestep))
    if slaves and steps % ns:
        raise ConfigError("hierarchy.slave_steps", f"must divide the {steps} MuJoCo steps of a "
                          "control period")
    stride, hs_dt = steps // ns, T / ns
    sv = np.zeros(12)
    cmd_ff = np.zeros(6)
    pid = opts[controllers.O_KIND] == controllers.K_PID
    every = max(1, n // 50)
    i_detj = controllers.LOG_NAMES.index("detJ")

    def slave(j, phi_hat):
        cj = slave_step(cmd_ff, sv, j * hs_dt, twin.state(), hs, hp, xs, sp, hardware, hs_dt,
                        phi_hat, mp[plant.P_L], mp[plant.P_R])
        act_mod(cj, act, last[6:12])
        last[0:6] += cj / ns   # the observer sees the slaves' mean, as in omms.loop
        return cj

    for k in range(n + 1):
        t = tk[k]
        x = twin.state()
        y = sens(x, xs, sp, mp[plant.P_L], mp[plant.P_R]) if hardware else ideal(x)
        if touch:
            touch_fix(y, x, xs, tt, tn[k], tsp, p[plant.P_L1], p[plant.P_L2], p[plant.P_L3],
                      mp[plant.P_L1], mp[plant.P_L2], mp[plant.P_L3])
        taud = plant_k.arm_disturbance(t, p)
        if known:
            d_known[0:3] = taud
        cmd, xc_new, log = ctrl.paper_step(y, ref[k], d_known, last, xc, mp, gains, opts, T)
        xc[:] = xc_new
        if slaves:
            setpoints(sv, y, log, pid)
            cmd_ff[:] = cmd
            cmd = slave_step(cmd_ff, sv, 0.0, x, hs, hp, xs, sp, hardware, hs_dt, y[2],
                             mp[plant.P_L], mp[plant.P_R])
        if act[4] > 0.5:
            cmd, held = held, cmd.copy()
        last[6:12] = 0.0
        nsat = act_mod(cmd, act, last[6:12])
        last[0:6] = cmd
        write_row(out[k], t, ref[k], x, log, cmd, fd, taud, nsat, not hardware, p, pP)
        if abs(log[i_detj]) <= controllers.DET_J_MIN:
            code, k_last = SINGULAR, k
            break
        if not np.all(np.isfinite(cmd)):
            code, k_last = BAD_COMMAND, k
            break
        if k == n:
            break
        if slaves:
            last[0:6] = cmd / ns
        step_slaves = (lambda j, phi=y[2]: slave(j, phi)) if slaves else None
        if not twin.advance(cmd, t, T, p, step_slaves, stride) or \
                not np.all(np.isfinite(twin.data.qpos)):
            code, k_last = DIVERGED, k
            break
        if progress is not None and k % every == 0:
            progress(k / n)
    if progress is not None:
        progress(1.0)
    return SimulationResult(scenario, out[:k_last + 1], status_message(code, out[k_last]),
                            time.perf_counter() - wall0)
