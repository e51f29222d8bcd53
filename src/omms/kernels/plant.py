"""The true analytic plant: platform (Eq. 12) and arm (Eq. 18) as one pure ``f(t, x, u, p)``.

:func:`rhs` is the state derivative, with ``x`` a :class:`~omms.kernels.records.State`,
``u`` an :class:`~omms.kernels.records.Input` and ``p`` a
:class:`~omms.kernels.records.Plant`; like python-control's update functions it has
no hidden state. :func:`rk4` integrates it with the input held.

======  ===========================  ======================================
record  field                        unit
======  ===========================  ======================================
State   X_C, Y_C, Phi_C (q_WC)       m, m, rad (W)
        theta1..3                    rad
        dX_C, dY_C, dPhi_C (in W)    m/s, m/s, rad/s
        dtheta1..3                   rad/s
        wheel1..3                    rad (Eq. 6 integrated, or the slipping wheels of
                                     omms.model.wheels; read by the encoders only)
Input   u                            V, wheel motor voltages (Eq. 11)
        tau                          N m, joint torques (Eq. 18)
        n_M, n_A                     1, friction samples held over the period
======  ===========================  ======================================

The derivative of a State is laid out as a State.
"""
from __future__ import annotations

import math

from . import arm, coupling, kernel, platform
from .records import Friction, State

__all__ = ["q_WC", "dq_WC", "theta", "dtheta", "wheels", "ou_filter", "friction_forces",
           "disturbance_vector", "arm_disturbance", "slip_wheel_rates", "rhs", "rk4"]


@kernel
def q_WC(x):
    """Platform posture ``(X_C, Y_C, Phi_C)`` of a State (m, m, rad, W)."""
    return (x.X_C, x.Y_C, x.Phi_C)


@kernel
def dq_WC(x):
    """Platform velocity ``(dX_C, dY_C, dPhi_C)`` of a State (m/s, m/s, rad/s, W)."""
    return (x.dX_C, x.dY_C, x.dPhi_C)


@kernel
def theta(x):
    """Joint angles of a State, rad."""
    return (x.theta1, x.theta2, x.theta3)


@kernel
def dtheta(x):
    """Joint rates of a State, rad/s."""
    return (x.dtheta1, x.dtheta2, x.dtheta3)


@kernel
def wheels(x):
    """Wheel angles of a State, rad."""
    return (x.wheel1, x.wheel2, x.wheel3)


@kernel
def ou_filter(xi, a: float, g: float, out):
    """The friction samples' Ornstein-Uhlenbeck recursion, column by column, into ``out``.

    ``out[0] = xi[0]`` and ``out[k] = a out[k-1] + g xi[k]`` for ``(n, m)`` arrays of
    unit normal draws ``xi`` (``a = exp(-T / tau)``, ``g = sqrt(1 - a^2)``: a process of
    unit variance sampled every ``T``). Compiled, it is the same arithmetic as the
    numpy recursion it replaces (omms.model.disturbance.draw_friction_samples), bit for bit,
    in a thousandth of its time.
    """
    n, m = xi.shape
    for j in range(m):
        out[0, j] = xi[0, j]
    for k in range(1, n):
        for j in range(m):
            out[k, j] = a * out[k - 1, j] + g * xi[k, j]
    return out


@kernel
def _clip(v: float, lim: float) -> float:
    return lim if v > lim else (-lim if v < -lim else v)


@kernel
def _coulomb3(f_max: float, v, v_slip: float):
    """``f_max tanh(v_i / v_slip)`` for a 3-tuple of slip velocities ``v`` (m/s), N."""
    return (f_max * math.tanh(v[0] / v_slip), f_max * math.tanh(v[1] / v_slip),
            f_max * math.tanh(v[2] / v_slip))


@kernel
def _slip3(c: float, f_max: float, v, v_slip: float, b: float, q: float, n):
    """The ``slip`` model's force (omms.model.disturbance) for 3-tuples ``v`` (m/s) and ``n``, N."""
    return (_clip(c * f_max * math.tanh(v[0] / v_slip) + b * v[0] + q * f_max * n[0], f_max),
            _clip(c * f_max * math.tanh(v[1] / v_slip) + b * v[1] + q * f_max * n[1], f_max),
            _clip(c * f_max * math.tanh(v[2] / v_slip) + b * v[2] + q * f_max * n[2], f_max))


@kernel(inline=True)
def friction_forces(S, C, dq, n_M, n_A, d, L: float):
    """Wheel friction forces ``(f_M, f_A)`` (N, 3-tuples) of the model ``d`` (a Disturbance).

    ``S, C`` from omms.kernels.platform.wheel_directions at the heading, ``dq`` the
    platform velocity in W, ``n_M, n_A`` the held samples, ``L`` the wheel distance (m).
    Every model stays within ``|f_Mi| <= fM_max``, ``|f_Ai| <= fA_max`` (Eq. 14).
    """
    code = d.friction
    zero = (0.0, 0.0, 0.0)
    fM = zero
    fA = zero
    if code == Friction.NONE:
        return zero, zero
    if code == Friction.RANDOM or code == Friction.BINARY:
        fM = (d.fM_max * n_M[0], d.fM_max * n_M[1], d.fM_max * n_M[2])
        fA = (d.fA_max * n_A[0], d.fA_max * n_A[1], d.fA_max * n_A[2])
    elif code == Friction.COULOMB:
        vw = platform.rim_speeds(S, C, L, dq)
        va = platform.axial_slip_velocity(S, C, dq)
        fM = _coulomb3(d.fM_max, vw, d.slip_velocity)
        fA = _coulomb3(d.fA_max, va, d.slip_velocity)
    elif code == Friction.SLIP:
        vw = platform.rim_speeds(S, C, L, dq)
        va = platform.axial_slip_velocity(S, C, dq)
        fM = _slip3(d.coulomb_fraction, d.fM_max, vw, d.slip_velocity, d.viscous,
                    d.random_fraction, n_M)
        fA = _slip3(d.coulomb_fraction, d.fA_max, va, d.slip_velocity, d.viscous,
                    d.random_fraction, n_A)
    elif code == Friction.CONSTANT:
        fM = (d.fM_max, d.fM_max, d.fM_max)
        fA = (d.fA_max, d.fA_max, d.fA_max)
    if not d.axial:
        fA = zero
    return fM, fA


@kernel
def disturbance_vector(x, n_M, n_A, p):
    """The true friction disturbance ``f_d`` of Eq. 14 (N, N, N m) at State ``x``."""
    S, C = platform.wheel_directions(x.Phi_C)
    fM, fA = friction_forces(S, C, dq_WC(x), n_M, n_A, p.disturbance, p.robot.L)
    return platform.friction_disturbance(S, C, fM, fA, p.robot.L)


@kernel
def arm_disturbance(t: float, d):
    """``tau_1d(t) = [a1 sin(w t), a2 sin(w t), a3 cos(w t)]`` (N m), Section 5.1; ``d`` a Disturbance."""
    w = d.tau_omega
    s, c = math.sin(w * t), math.cos(w * t)
    a = d.tau_amplitude
    return (a[0] * s, a[1] * s, a[2] * c)


@kernel
def _slip_rate(v: float, a: float, F: float, k: float, kappa: float, radius: float,
               ripple: float, n: float, phase: float, psi: float) -> float:
    """One wheel's angle rate (rad/s) with slip: ground speed ``v`` and axial speed ``a``
    (m/s), drive force ``F`` (N), slip per newton ``k`` (1/N), axial creep ``kappa``, mean
    rolling radius ``radius`` (m), its ripple (amplitude, rollers, phase in rad) at wheel
    angle ``psi`` (rad)."""
    rolling = radius * (1.0 + ripple * math.cos(n * psi + phase))
    return (v + abs(v) * k * F + kappa * a) / rolling


@kernel
def slip_wheel_rates(x, S, C, dq, u, fM, p):
    """Wheel angle rates (rad/s) of wheels that slip (omms.model.wheels; ``p.wheels.on``).

    ``S, C`` from omms.kernels.platform.wheel_directions at the heading, ``dq`` the platform
    velocity (W), ``u`` the Input (its voltages, V), ``fM`` the drive-direction friction
    (N) and ``p`` the Plant. The ground speeds are Eq. 6's; the drive force each contact
    passes to the platform is Eq. 12's ``alpha u_i - beta v_i - f_Mi``.
    """
    w = p.wheels
    rb = p.robot
    v = platform.rim_speeds(S, C, rb.L, dq)
    a = platform.axial_slip_velocity(S, C, dq)
    uu = u.u
    rr, ph, k, ka = w.radius, w.phase, w.compliance, w.axial
    return (_slip_rate(v[0], a[0], rb.alpha * uu[0] - rb.beta * v[0] - fM[0], k[0], ka[0],
                       rr[0], w.ripple, w.rollers, ph[0], x.wheel1),
            _slip_rate(v[1], a[1], rb.alpha * uu[1] - rb.beta * v[1] - fM[1], k[1], ka[1],
                       rr[1], w.ripple, w.rollers, ph[1], x.wheel2),
            _slip_rate(v[2], a[2], rb.alpha * uu[2] - rb.beta * v[2] - fM[2], k[2], ka[2],
                       rr[2], w.ripple, w.rollers, ph[2], x.wheel3))


@kernel(inline=True)
def rhs(t: float, x, u, p):
    """State derivative ``dx/dt`` of the OMMS (Eqs. 12 and 18), laid out as a State.

    The platform and arm are decoupled, as in the paper's models (the arm's
    reaction on the platform is part of what the paper calls disturbance), unless
    ``p.robot.coupled`` (``robot.coupled``): then they act on each other as in
    omms.kernels.coupling, with Table 1's m and I the platform's and the arm's masses
    on top. The wheel angles turn at Eq. 6's speeds, or, with ``p.wheels.on``, as wheels
    that slip (:func:`slip_wheel_rates`, omms.model.wheels); the motion does not depend on them.
    Scalar code: the heading's sines and cosines are computed once for friction,
    dynamics and wheel speeds.
    """
    rb = p.robot
    L = rb.L
    S, C = platform.wheel_directions(x.Phi_C)
    dq = dq_WC(x)
    fM, fA = friction_forces(S, C, dq, u.n_M, u.n_A, p.disturbance, L)
    fd = platform.friction_disturbance(S, C, fM, fA, L)
    ddq = platform.platform_acceleration(S, C, dq, u.u, fd, rb.m, rb.I, L, rb.alpha, rb.beta)
    taud = arm_disturbance(t, p.disturbance)
    tau = (u.tau[0] - taud[0], u.tau[1] - taud[1], u.tau[2] - taud[2])
    if rb.coupled:
        ddq, ddth = _coupled(x, tau, ddq, rb)
    else:
        ddth = arm.joint_accelerations(theta(x), dtheta(x), tau, rb.m1, rb.m2, rb.m3, rb.L1,
                                       rb.L2, rb.L3, rb.g, rb.printed)
    if p.wheels.on:
        w = slip_wheel_rates(x, S, C, dq, u, fM, p)
    else:
        w = platform.wheel_speeds(S, C, dq, L, rb.r)
    return State(x.dX_C, x.dY_C, x.dPhi_C, x.dtheta1, x.dtheta2, x.dtheta3, ddq[0], ddq[1],
                 ddq[2], ddth[0], ddth[1], ddth[2], w[0], w[1], w[2])


@kernel
def _coupled(x, tau, ddq_free, rb):
    """Platform and joint accelerations of the coupled robot (``robot.coupled``,
    omms.kernels.coupling) from the decoupled platform's ``ddq_free`` (Eq. 12 alone)."""
    m1, m2, m3, L1, L2, L3 = rb.m1, rb.m2, rb.m3, rb.L1, rb.L2, rb.L3
    th, dth = theta(x), dtheta(x)
    trig = arm.joint_trig(th)
    M1 = arm.mass_matrix(trig, m1, m2, m3, L1, L2, L3, rb.printed)
    V1m = arm.coriolis(trig, (dth[0] + x.dPhi_C, dth[1], dth[2]), m1, m2, m3, L1, L2, L3,
                       rb.printed)
    net = tau
    if rb.printed:
        G = arm.gravity(th, m1, m2, m3, L1, rb.g, rb.printed)
        net = (tau[0] - G[0], tau[1] - G[1], tau[2] - G[2])
    gen = (rb.m * ddq_free[0], rb.m * ddq_free[1], rb.I * ddq_free[2])
    return coupling.coupled_accelerations(x.Phi_C, x.dPhi_C, th, dth, gen, net, M1, V1m, rb.m,
                                          rb.I, coupling.moment_coefficients(
                                              m1, m2, m3, L1, L2, L3), m1 + m2 + m3)


@kernel
def _axpy(x, s: float, k):
    """``x + s k`` for States."""
    return State(x[0] + s * k[0], x[1] + s * k[1], x[2] + s * k[2], x[3] + s * k[3],
                 x[4] + s * k[4], x[5] + s * k[5], x[6] + s * k[6], x[7] + s * k[7],
                 x[8] + s * k[8], x[9] + s * k[9], x[10] + s * k[10], x[11] + s * k[11],
                 x[12] + s * k[12], x[13] + s * k[13], x[14] + s * k[14])


@kernel
def _rk4_slope(k1, k2, k3, k4):
    """``k1 + 2 k2 + 2 k3 + k4`` for States, summed left to right (6 x the mean slope)."""
    return _axpy(_axpy(_axpy(k1, 2.0, k2), 2.0, k3), 1.0, k4)


@kernel
def rk4(t: float, x, u, p, h: float, n_sub: int):
    """Advance State ``x`` by ``n_sub`` classical Runge-Kutta steps of ``h`` (s), ``u`` held."""
    hh = 0.5 * h
    h6 = h / 6.0
    for k in range(n_sub):
        tk = t + k * h
        k1 = rhs(tk, x, u, p)
        k2 = rhs(tk + hh, _axpy(x, hh, k1), u, p)
        k3 = rhs(tk + hh, _axpy(x, hh, k2), u, p)
        k4 = rhs(tk + h, _axpy(x, h, k3), u, p)
        x = _axpy(x, h6, _rk4_slope(k1, k2, k3, k4))
    return x
