"""The MuJoCo twin as the plant of the one sampled-data loop (``plant = "mujoco"``).

:class:`TwinPlant` stands in the loop's ``plant`` slot (omms.engine): the same
control tick as on the analytic plant (compiled, with the compiled engine) runs
at every sample, and :meth:`TwinPlant.advance` steps MuJoCo over the period in
its place. With the slaves on (``hierarchy.enabled``) they run between the
master's ticks, every ``dt_control / slave_steps`` s, reading the twin's state,
through the same kernel as on the analytic plant (omms.kernels.slaves.substep).

The arm disturbance ``tau_1d(t)`` of the scenario acts on the arm joints. The
wheel friction is not a formula here: it comes from the contacts, so the time
series' ``fd`` columns are zero, and "disturbance known" mode can pass on only
``tau_1d`` (omms.sim.pack.run_records with ``friction=False``).
"""
from __future__ import annotations

import math

import numpy as np

from .. import engine
from ..kernels.plant import arm_disturbance
from ..kernels.records import LoopState, State, Status
from .model import ARM_JOINTS, WHEEL_JOINTS, build_mjcf
from .runtime import import_mujoco

__all__ = ["TwinPlant"]


class TwinPlant:
    """The MuJoCo model and data of a scenario's robot, read as a State.

    Parameters
    ----------
    scenario : omms.scenario.Scenario
    x0 : State
        The initial state (the model's keyframe is built from it).
    """

    def __init__(self, scenario, x0: State):
        mujoco = import_mujoco("plant", "the MuJoCo twin (plant = 'mujoco')")
        self._mj = mujoco
        self._K = engine.get(scenario.engine)
        act = scenario.actuators
        lim_u = act.wheel_voltage_limit or 1e6
        lim_t = max(act.joint_torque_limit) or 1e6
        xml = build_mjcf(scenario.robot, scenario.twin, start=(x0.X_C, x0.Y_C, x0.Phi_C),
                         theta0=(x0.theta1, x0.theta2, x0.theta3),
                         theta_d=tuple(np.radians(scenario.controller.gains.theta_d_deg)),
                         voltage_limit=lim_u, joint_torque_limit=lim_t)
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, 0)
        m = self.model
        self._arm_q = [m.jnt_qposadr[m.joint(j).id] for j in ARM_JOINTS]
        self._arm_v = [m.jnt_dofadr[m.joint(j).id] for j in ARM_JOINTS]
        self._wheel_q = [m.jnt_qposadr[m.joint(j).id] for j in WHEEL_JOINTS]
        self._yaw = float(x0.Phi_C)
        self._reaction = scenario.twin.motor_reaction
        self._platform = m.body("platform").id
        T = scenario.sim.dt_control
        self._steps = int(round(T / m.opt.timestep))
        # (the scenario's own check: slave_steps divides the period's MuJoCo steps)
        ns = scenario.hierarchy.slave_steps if scenario.hierarchy.enabled else 1
        self._stride = self._steps // ns
        mujoco.mj_forward(self.model, self.data)
        # Views into MuJoCo's buffers, looked up once: the loop reads them every step.
        d = self.data
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self._qfrc, self._xfrc = d.qfrc_applied, d.xfrc_applied
        self._xmat = d.body("platform").xmat

    def state(self) -> State:
        """The twin's state now, laid out as the analytic plant's (omms.kernels.records.State)."""
        q, v, R = self._qpos.tolist(), self._qvel.tolist(), self._xmat.tolist()
        w, qx, qy, qz = q[3], q[4], q[5], q[6]
        yaw = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        # Keep the heading continuous across +-pi, as the analytic plant's is.
        self._yaw += (yaw - self._yaw + math.pi) % (2.0 * math.pi) - math.pi
        wz = R[6] * v[3] + R[7] * v[4] + R[8] * v[5]   # body angular velocity -> world z
        a, av, wq = self._arm_q, self._arm_v, self._wheel_q
        return State(q[0], q[1], self._yaw, q[a[0]], q[a[1]], q[a[2]], v[0], v[1], wz,
                     v[av[0]], v[av[1]], v[av[2]], q[wq[0]], q[wq[1]], q[wq[2]])

    def _command(self, cmd) -> None:
        self._ctrl[:] = (*cmd.u, *cmd.tau)
        if not self._reaction:
            # Joint 1's motor torque acts on link 1 and, by reaction, -tau1 on the platform
            # about the vertical; this cancels the platform's share.
            self._xfrc[self._platform, 5] = self._ctrl[3]

    def hold(self, cmd, t: float, first: int, steps: int, dist) -> bool:
        """Hold the Command ``cmd`` for ``steps`` MuJoCo steps, the arm disturbance acting.

        The steps are numbers ``first .. first + steps - 1`` from time ``t`` (s): step i
        starts at ``t + i h``. ``dist`` is the run's Disturbance record. Returns False if
        MuJoCo found the accelerations non-finite (it then resets its state and warns; later
        steps cannot bring the run back, so one look at the end is enough).
        """
        m, d = self.model, self.data
        h, qfrc, step = m.opt.timestep, self._qfrc, self._mj.mj_step
        d0, d1, d2 = self._arm_v
        warning = d.warning[self._mj.mjtWarning.mjWARN_BADQACC]
        before = warning.number
        self._command(cmd)
        for i in range(first, first + steps):
            # The kernel run as Python: cheaper here than a call into compiled code.
            taud = arm_disturbance(t + i * h, dist)
            qfrc[d0], qfrc[d1], qfrc[d2] = -taud[0], -taud[1], -taud[2]
            step(m, d)
        return warning.number == before

    def finite(self) -> bool:
        """Whether the twin's positions are all finite."""
        return bool(np.all(np.isfinite(self._qpos)))

    def advance(self, k: int, x: State, cmd, st: LoopState, run):
        """The twin over period ``k`` with ``cmd`` held (and the slaves between): the loop's
        ``plant`` slot, as omms.kernels.loop.advance. Returns ``(State, LoopState, Status)``.

        DIVERGED if MuJoCo found the accelerations non-finite (it then resets its state
        by itself) or the positions turned non-finite.
        """
        substep = self._K.slaves.substep
        t, sv, dist = run.tk[k], run.servo, run.plant.disturbance
        ns = sv.slaves.steps if sv.slaves.on else 1
        servo, applied = st.servo, st.applied
        stride = self._stride
        for j in range(ns):
            if j > 0:
                x = self.state()
            cj, servo, applied = substep(j, x, cmd, servo, applied, sv)
            if not self.hold(cj, t, j * stride, stride, dist):
                return x, LoopState(st.law, st.sensors, servo, st.held, applied), \
                    Status.DIVERGED
        st = LoopState(st.law, st.sensors, servo, st.held,
                       self._K.slaves.mean_applied(applied, sv))
        if not self.finite():
            return x, st, Status.DIVERGED
        return self.state(), st, Status.RUNNING
