"""The true plant: platform (Eq. 12) and arm (Eq. 18) as one pure function ``f(t, x, u, p)``.

State ``x`` (15):

=====  ===========================  =========
index  signal                       unit
=====  ===========================  =========
0-2    X_C, Y_C, Phi_C (q_WC)       m, m, rad
3-5    theta1, theta2, theta3       rad
6-8    dX_C, dY_C, dPhi_C (in W)    m/s, rad/s
9-11   dtheta1..3                   rad/s
12-14  wheel angles (Eq. 6)         rad
=====  ===========================  =========

The wheel angles do not act on anything; they exist for the wheel encoders.

Input ``u`` (12):

=====  ==========================================  ====
index  signal                                      unit
=====  ==========================================  ====
0-2    wheel motor voltages u1..u3 (Eq. 11)        V
3-5    joint torques tau_M1..3 (Eq. 18)            N m
6-8    friction samples for f_M1..3 (held)         1
9-11   friction samples for f_A1..3 (held)         1
=====  ==========================================  ====

The parameter vector ``p`` is packed by :func:`pack_params` in the order of
:data:`PARAM_NAMES`.  Like python-control's update functions, the plant has
no hidden state: the same ``(t, x, u, p)`` give the same derivative.
"""
from __future__ import annotations

import math

import numpy as np

from . import arm, coupling, platform
from .linalg3 import array3, vec3

__all__ = ["STATE_NAMES", "INPUT_NAMES", "PARAM_NAMES", "pack_params", "friction_forces",
           "arm_disturbance", "plant_rhs", "rk4_step", "disturbance_vector", "plant_rhs_into",
           "rk4_into", "rk4_t", "plant_rhs_t", "state_t", "input_t", "params_t",
           "friction_forces_t", "disturbance_vector_t", "arm_disturbance_t"]

STATE_NAMES = ("X_C", "Y_C", "Phi_C", "theta1", "theta2", "theta3",
               "dX_C", "dY_C", "dPhi_C", "dtheta1", "dtheta2", "dtheta3",
               "wheel1", "wheel2", "wheel3")
NX = len(STATE_NAMES)
INPUT_NAMES = ("u1", "u2", "u3", "tau1", "tau2", "tau3",
               "nM1", "nM2", "nM3", "nA1", "nA2", "nA3")
PARAM_NAMES = ("m", "I", "L", "r", "alpha", "beta", "L1", "L2", "L3", "m1", "m2", "m3", "g",
               "arm_printed", "friction", "fM_max", "fA_max", "axial", "slip_velocity",
               "tau1m", "tau2m", "tau3m", "tau_omega", "coulomb_fraction", "viscous",
               "random_fraction", "coupled")
(P_M, P_I, P_L, P_R, P_ALPHA, P_BETA, P_L1, P_L2, P_L3, P_M1, P_M2, P_M3, P_G, P_PRINTED,
 P_FRICTION, P_FM, P_FA, P_AXIAL, P_VSLIP, P_TAU1, P_TAU2, P_TAU3, P_TAUW, P_COUL, P_VISC,
 P_RAND, P_COUPLED) = range(len(PARAM_NAMES))

#: Inlined into their callers by the compiled engine (omms.engine): rk4_t evaluates the
#: right-hand side four times per step, and the calls would cost a tenth of its time.
INLINE = ("plant_rhs_t", "friction_forces_t")

# Friction model codes, in the order of omms.disturbance.FRICTION_MODELS.
F_NONE, F_RANDOM, F_BINARY, F_COULOMB, F_CONSTANT, F_SLIP = range(6)


def pack_params(robot, disturbance=None) -> np.ndarray:
    """Flat float64 parameter vector for :func:`plant_rhs`.

    Parameters
    ----------
    robot : omms.params.RobotParams
    disturbance : omms.disturbance.DisturbanceSpec or None
        None means no disturbance at all.
    """
    pl, a = robot.platform, robot.arm
    p = np.zeros(len(PARAM_NAMES))
    p[[P_M, P_I, P_L, P_R, P_ALPHA, P_BETA]] = pl.m, pl.I, pl.L, pl.r, pl.alpha_eff, pl.beta_eff
    p[[P_L1, P_L2, P_L3, P_M1, P_M2, P_M3, P_G]] = a.L1, a.L2, a.L3, a.m1, a.m2, a.m3, a.g
    p[P_PRINTED] = 1.0 if a.dynamics == "printed" else 0.0
    p[P_COUPLED] = 1.0 if robot.coupled else 0.0
    if disturbance is not None:
        p[P_FRICTION] = disturbance.friction_code
        p[P_FM], p[P_FA] = disturbance.fM_max, disturbance.fA_max
        p[P_AXIAL] = 1.0 if disturbance.axial else 0.0
        p[P_VSLIP] = disturbance.slip_velocity
        p[[P_TAU1, P_TAU2, P_TAU3]] = disturbance.tau_amplitude
        p[P_TAUW] = disturbance.tau_omega
        p[P_COUL], p[P_VISC] = disturbance.coulomb_fraction, disturbance.viscous
        p[P_RAND] = disturbance.random_fraction
    else:
        p[P_VSLIP] = 1.0
    return p


def _clip(v: float, lim: float) -> float:
    return lim if v > lim else (-lim if v < -lim else v)


def _coulomb3(f_max: float, v, v_slip: float):
    """``f_max tanh(v_i / v_slip)`` for a 3-tuple of slip velocities ``v`` (m/s), N."""
    return (f_max * math.tanh(v[0] / v_slip), f_max * math.tanh(v[1] / v_slip),
            f_max * math.tanh(v[2] / v_slip))


def _slip3(c: float, f_max: float, v, v_slip: float, b: float, q: float, n):
    """The ``slip`` model's force (omms.disturbance) for 3-tuples ``v`` (m/s) and ``n``, N."""
    return (_clip(c * f_max * math.tanh(v[0] / v_slip) + b * v[0] + q * f_max * n[0], f_max),
            _clip(c * f_max * math.tanh(v[1] / v_slip) + b * v[1] + q * f_max * n[1], f_max),
            _clip(c * f_max * math.tanh(v[2] / v_slip) + b * v[2] + q * f_max * n[2], f_max))


def friction_forces_t(S, C, dq_WC, n_M, n_A, p: np.ndarray):
    """:func:`friction_forces` in tuple form (omms.linalg3).

    ``S, C`` from omms.platform.wheel_directions at the state's heading, ``dq_WC``
    the platform velocity (3-tuple, W), ``n_M, n_A`` the held samples (3-tuples).
    """
    code = int(p[P_FRICTION])
    zero = (0.0, 0.0, 0.0)
    fM = zero
    fA = zero
    if code == F_NONE:
        return zero, zero
    if code == F_RANDOM or code == F_BINARY:
        fM = (p[P_FM] * n_M[0], p[P_FM] * n_M[1], p[P_FM] * n_M[2])
        fA = (p[P_FA] * n_A[0], p[P_FA] * n_A[1], p[P_FA] * n_A[2])
    elif code == F_COULOMB:
        vw = platform.rim_speeds_t(S, C, p[P_L], dq_WC)
        va = platform.axial_slip_velocity_t(S, C, dq_WC)
        fM = _coulomb3(p[P_FM], vw, p[P_VSLIP])
        fA = _coulomb3(p[P_FA], va, p[P_VSLIP])
    elif code == F_SLIP:
        vw = platform.rim_speeds_t(S, C, p[P_L], dq_WC)
        va = platform.axial_slip_velocity_t(S, C, dq_WC)
        fM = _slip3(p[P_COUL], p[P_FM], vw, p[P_VSLIP], p[P_VISC], p[P_RAND], n_M)
        fA = _slip3(p[P_COUL], p[P_FA], va, p[P_VSLIP], p[P_VISC], p[P_RAND], n_A)
    elif code == F_CONSTANT:
        fM = (p[P_FM], p[P_FM], p[P_FM])
        fA = (p[P_FA], p[P_FA], p[P_FA])
    if p[P_AXIAL] == 0.0:
        fA = zero
    return fM, fA


def friction_forces(x: np.ndarray, n: np.ndarray, p: np.ndarray):
    """Wheel friction forces ``(f_M, f_A)`` in N for state ``x`` and held samples ``n`` (6,)."""
    S, C = platform.wheel_directions(x[2])
    fM, fA = friction_forces_t(S, C, vec3(x, 6), vec3(n, 0), vec3(n, 3), p)
    return array3(fM), array3(fA)


def disturbance_vector_t(x: np.ndarray, n_M, n_A, p: np.ndarray):
    """:func:`disturbance_vector` as a 3-tuple; ``n_M, n_A`` the held samples (3-tuples)."""
    S, C = platform.wheel_directions(x[2])
    fM, fA = friction_forces_t(S, C, vec3(x, 6), n_M, n_A, p)
    return platform.friction_disturbance_t(S, C, fM, fA, p[P_L])


def disturbance_vector(x: np.ndarray, n: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The true friction disturbance ``f_d`` of Eq. 14 (N, N, N m) at state ``x``."""
    return array3(disturbance_vector_t(x, vec3(n, 0), vec3(n, 3), p))


def arm_disturbance_t(t: float, p: np.ndarray):
    """:func:`arm_disturbance` as a 3-tuple, N m."""
    w = p[P_TAUW]
    s, c = math.sin(w * t), math.cos(w * t)
    return (p[P_TAU1] * s, p[P_TAU2] * s, p[P_TAU3] * c)


def arm_disturbance(t: float, p: np.ndarray) -> np.ndarray:
    """``tau_1d(t) = [a1 sin(w t), a2 sin(w t), a3 cos(w t)]`` in N m (Section 5.1)."""
    return array3(arm_disturbance_t(t, p))


def plant_rhs_t(t: float, x, u, p):
    """State derivative ``dx/dt`` of the OMMS (Eqs. 12 and 18) as an NX-tuple.

    The platform and arm are decoupled, as in the paper's models (the arm's
    reaction on the platform is part of what the paper calls disturbance), unless
    ``p[P_COUPLED]`` (``robot.coupled``): then they act on each other as in
    omms.coupling, with Table 1's m and I the platform's and the arm's masses on top.
    ``x``, ``u`` and ``p`` may be arrays or tuples (:func:`state_t`, :func:`input_t`,
    :func:`params_t`).  Scalar code: it allocates nothing, and the heading's sines
    and cosines are computed once for friction, dynamics and wheel speeds.
    """
    L = p[P_L]
    S, C = platform.wheel_directions(x[2])
    dq = vec3(x, 6)
    fM, fA = friction_forces_t(S, C, dq, vec3(u, 6), vec3(u, 9), p)
    fd = platform.friction_disturbance_t(S, C, fM, fA, L)
    ddq = platform.platform_acceleration_t(S, C, dq, vec3(u, 0), fd, p[P_M], p[P_I], L,
                                           p[P_ALPHA], p[P_BETA])
    taud = arm_disturbance_t(t, p)
    tau = (u[3] - taud[0], u[4] - taud[1], u[5] - taud[2])
    if p[P_COUPLED] != 0.0:
        ddq, ddth = _coupled(x, tau, ddq, p)
    else:
        ddth = arm.joint_accelerations_t(vec3(x, 3), vec3(x, 9), tau, p[P_M1], p[P_M2],
                                         p[P_M3], p[P_L1], p[P_L2], p[P_L3], p[P_G],
                                         p[P_PRINTED] != 0.0)
    w = platform.wheel_speeds_t(S, C, dq, L, p[P_R])
    return (x[6], x[7], x[8], x[9], x[10], x[11], ddq[0], ddq[1], ddq[2],
            ddth[0], ddth[1], ddth[2], w[0], w[1], w[2])


def _coupled(x, tau, ddq_free, p):
    """Platform and joint accelerations of the coupled robot (``robot.coupled``,
    omms.coupling) from the decoupled platform's ``ddq_free`` (Eq. 12 alone)."""
    m1, m2, m3, L1, L2, L3 = p[P_M1], p[P_M2], p[P_M3], p[P_L1], p[P_L2], p[P_L3]
    printed = p[P_PRINTED] != 0.0
    th, dth = vec3(x, 3), vec3(x, 9)
    trig = arm.joint_trig(th)
    M1 = arm.mass_matrix_t(trig, m1, m2, m3, L1, L2, L3, printed)
    V1m = arm.coriolis_t(trig, (dth[0] + x[8], dth[1], dth[2]), m1, m2, m3, L1, L2, L3, printed)
    net = tau
    if printed:
        G = arm.gravity_t(th, m1, m2, m3, L1, p[P_G], printed)
        net = (tau[0] - G[0], tau[1] - G[1], tau[2] - G[2])
    gen = (p[P_M] * ddq_free[0], p[P_M] * ddq_free[1], p[P_I] * ddq_free[2])
    return coupling.coupled_accelerations(x[2], x[8], th, dth, gen, net, M1, V1m, p[P_M],
                                          p[P_I], coupling.moment_coefficients(
                                              m1, m2, m3, L1, L2, L3), m1 + m2 + m3)


def plant_rhs_into(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray,
                   dx: np.ndarray) -> None:
    """:func:`plant_rhs_t` written into ``dx`` (NX,)."""
    f = plant_rhs_t(t, x, u, p)
    for i in range(NX):
        dx[i] = f[i]


def plant_rhs(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
    """State derivative ``dx/dt`` of the OMMS (Eqs. 12 and 18), see :func:`plant_rhs_t`."""
    dx = np.empty(NX)
    plant_rhs_into(t, x, u, p, dx)
    return dx


# Tuples instead of arrays in the integrator: compiled code passes them by value, so
# the right-hand side's calls need no reference counting of arrays (the atomic
# counter updates would otherwise cost a third of the integration).

def state_t(x: np.ndarray):
    """A plant state (NX,) as a tuple."""
    return (x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11],
            x[12], x[13], x[14])


def input_t(u: np.ndarray):
    """A plant input (12,) as a tuple."""
    return (u[0], u[1], u[2], u[3], u[4], u[5], u[6], u[7], u[8], u[9], u[10], u[11])


def params_t(p: np.ndarray):
    """A parameter vector (:func:`pack_params`) as a tuple."""
    return (p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12],
            p[13], p[14], p[15], p[16], p[17], p[18], p[19], p[20], p[21], p[22], p[23],
            p[24], p[25], p[26])


def _axpy(x, s: float, k):
    """``x + s k`` for NX-tuples."""
    return (x[0] + s * k[0], x[1] + s * k[1], x[2] + s * k[2], x[3] + s * k[3],
            x[4] + s * k[4], x[5] + s * k[5], x[6] + s * k[6], x[7] + s * k[7],
            x[8] + s * k[8], x[9] + s * k[9], x[10] + s * k[10], x[11] + s * k[11],
            x[12] + s * k[12], x[13] + s * k[13], x[14] + s * k[14])


def _rk4_slope(k1, k2, k3, k4):
    """``k1 + 2 k2 + 2 k3 + k4`` for NX-tuples, summed left to right (6 x the mean slope)."""
    return _axpy(_axpy(_axpy(k1, 2.0, k2), 2.0, k3), 1.0, k4)


def rk4_t(t: float, x, u, p, h: float, n_sub: int):
    """:func:`rk4_step` on tuples (:func:`state_t`, :func:`input_t`, :func:`params_t`)."""
    hh = 0.5 * h
    h6 = h / 6.0
    for k in range(n_sub):
        tk = t + k * h
        k1 = plant_rhs_t(tk, x, u, p)
        k2 = plant_rhs_t(tk + hh, _axpy(x, hh, k1), u, p)
        k3 = plant_rhs_t(tk + hh, _axpy(x, hh, k2), u, p)
        k4 = plant_rhs_t(tk + h, _axpy(x, h, k3), u, p)
        x = _axpy(x, h6, _rk4_slope(k1, k2, k3, k4))
    return x


def rk4_into(t: float, x0: np.ndarray, u: np.ndarray, p: np.ndarray, h: float, n_sub: int,
             x: np.ndarray) -> None:
    """:func:`rk4_step` without allocation: the result goes to ``x`` (NX,), which may be ``x0``."""
    xt = rk4_t(t, state_t(x0), input_t(u), params_t(p), h, n_sub)
    for i in range(NX):
        x[i] = xt[i]


def rk4_step(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray, h: float,
             n_sub: int) -> np.ndarray:
    """Advance ``x`` by ``n_sub`` classical Runge-Kutta steps of size ``h`` (s) with ``u`` held."""
    out = np.empty(NX)
    rk4_into(t, x, u, p, h, n_sub, out)
    return out
