"""The paper's law: KC (Eq. 21) and ISMC (Eqs. 22-26, 44) for the arm, DSMC (Eqs. 33-40, 45)
for the platform, composed.

:func:`paper_law` is one sample of it, a pure function: its only memory is the
:class:`~omms.kernels.records.PaperState` it takes and returns. It sees the plant
only through the Measurement and, in the paper's "disturbance known" mode, the
true disturbance that the Measurement then carries. Its model of the robot
(``ctl.model``) is separate from the true plant's parameters.

Where the paper leaves a quantity undefined (Eq. 22's ddtheta_d, Eq. 38's
reference acceleration, Eq. 40's d(omega_c)/dt, the Phi_E rate of Eq. 21) the
Options choose; docs/paper-notes.md derives each choice.
"""
from __future__ import annotations

from .. import coupling, kernel
from ..arm import coriolis, gravity, joint_trig, mass_matrix
from ..linalg3 import add3, div3, scale3, sub3
from ..platform import wheel_directions
from ..records import Command, DisturbanceMode, PaperLog, PaperState, Setpoints, ThetaDDd
from . import dsmc, ismc, observer
from .kinematic import desired_rates

__all__ = ["disturbance_terms", "coupling_terms", "terms", "paper_law"]


@kernel(inline=True)
def disturbance_terms(y, st, trig, M1, V1, G1, S, C, ctl):
    """What Eqs. 22 and 38 use for tau_1d (N m) and f_d (N, N, N m): two 3-tuples.

    The true values in the paper's "known" mode (they come in the measurement), the
    observer's estimates in "observer" mode (omms.kernels.laws.observer), zeros otherwise.
    """
    zero = (0.0, 0.0, 0.0)
    mode = ctl.options.disturbance
    if mode == DisturbanceMode.KNOWN:
        return y.tau_1d, y.f_d
    if mode == DisturbanceMode.OBSERVER:
        if st.started:
            return observer.update(st.tau_1d_hat, st.f_d_hat, y, trig, M1, V1, G1, S, C, st,
                                   ctl)
        return st.tau_1d_hat, st.f_d_hat
    return zero, zero


@kernel(inline=True)
def coupling_terms(tau, gen, y, trig, M1, V1, acc, ddtheta, mp):
    """Eqs. 22 and 38's torque and force with the coupling that Eqs. 12 and 18 leave out.

    The arm rides on the platform's commanded motion (``acc``), and pushes back as it moves
    by the joint accelerations just commanded (``ddtheta``) and joint 1's torque
    (omms.kernels.coupling). Returns ``(tau, gen)`` with the terms added.
    """
    qC, th, dth, om = y.q_WC, y.theta, y.dtheta, y.dq_WC[2]
    coef = coupling.moment_coefficients(mp.m1, mp.m2, mp.m3, mp.L1, mp.L2, mp.L3)
    V1m = coriolis(trig, (dth[0] + om, dth[1], dth[2]), mp.m1, mp.m2, mp.m3, mp.L1, mp.L2,
                   mp.L3, mp.printed)
    tau = add3(tau, coupling.base_motion_torques(M1, V1m, V1, qC[2], th, acc[2], acc[0],
                                                 acc[1], coef))
    gen = add3(gen, coupling.arm_reaction(qC[2], th, om, dth, acc[2], ddtheta, acc[0], acc[1],
                                          tau[0], coef, mp.m1 + mp.m2 + mp.m3))
    return tau, gen


@kernel(inline=True)
def terms(y, ref, kin, st, ctl):
    """Everything the paper's laws compute at one tick.

    Parameters
    ----------
    y : Measurement
    ref : Reference
    kin : Kinematics
        Of the measurement, with the model's link lengths (omms.kernels.endeffector).
    st : PaperState
    ctl : Controller

    Returns
    -------
    cmd : Command
        Wheel voltages (V, Eq. 38) and joint torques (N m, Eq. 22).
    dtheta_d : 3-tuple
        Eq. 21's desired joint rates, rad/s.
    ddtheta : 3-tuple
        The joint accelerations the ISMC commands, ``ddtheta_d + mu`` (Eq. 23), rad/s^2.
    acc : 3-tuple
        The platform acceleration the DSMC commands, ``ddq_E + eta`` (Eq. 39), W.
    state : PaperState
    log : PaperLog
    """
    mp, g, o, T = ctl.model, ctl.gains, ctl.options, ctl.T
    dqC, th, dth = y.dq_WC, y.theta, y.dtheta
    started = st.started
    known = o.disturbance != DisturbanceMode.UNKNOWN
    trig = joint_trig(th)
    M1 = mass_matrix(trig, mp.m1, mp.m2, mp.m3, mp.L1, mp.L2, mp.L3, mp.printed)  # Eq. 18
    V1 = coriolis(trig, dth, mp.m1, mp.m2, mp.m3, mp.L1, mp.L2, mp.L3, mp.printed)
    G1 = gravity(th, mp.m1, mp.m2, mp.m3, mp.L1, mp.g, mp.printed)
    Sw, Cw = wheel_directions(y.q_WC[2])
    dist_a, dist_p = disturbance_terms(y, st, trig, M1, V1, G1, Sw, Cw, ctl)

    # --- Kinematic controller, Eq. 21 -------------------------------------
    thd = desired_rates(kin, ref.V_R, dqC, g.K, o.phi_dot_E)

    # --- ISMC, Eqs. 22-26 and 44 ------------------------------------------
    thdd_d = (0.0, 0.0, 0.0)
    if o.theta_dd_d == ThetaDDd.DIFFERENCE and started:
        thdd_d = div3(sub3(thd, st.dtheta_d_prev), T)                         # Eq. 22's ddtheta_d
    ev = ismc.velocity_error(dth, thd)                                         # Eq. 24
    Sv = ismc.surface(ev, g.Kv, st.Iv)                                         # Eq. 25
    mu = ismc.auxiliary_input(Sv, ev, g.Qv, g.Pv, g.Kv, g.delta, o.switching)  # Eq. 44
    tau = ismc.torque(M1, V1, G1, thdd_d, mu)                                  # Eq. 22
    if known:
        tau = add3(tau, dist_a)                                                # Eq. 22: + tau_1d

    # --- DSMC, Eqs. 33-40 and 45 ------------------------------------------
    e, de = kin.e, kin.de                                                      # Eqs. 34-35
    S = dsmc.surface(de, e, g.k)                                               # Eq. 37
    qdd_ref = dsmc.reference_acceleration(o.qdd_ref, ref.A_R, kin.V_WE, st.V_E_prev, started,
                                          T)
    eta, domega = dsmc.auxiliary_input(S, e, de, g.k, g.Q, g.P, g.delta, o.switching, ctl.p_P,
                                       dqC[2], qdd_ref, o.omega_dot, st.omega_c_prev, started,
                                       T, kin.c_C, kin.s_C)                    # Eq. 45
    acc = add3(qdd_ref, eta)                                                   # Eq. 39
    gen = dsmc.generalized_force(acc, dqC, mp)                                 # Eq. 38
    if known:
        gen = add3(gen, dist_p)                                                # Eq. 38: + u_d
    if o.coupling:
        tau, gen = coupling_terms(tau, gen, y, trig, M1, V1, acc, add3(thdd_d, mu), mp)
    u = dsmc.voltages(gen, Sw, Cw, mp)                                         # Eq. 38

    clipped_tau = (y.clipped[3], y.clipped[4], y.clipped[5])
    state = PaperState(ismc.integral(st.Iv, ev, T, clipped_tau, started, o.anti_windup),
                       thd, dqC[2], kin.V_WE, True, dist_a, dist_p, dth, dqC,
                       add3(st.Ie, scale3(e, T)))
    log = PaperLog(de[0], de[1], de[2], ev[0], ev[1], ev[2], Sv[0], Sv[1], Sv[2], S[0], S[1],
                   S[2], mu[0], mu[1], mu[2], eta[0], eta[1], eta[2], thd[0], thd[1], thd[2],
                   thdd_d[0], thdd_d[1], thdd_d[2], domega, dist_a[0], dist_a[1], dist_a[2],
                   dist_p[0], dist_p[1], dist_p[2])
    return Command(u, tau), thd, add3(thdd_d, mu), acc, state, log


@kernel(inline=True)
def paper_law(y, ref, kin, st, ctl):
    """One sample of the paper's controller: ``(Command, Setpoints, PaperState, PaperLog)``.

    The set-points, for the slaves of Section 4.4, are the rates measured now and the
    accelerations the laws command (Eqs. 23 and 39). Arguments as :func:`terms`.
    """
    cmd, thd, ddth, acc, state, log = terms(y, ref, kin, st, ctl)
    return cmd, Setpoints(y.dtheta, ddth, y.dq_WC, acc), state, log
