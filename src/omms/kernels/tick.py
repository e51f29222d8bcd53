"""One control tick of the sampled-data loop, whatever the plant and whatever the law.

At tick ``k`` (time ``t_k = k T``), from the true plant state ``x``:

1. the sensor layer turns ``x`` into the measurement (omms.kernels.sensing), to
   which the actuator layer adds what acted over the last period and, only in the
   paper's "disturbance known" mode, the true disturbance (:func:`observe`,
   :func:`measurement`);
2. the law computes the command (and the slaves' set-points) from the
   measurement and the reference: a built-in (omms.kernels.laws.dispatch.control)
   or, through the same slot, a user's Python law (omms.engine) (:func:`decide`);
3. the slaves take the command as feed-forward (Section 4.4), the one-sample
   delay and the actuator limits apply;
4. one row of the time series is written (omms.kernels.records.COLUMNS);
5. the run stops if the arm's Jacobian is singular or the command not finite,
   and completes at the last sample (:func:`status`).

The plant is then advanced over the period by omms.kernels.loop.advance (the
analytic plant) or by the plant object in the same slot (the MuJoCo twin).

The master of the control system (omms.system.master) runs the same tick from what
comes over its links: :func:`master_tick` is steps 1-2 and 5 from the sensors'
Readings and what the slaves report applied, through the same :func:`measurement`,
:func:`decide` and :func:`status` (steps 3 and 4 are the slaves' and the log's).
"""
from __future__ import annotations

import math

from . import kernel
from .actuators import saturate
from .endeffector import kinematics
from .laws.dispatch import control
from .laws.kinematic import DET_J_MIN
from .linalg3 import row3
from .plant import arm_disturbance, disturbance_vector
from .platform import wheel_directions, wheel_speeds
from .records import ActuationRow, Applied, DisturbanceMode, LoopState, Measurement, MeasuredRow, Reference, Status, TruthRow
from .sensing import measure, process
from .slaves import begin

__all__ = ["reference", "measurement", "observe", "decide", "actuate", "write_row", "status",
           "master_tick", "tick"]


@kernel(inline=True)
def reference(ref, k: int):
    """The Reference at sample ``k`` of the run's reference table ``ref`` ((n + 1, 9), W)."""
    return Reference(row3(ref, k, 0), row3(ref, k, 3), row3(ref, k, 6))


@kernel(inline=True)
def measurement(sensed, applied, taud, fd, known: bool):
    """The Measurement the law is given: the sensors' ``sensed`` (posture, its rate, the
    joints' angles and rates: omms.kernels.sensing.process), the Applied ``applied`` (what
    acted over the last period) and, only when ``known`` (the paper's simulation), the true
    arm and friction disturbances ``taud``, ``fd`` (N m; N, N, N m); NaN otherwise."""
    nan3 = (math.nan, math.nan, math.nan)
    return Measurement(sensed[0], sensed[1], sensed[2], sensed[3], applied.u, applied.tau,
                       applied.clipped, taud if known else nan3, fd if known else nan3)


@kernel(inline=True)
def observe(k: int, x, st, run):
    """What the controller is given at tick ``k``, and the true disturbance.

    Returns ``(Measurement, SensorState, f_d, tau_1d)``: the last two are the true
    friction disturbance of Eq. 14 (N, N, N m) and arm disturbance (N m) at the tick,
    for the log (and for the measurement in "known" mode).
    """
    ctl = run.controller
    sensed, ss = measure(k, x, st.sensors, run.sensing, ctl.model, run.plant.robot)
    fd = disturbance_vector(x, row3(run.samples, k, 0), row3(run.samples, k, 3), run.plant)
    taud = arm_disturbance(run.tk[k], run.plant.disturbance)
    known = ctl.options.disturbance == DisturbanceMode.KNOWN
    return measurement(sensed, st.applied, taud, fd, known), ss, fd, taud


@kernel(inline=True)
def decide(k: int, y, law_state, run, law):
    """The law's half of tick ``k``: from the Measurement ``y`` to the command.

    Returns ``(Reference, Kinematics, Command, Setpoints, law state, PaperLog)``: the
    reference at the tick, the measured kinematics and errors (Eqs. 19, 34), and the law's
    command, set-points, state and log. ``law`` is the slot of a user's law (0 for a
    built-in).
    """
    ctl = run.controller
    ref = reference(run.ref, k)
    m = ctl.model
    kin = kinematics(y.q_WC, y.dq_WC, y.theta, y.dtheta, ref.q_R, m.L1, m.L2, m.L3, ctl.p_P)
    cmd, sp, law_state, log = control(law, run.tk[k], y, ref, kin, law_state, ctl)
    return ref, kin, cmd, sp, law_state, log


@kernel(inline=True)
def actuate(x, y, cmd, setpoints, st, sv):
    """From the law's command to what reaches the motors at the tick.

    The slaves take ``cmd`` as their feed-forward and run their first sample (when
    the hierarchy is on), the one-sample delay swaps in the held command (when on),
    and the limits clip (``sv`` the run's Servo). Returns ``(command, ServoState,
    held, Applied, nsat)``.
    """
    servo = st.servo
    if sv.slaves.on:
        cmd, servo = begin(x, cmd, setpoints, y.q_WC[2], servo, sv)
    held = st.held
    if sv.limits.delay:
        cmd, held = held, cmd
    cmd, flags, nsat = saturate(cmd, sv.limits)
    return cmd, servo, held, Applied(cmd.u, cmd.tau, flags), nsat


@kernel
def _put(out, k: int, i: int, rec) -> int:
    """Write the float fields of ``rec`` into sample ``k`` of ``out`` from column ``i``; the next."""
    for v in rec:
        out[i, k] = v
        i += 1
    return i


@kernel(inline=True)
def write_row(out, k: int, t: float, x, ref, kin, cmd, nsat: int, fd, taud, log, rb, p_P,
              exact: bool) -> None:
    """Sample ``k`` of the time series ``out`` for the tick at ``t`` (s).

    ``out`` is stored column by column, ``(len(COLUMNS), samples)``
    (omms.kernels.records.COLUMNS), so that each signal is contiguous for the analyses.

    ``kin`` are the measured kinematics; the true ones are computed from ``x`` with the
    true robot ``rb`` and target point ``p_P``, unless the measurement is ``exact``
    (then they are the same numbers).
    """
    true = kin
    if not exact:
        true = kinematics((x.X_C, x.Y_C, x.Phi_C), (x.dX_C, x.dY_C, x.dPhi_C),
                          (x.theta1, x.theta2, x.theta3), (x.dtheta1, x.dtheta2, x.dtheta3),
                          ref.q_R, rb.L1, rb.L2, rb.L3, p_P)
    S, C = wheel_directions(x.Phi_C)
    w = wheel_speeds(S, C, (x.dX_C, x.dY_C, x.dPhi_C), rb.L, rb.r)
    qE, eo, e, VE = true.q_WE, true.e_o, true.e, true.V_WE
    i = _put(out, k, 0, TruthRow(
        t=t, X_R=ref.q_R[0], Y_R=ref.q_R[1], Phi_R=ref.q_R[2],
        X_E=qE[0], Y_E=qE[1], Phi_E=qE[2], X_C=x.X_C, Y_C=x.Y_C, Phi_C=x.Phi_C,
        theta1=x.theta1, theta2=x.theta2, theta3=x.theta3,
        dX_C=x.dX_C, dY_C=x.dY_C, dPhi_C=x.dPhi_C,
        dtheta1=x.dtheta1, dtheta2=x.dtheta2, dtheta3=x.dtheta3,
        e1=eo[0], e2=eo[1], e3=eo[2], e4=e[0], e5=e[1], e6=e[2],
        vE=math.hypot(VE[0], VE[1]), w1=w[0], w2=w[1], w3=w[2],
        fd1=fd[0], fd2=fd[1], fd3=fd[2], taud1=taud[0], taud2=taud[1], taud3=taud[2]))
    i = _put(out, k, i, ActuationRow(u1=cmd.u[0], u2=cmd.u[1], u3=cmd.u[2], tau1=cmd.tau[0],
                                     tau2=cmd.tau[1], tau3=cmd.tau[2], nsat=float(nsat)))
    i = _put(out, k, i, log)
    _put(out, k, i, MeasuredRow(e1_meas=kin.e_o[0], e2_meas=kin.e_o[1], e3_meas=kin.e_o[2],
                                e4_meas=kin.e[0], e5_meas=kin.e[1], e6_meas=kin.e[2],
                                detJ=kin.detJ))


@kernel(inline=True)
def status(k: int, n: int, detJ: float, cmd) -> int:
    """The Status after tick ``k`` of ``0..n``: singular Jacobian, bad command, done, running."""
    if abs(detJ) <= DET_J_MIN:
        return Status.SINGULAR
    for v in cmd.u:
        if not math.isfinite(v):
            return Status.BAD_COMMAND
    for v in cmd.tau:
        if not math.isfinite(v):
            return Status.BAD_COMMAND
    if k == n:
        return Status.COMPLETED
    return Status.RUNNING


@kernel(inline=True)
def master_tick(k: int, rd, ss, applied, law_state, run, law):
    """The master's control tick ``k`` (omms.system.master): steps 1, 2 and 5 of the
    module docstring from what comes over the links.

    ``rd`` are the sensors' Readings (the slaves' encoder counts, the board's ADC codes),
    ``ss`` the SensorState, ``applied`` the Applied the slaves report (their mean outputs
    over the last period and their clip flags), ``law_state`` the law's state. Returns
    ``(Measurement, Reference, Kinematics, Command, Setpoints, SensorState, law state,
    PaperLog, Status)``; the Status is RUNNING, SINGULAR or BAD_COMMAND (never COMPLETED:
    the master ends its own run).
    """
    sensed, ss = process(rd, ss, run.sensing, run.controller.model)
    nan3 = (math.nan, math.nan, math.nan)
    y = measurement(sensed, applied, nan3, nan3, False)
    ref, kin, cmd, sp, law_state, log = decide(k, y, law_state, run, law)
    code = status(k, -1, kin.detJ, cmd)
    return y, ref, kin, cmd, sp, ss, law_state, log, code


@kernel(inline=True)
def tick(k: int, x, st, run, out, law):
    """Control tick ``k``: sample ``out[:, k]`` written; ``(LoopState, command, Status)``.

    ``x`` is the true State, ``st`` the LoopState, ``run`` the Run, ``law`` the slot
    of a user's law (ignored by the built-ins).
    """
    y, ss, fd, taud = observe(k, x, st, run)
    ref, kin, cmd, sp, law_state, log = decide(k, y, st.law, run, law)
    cmd, servo, held, applied, nsat = actuate(x, y, cmd, sp, st, run.servo)
    write_row(out, k, run.tk[k], x, ref, kin, cmd, nsat, fd, taud, log, run.plant.robot,
              run.p_P, run.exact)
    return (LoopState(law_state, ss, servo, held, applied), cmd,
            status(k, run.n, kin.detJ, cmd))
