"""The slave servo loops of Section 4.4, between the master's ticks.

The PIC18F452 master runs the laws every ``dt_control``. Each slave closes a local
loop on its own motor, ``steps`` times per master period, reading its own encoder:
the paper says a velocity loop for each wheel, a position loop for each joint; omms
models both as rate servos around the master's command:

* the master's command is the slave's feed-forward: wheel voltage (Eq. 38) or joint
  torque (Eq. 22);
* the set-point is the rate the master's law asks for (a
  :class:`~omms.kernels.records.Setpoints`): for a joint
  ``dtheta(t_k) + ddtheta (t - t_k)`` (Eq. 23), for a wheel Eq. 6 applied to
  ``dq_C(t_k) + ddq_C (t - t_k)`` (Eq. 39); without ``ramp`` the slope is left out;
* the slave adds PI feedback on its own rate error:
  ``tau_i += J_i (joint_kp e + joint_ki int e)``, ``J_i`` the joint's nominal
  inertia, and ``u_i += wheel_kp e_z + wheel_ki int e_z``.

The slaves' rates come from their encoders, differenced over the slave period
(hardware sensors), or are exact.
"""
from __future__ import annotations

from . import kernel
from .actuators import saturate
from .adc import encoder_count
from .plant import dtheta, dq_WC
from .platform import wheel_directions, wheel_matrix, wheel_speeds
from .records import Applied, Command, ServoState, SlaveState

__all__ = ["rates", "motor_setpoints", "servo", "begin", "substep", "mean_applied"]


@kernel
def rates(x, sl, sv):
    """The slaves' joint rates and wheel speeds (rad/s), and their new state.

    ``x`` the true State, ``sl`` the SlaveState, ``sv`` the run's Servo.
    """
    if not sv.hardware:
        S, C = wheel_directions(x.Phi_C)
        return dtheta(x), wheel_speeds(S, C, dq_WC(x), sv.L, sv.r), SlaveState(
            sl.I_joint, sl.I_wheel, sl.joint_prev, sl.wheel_prev, True)
    kj, kw = sv.k_joint, sv.k_wheel
    thr, phj, wr, phw = sv.theta_ref, sv.phase_joint, sv.wheel_ref, sv.phase_wheel
    ja = (encoder_count(x.theta1, thr[0], kj, phj[0]) / kj,
          encoder_count(x.theta2, thr[1], kj, phj[1]) / kj,
          encoder_count(x.theta3, thr[2], kj, phj[2]) / kj)
    wa = (encoder_count(x.wheel1, wr[0], kw, phw[0]) / kw,
          encoder_count(x.wheel2, wr[1], kw, phw[1]) / kw,
          encoder_count(x.wheel3, wr[2], kw, phw[2]) / kw)
    jr = (0.0, 0.0, 0.0)
    wrt = (0.0, 0.0, 0.0)
    if sl.started:
        jp, wp, dt = sl.joint_prev, sl.wheel_prev, sv.dt
        jr = ((ja[0] - jp[0]) / dt, (ja[1] - jp[1]) / dt, (ja[2] - jp[2]) / dt)
        wrt = ((wa[0] - wp[0]) / dt, (wa[1] - wp[1]) / dt, (wa[2] - wp[2]) / dt)
    return jr, wrt, SlaveState(sl.I_joint, sl.I_wheel, ja, wa, True)


@kernel
def motor_setpoints(sp, phi: float, L: float, r: float):
    """Each slave's rate set-point and its slope, from the master's Setpoints ``sp``.

    Returns ``(rate, slope)``, 6-tuples in the slaves' order (wheels 1-3, joints 1-3):
    a wheel's ``z_i`` and its rate, the rows of ``H^-1(phi) / r`` (Eq. 6) applied to the
    platform's ``dq_WC`` and ``ddq_WC`` (``phi`` the master's heading, rad; ``L``, ``r`` its
    model's wheel geometry, m), and a joint's ``dtheta`` and ``ddtheta`` (Eq. 23), in rad/s
    and rad/s^2: what the master sends each slave in SETPOINT (docs/protocol.md). A slave
    ramps its own wheel's numbers; :func:`servo` ramps the platform's and maps them to the
    wheels at each sample: the same set-point, to the last bit or so.
    """
    S, C = wheel_directions(phi)
    B = wheel_matrix(S, C, L)
    v, a = sp.dq_WC, sp.ddq_WC
    rate = ((B[0] * v[0] + B[1] * v[1] + B[2] * v[2]) / r,
            (B[3] * v[0] + B[4] * v[1] + B[5] * v[2]) / r,
            (B[6] * v[0] + B[7] * v[1] + B[8] * v[2]) / r,
            sp.dtheta[0], sp.dtheta[1], sp.dtheta[2])
    slope = ((B[0] * a[0] + B[1] * a[1] + B[2] * a[2]) / r,
             (B[3] * a[0] + B[4] * a[1] + B[5] * a[2]) / r,
             (B[6] * a[0] + B[7] * a[1] + B[8] * a[2]) / r,
             sp.ddtheta[0], sp.ddtheta[1], sp.ddtheta[2])
    return rate, slope


@kernel
def servo(j: int, x, ss, sv):
    """The six slaves' commands (V, N m) at slave sample ``j`` of the period, and their state.

    ``ss`` the ServoState (feed-forward and per-motor set-points of the last tick), ``sv``
    the run's Servo. Before the limits. Each slave's rate set-point at the sample is
    ``rate + slope * s`` (``s = j dt`` with the ramp, else 0), and its PI term on the rate
    error ``e`` is ``gain (kp e + ki I)`` for a joint (``gain`` its nominal inertia) and
    ``kp e + ki I`` added to the feed-forward for a wheel, evaluated in this order: the C
    slave's arithmetic (docs/protocol.md, "The slave"), so that the control system's
    lockstep run gives these numbers to the bit.
    """
    jr, wr, sl = rates(x, ss.slaves, sv)
    p = sv.slaves
    s = j * sv.dt if p.ramp else 0.0
    rt, sp = ss.rate, ss.slope
    ff = ss.feedforward
    dt = sv.dt
    Ij, Iw = sl.I_joint, sl.I_wheel
    ej = (rt[3] + sp[3] * s - jr[0], rt[4] + sp[4] * s - jr[1], rt[5] + sp[5] * s - jr[2])
    Ij = (Ij[0] + ej[0] * dt, Ij[1] + ej[1] * dt, Ij[2] + ej[2] * dt)
    ew = (rt[0] + sp[0] * s - wr[0], rt[1] + sp[1] * s - wr[1], rt[2] + sp[2] * s - wr[2])
    Iw = (Iw[0] + ew[0] * dt, Iw[1] + ew[1] * dt, Iw[2] + ew[2] * dt)
    J, kp, ki = p.J, p.joint_kp, p.joint_ki
    wkp, wki = p.wheel_kp, p.wheel_ki
    tau_c = (ff.tau[0] + J[0] * (kp[0] * ej[0] + ki[0] * Ij[0]),
             ff.tau[1] + J[1] * (kp[1] * ej[1] + ki[1] * Ij[1]),
             ff.tau[2] + J[2] * (kp[2] * ej[2] + ki[2] * Ij[2]))
    u_c = (ff.u[0] + wkp[0] * ew[0] + wki[0] * Iw[0], ff.u[1] + wkp[1] * ew[1] + wki[1] * Iw[1],
           ff.u[2] + wkp[2] * ew[2] + wki[2] * Iw[2])
    return Command(u_c, tau_c), ServoState(SlaveState(Ij, Iw, sl.joint_prev, sl.wheel_prev,
                                                      sl.started), ss.feedforward,
                                           ss.rate, ss.slope)


@kernel
def begin(x, cmd, setpoints, phi: float, ss, sv):
    """At the master's tick: the slaves take the new command and set-points and run sample 0.

    ``cmd`` is the master's command (the feed-forward), ``phi`` its estimate of the
    platform heading (rad), from which each wheel's set-point is computed
    (:func:`motor_setpoints`, as the master does for its SETPOINTs). Returns the slaves'
    command and their new ServoState.
    """
    rate, slope = motor_setpoints(setpoints, phi, sv.L, sv.r)
    return servo(0, x, ServoState(ss.slaves, cmd, rate, slope), sv)


@kernel
def substep(j: int, x, cmd0, ss, applied, sv):
    """The command over slave period ``j`` of a master period, and the sum that acted.

    For ``j = 0`` it is ``cmd0``, the command of the tick (after the limits); later
    the slaves' (:func:`servo`, then the limits). ``applied`` accumulates the sum of the
    period's commands, restarted at ``j = 0``, and the clip flags
    (omms.kernels.records.Applied); :func:`mean_applied` divides it by the number of
    samples at the period's end, as a slave's STATUS reports its mean output (the sum of
    its outputs since the last SYNC over their number). Without slaves the period is one
    sample of ``cmd0``.
    """
    if not sv.slaves.on:
        return cmd0, ss, applied
    clipped = applied.clipped
    if j == 0:
        cj = cmd0
        u0 = (0.0, 0.0, 0.0)
        t0 = (0.0, 0.0, 0.0)
    else:
        cj, ss = servo(j, x, ss, sv)
        cj, flags, _n = saturate(cj, sv.limits)
        clipped = (clipped[0] or flags[0], clipped[1] or flags[1], clipped[2] or flags[2],
                   clipped[3] or flags[3], clipped[4] or flags[4], clipped[5] or flags[5])
        u0, t0 = applied.u, applied.tau
    u = (u0[0] + cj.u[0], u0[1] + cj.u[1], u0[2] + cj.u[2])
    tau = (t0[0] + cj.tau[0], t0[1] + cj.tau[1], t0[2] + cj.tau[2])
    return cj, ss, Applied(u, tau, clipped)


@kernel
def mean_applied(applied, sv):
    """The Applied of a period from the sum :func:`substep` accumulated: the mean command
    over the period's ``sv.slaves.steps`` samples (unchanged without slaves)."""
    if not sv.slaves.on:
        return applied
    ns = float(sv.slaves.steps)
    u, tau = applied.u, applied.tau
    return Applied((u[0] / ns, u[1] / ns, u[2] / ns), (tau[0] / ns, tau[1] / ns, tau[2] / ns),
                   applied.clipped)
