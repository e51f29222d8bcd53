"""Three-wheeled omnidirectional platform: kinematics and dynamics (Eqs. 1-14).

Frames: ``W`` is the global frame OXY, ``P`` the moving platform frame CX0Y0
(Fig. 2a). ``q_WC = [X_C, Y_C, Phi_C]`` is the platform posture in W (m, m,
rad) and ``dq_WC`` its time derivative in W (m/s, m/s, rad/s).

Wheel i sits at angle ``a_i = 2 pi (i-1)/3`` in P (Eq. 2) and drives
tangentially, ``D_i = [-sin a_i, cos a_i]`` in P (Eq. 3; the printed
``D_w1 = R(Phi_c) P_w1 / L`` would be radial, see docs/paper-notes.md).

The heading enters only through ``S, C`` of :func:`wheel_directions`, the sines
and cosines of ``a_i + Phi_C``, so that a caller computes them once. Matrices are
row-major 9-tuples, vectors 3-tuples (omms.kernels.linalg3).
"""
from __future__ import annotations

import math

from . import kernel
from .linalg3 import matvec3

__all__ = ["WHEEL_ANGLES", "wheel_directions", "wheel_matrix", "wheel_matrix_inverse",
           "rim_speeds", "wheel_speeds", "platform_velocity", "body_velocity",
           "friction_disturbance", "axial_slip_velocity", "platform_acceleration",
           "eq13_matrices"]

#: Wheel mounting angles a_i in the platform frame, rad (Eq. 2).
WHEEL_ANGLES = (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)
_S1, _C1 = math.sin(WHEEL_ANGLES[1]), math.cos(WHEEL_ANGLES[1])
_S2, _C2 = math.sin(WHEEL_ANGLES[2]), math.cos(WHEEL_ANGLES[2])


@kernel
def wheel_directions(phi: float):
    """``(S, C)`` at heading ``phi`` (rad): ``S[i] = sin(a_i + phi)``, ``C[i] = cos(a_i + phi)``.

    One sine and cosine, of ``phi``; the other wheels by the angle-sum formulas with
    the sines and cosines of :data:`WHEEL_ANGLES` (equal to the direct ones within
    rounding; the plant evaluates this 16 times per control step).
    """
    s, c = math.sin(phi), math.cos(phi)
    return ((s, _S1 * c + _C1 * s, _S2 * c + _C2 * s),
            (c, _C1 * c - _S1 * s, _C2 * c - _S2 * s))


@kernel
def wheel_matrix(S, C, L: float):
    """``H^{-1}`` of Eqs. 5-6 (9-tuple): maps ``dq_WC`` to the wheel rim speeds ``r z`` (m/s).

    Row i is ``[-sin(a_i + Phi_C), cos(a_i + Phi_C), L]`` (Eq. 5).
    """
    return (-S[0], C[0], L, -S[1], C[1], L, -S[2], C[2], L)


@kernel
def wheel_matrix_inverse(S, C, L: float):
    """``H`` of Eq. 7 in closed form (9-tuple).

    The rows of ``H^{-1}`` satisfy ``H^{-T} H^{-1} = diag(3/2, 3/2, 3 L^2)``, so
    ``H = diag(2/3, 2/3, 1/(3 L^2)) H^{-T}``.
    """
    k = 1.0 / (3.0 * L)
    return (-2.0 / 3.0 * S[0], -2.0 / 3.0 * S[1], -2.0 / 3.0 * S[2],
            2.0 / 3.0 * C[0], 2.0 / 3.0 * C[1], 2.0 / 3.0 * C[2], k, k, k)


@kernel
def rim_speeds(S, C, L: float, dq_WC):
    """Wheel rim speeds ``r z = H^{-1} dq_WC`` (m/s), Eq. 6."""
    return matvec3(wheel_matrix(S, C, L), dq_WC)


@kernel
def wheel_speeds(S, C, dq_WC, L: float, r: float):
    """Wheel angular velocities ``z = [w1, w2, w3]`` (rad/s) from ``dq_WC``, Eqs. 5-6."""
    v = rim_speeds(S, C, L, dq_WC)
    return (v[0] / r, v[1] / r, v[2] / r)


@kernel
def platform_velocity(S, C, z, L: float, r: float):
    """``dq_WC = r H z`` (Eq. 7): platform velocity in W from wheel speeds ``z`` (rad/s)."""
    v = matvec3(wheel_matrix_inverse(S, C, L), z)
    return (r * v[0], r * v[1], r * v[2])


@kernel
def body_velocity(phi: float, dq_WC):
    """``(v_c, omega_c)`` of Eq. 8: speed along the platform's X0 axis (m/s), yaw rate (rad/s).

    Not on the loop's path (the laws work in W); the paper's Eq. 8 for users and tests.
    """
    return (math.cos(phi) * dq_WC[0] + math.sin(phi) * dq_WC[1], dq_WC[2])


@kernel
def friction_disturbance(S, C, f_M, f_A, L: float):
    """Friction and slip disturbance ``f_d`` of Eq. 14 (N, N, N m), in W.

    ``f_M`` are the friction forces along each wheel's drive direction and ``f_A``
    along its axle (radial) direction, N; positive values oppose positive drive and
    outward motion respectively (Eq. 9). Equivalently ``f_d = H^{-T} f_M + [F_A; 0]``.
    """
    fd0 = fd1 = fd2 = 0.0
    for i in range(3):
        fd0 += -S[i] * f_M[i] + C[i] * f_A[i]
        fd1 += C[i] * f_M[i] + S[i] * f_A[i]
        fd2 += L * f_M[i]
    return (fd0, fd1, fd2)


@kernel
def axial_slip_velocity(S, C, dq_WC):
    """Velocity of each wheel's contact point along its axle (radially outward), m/s."""
    return (C[0] * dq_WC[0] + S[0] * dq_WC[1], C[1] * dq_WC[0] + S[1] * dq_WC[1],
            C[2] * dq_WC[0] + S[2] * dq_WC[1])


@kernel
def platform_acceleration(S, C, dq_WC, u, f_d, m: float, I: float, L: float, alpha: float,
                          beta: float):
    """``ddq_WC`` (m/s^2, m/s^2, rad/s^2, W) solving Eq. 12 for voltages ``u`` (V).

    ``Mbar ddq + Vbar dq = u - u_d`` with ``u_d = H^T f_d / alpha`` (Eq. 13).
    Multiplied by ``alpha H^{-T}`` it reads ``M ddq = alpha H^{-T} u - V dq - f_d``
    with ``M = diag(m, m, I)`` and ``V = diag(1.5 beta, 1.5 beta, 3 beta L^2)``,
    which is solved here.
    """
    # alpha H^-T u, written out over the wheels (rows of H^-1 as in wheel_matrix).
    g0 = g1 = g2 = 0.0
    for i in range(3):
        g0 += -S[i] * u[i]
        g1 += C[i] * u[i]
        g2 += L * u[i]
    return ((alpha * g0 - f_d[0] - 1.5 * beta * dq_WC[0]) / m,
            (alpha * g1 - f_d[1] - 1.5 * beta * dq_WC[1]) / m,
            (alpha * g2 - f_d[2] - 3.0 * beta * L * L * dq_WC[2]) / I)


@kernel
def eq13_matrices(S, C, m: float, I: float, L: float, alpha: float, beta: float):
    """``(Mbar, Vbar)`` of Eq. 13 as 9-tuples: ``Mbar = H^T M / alpha``, ``Vbar = H^T V / alpha``.

    Units: Mbar in V s^2/m (columns 1-2) and V s^2 (column 3); Vbar likewise in V s/m, V s.
    Not on the loop's path (Eq. 38 is applied through its generalized force,
    omms.kernels.laws.dsmc); the paper's Eq. 13 for users and tests.
    """
    H = wheel_matrix_inverse(S, C, L)
    # (H^T)[i, j] = H[j, i]; M and V are diagonal.
    M = (m, m, I)
    V = (1.5 * beta, 1.5 * beta, 3.0 * beta * L * L)
    Mb = (H[0] * M[0] / alpha, H[3] * M[1] / alpha, H[6] * M[2] / alpha,
          H[1] * M[0] / alpha, H[4] * M[1] / alpha, H[7] * M[2] / alpha,
          H[2] * M[0] / alpha, H[5] * M[1] / alpha, H[8] * M[2] / alpha)
    Vb = (H[0] * V[0] / alpha, H[3] * V[1] / alpha, H[6] * V[2] / alpha,
          H[1] * V[0] / alpha, H[4] * V[1] / alpha, H[7] * V[2] / alpha,
          H[2] * V[0] / alpha, H[5] * V[1] / alpha, H[8] * V[2] / alpha)
    return Mb, Vb
