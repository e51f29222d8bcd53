"""Three-wheeled omnidirectional platform: kinematics and dynamics (Eqs. 1-14).

Frames: ``W`` is the global frame OXY, ``P`` the moving platform frame CX0Y0
(Fig. 2a).  ``q_WC = [X_C, Y_C, Phi_C]`` is the platform posture in W (m, m,
rad) and ``dq_WC`` its time derivative in W (m/s, m/s, rad/s).

Wheel i sits at angle ``a_i = 2 pi (i-1)/3`` in P (Eq. 2) and drives
tangentially, ``D_i = [-sin a_i, cos a_i]`` in P (Eq. 3; the printed
``D_w1 = R(Phi_c) P_w1 / L`` would be radial, see docs/paper-notes.md).
All functions are pure and written in plain array code; the ``*_t`` functions
are their allocation-free tuple forms (omms.linalg3), which the others call.
"""
from __future__ import annotations

import math

import numpy as np

from .linalg3 import array3, array33, matvec3, matvec3_t

__all__ = ["WHEEL_ANGLES", "wheel_matrix", "wheel_matrix_inverse", "wheel_speeds",
           "platform_velocity_from_wheels", "body_velocity", "friction_disturbance",
           "axial_slip_velocity", "platform_acceleration", "eq12_matrices", "wheel_directions",
           "wheel_matrix_t", "wheel_matrix_inverse_t", "rim_speeds_t", "wheel_speeds_t",
           "friction_disturbance_t",
           "axial_slip_velocity_t", "platform_acceleration_t"]

#: Wheel mounting angles a_i in the platform frame, rad (Eq. 2).
WHEEL_ANGLES = (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)
_S1, _C1 = math.sin(WHEEL_ANGLES[1]), math.cos(WHEEL_ANGLES[1])
_S2, _C2 = math.sin(WHEEL_ANGLES[2]), math.cos(WHEEL_ANGLES[2])


# Tuple forms (omms.linalg3): the heading enters only through S and C, the sines
# and cosines of a_i + phi from wheel_directions, so a caller computes them once.


def wheel_directions(phi: float):
    """``(S, C)`` at heading ``phi`` (rad): ``S[i] = sin(a_i + phi)``, ``C[i] = cos(a_i + phi)``.

    One sine and cosine, of ``phi``; the other wheels by the angle-sum formulas with
    the sines and cosines of :data:`WHEEL_ANGLES` (equal to the direct ones within
    rounding; the plant evaluates this 16 times per control step).
    """
    s, c = math.sin(phi), math.cos(phi)
    return ((s, _S1 * c + _C1 * s, _S2 * c + _C2 * s),
            (c, _C1 * c - _S1 * s, _C2 * c - _S2 * s))


def wheel_matrix_t(S, C, L: float):
    """:func:`wheel_matrix` as a row-major 9-tuple, from :func:`wheel_directions`."""
    return (-S[0], C[0], L, -S[1], C[1], L, -S[2], C[2], L)


def wheel_matrix_inverse_t(S, C, L: float):
    """:func:`wheel_matrix_inverse` as a row-major 9-tuple, from :func:`wheel_directions`."""
    k = 1.0 / (3.0 * L)
    return (-2.0 / 3.0 * S[0], -2.0 / 3.0 * S[1], -2.0 / 3.0 * S[2],
            2.0 / 3.0 * C[0], 2.0 / 3.0 * C[1], 2.0 / 3.0 * C[2], k, k, k)


def rim_speeds_t(S, C, L: float, dq_WC):
    """Wheel rim speeds ``r z = H^{-1} dq_WC`` (m/s, 3-tuple), Eq. 6; ``dq_WC`` a 3-tuple."""
    return matvec3_t(wheel_matrix_t(S, C, L), dq_WC)


def wheel_speeds_t(S, C, dq_WC, L: float, r: float):
    """:func:`wheel_speeds` in tuple form (rad/s), from :func:`wheel_directions`."""
    v = rim_speeds_t(S, C, L, dq_WC)
    return (v[0] / r, v[1] / r, v[2] / r)


def friction_disturbance_t(S, C, f_M, f_A, L: float):
    """:func:`friction_disturbance` in tuple form (N, N, N m)."""
    fd0 = fd1 = fd2 = 0.0
    for i in range(3):
        fd0 += -S[i] * f_M[i] + C[i] * f_A[i]
        fd1 += C[i] * f_M[i] + S[i] * f_A[i]
        fd2 += L * f_M[i]
    return (fd0, fd1, fd2)


def axial_slip_velocity_t(S, C, dq_WC):
    """:func:`axial_slip_velocity` in tuple form, m/s."""
    return (C[0] * dq_WC[0] + S[0] * dq_WC[1], C[1] * dq_WC[0] + S[1] * dq_WC[1],
            C[2] * dq_WC[0] + S[2] * dq_WC[1])


def platform_acceleration_t(S, C, dq_WC, u, f_d, m: float, I: float, L: float, alpha: float,
                            beta: float):
    """:func:`platform_acceleration` in tuple form (m/s^2, m/s^2, rad/s^2)."""
    # alpha H^-T u, written out over the wheels (rows of H^-1 as in wheel_matrix).
    g0 = g1 = g2 = 0.0
    for i in range(3):
        g0 += -S[i] * u[i]
        g1 += C[i] * u[i]
        g2 += L * u[i]
    return ((alpha * g0 - f_d[0] - 1.5 * beta * dq_WC[0]) / m,
            (alpha * g1 - f_d[1] - 1.5 * beta * dq_WC[1]) / m,
            (alpha * g2 - f_d[2] - 3.0 * beta * L * L * dq_WC[2]) / I)


def wheel_matrix(phi: float, L: float) -> np.ndarray:
    """``H^{-1}`` of Eq. 6: maps ``dq_WC`` (m/s, m/s, rad/s) to wheel rim speeds ``r z`` (m/s).

    Row i is ``[-sin(a_i + phi), cos(a_i + phi), L]`` (Eq. 5).
    """
    S, C = wheel_directions(phi)
    return array33(wheel_matrix_t(S, C, L))


def wheel_matrix_inverse(phi: float, L: float) -> np.ndarray:
    """``H`` of Eq. 7 in closed form.

    Because the rows of ``H^{-1}`` satisfy ``H^{-T} H^{-1} = diag(3/2, 3/2, 3 L^2)``,
    ``H = diag(2/3, 2/3, 1/(3 L^2)) H^{-T}``.
    """
    S, C = wheel_directions(phi)
    return array33(wheel_matrix_inverse_t(S, C, L))


def wheel_speeds(phi: float, dq_WC: np.ndarray, L: float, r: float) -> np.ndarray:
    """Wheel angular velocities ``z = [w1, w2, w3]`` in rad/s from ``dq_WC`` (Eq. 6)."""
    S, C = wheel_directions(phi)
    return array3(wheel_speeds_t(S, C, dq_WC, L, r))


def platform_velocity_from_wheels(phi: float, z: np.ndarray, L: float, r: float) -> np.ndarray:
    """``dq_WC = r H z`` (Eq. 7): platform velocity in W from wheel speeds in rad/s."""
    return r * matvec3(wheel_matrix_inverse(phi, L), z)


def body_velocity(phi: float, dq_WC: np.ndarray) -> np.ndarray:
    """``[v_c, omega_c]`` of Eq. 8: speed along the platform's X0 axis (m/s) and yaw rate (rad/s)."""
    return np.array([math.cos(phi) * dq_WC[0] + math.sin(phi) * dq_WC[1], dq_WC[2]])


def friction_disturbance(phi: float, f_M: np.ndarray, f_A: np.ndarray, L: float) -> np.ndarray:
    """Friction and slip disturbance vector ``f_d`` of Eq. 14 (N, N, N m), in W.

    ``f_M`` are the friction forces along each wheel's drive direction and
    ``f_A`` along its axle (radial) direction, N; positive values oppose
    positive drive and outward motion respectively (Eq. 9).  Equivalently
    ``f_d = H^{-T} f_M + [F_A; 0]``.
    """
    S, C = wheel_directions(phi)
    return array3(friction_disturbance_t(S, C, f_M, f_A, L))


def axial_slip_velocity(phi: float, dq_WC: np.ndarray) -> np.ndarray:
    """Velocity of each wheel's contact point along its axle (radially outward), m/s."""
    S, C = wheel_directions(phi)
    return array3(axial_slip_velocity_t(S, C, dq_WC))


def eq12_matrices(phi: float, m: float, I: float, L: float, alpha: float, beta: float):
    """``(Mbar, Vbar)`` of Eq. 13: ``Mbar = H^T M / alpha``, ``Vbar = H^T V / alpha``.

    Units: Mbar in V s^2/m (rows 1-2) and V s^2 (row 3 times rad); Vbar in V s/m.
    """
    Ht = wheel_matrix_inverse(phi, L).T
    M = np.diag(np.array([m, m, I]))
    V = np.diag(np.array([1.5 * beta, 1.5 * beta, 3.0 * beta * L * L]))
    return Ht @ M / alpha, Ht @ V / alpha


def platform_acceleration(phi: float, dq_WC: np.ndarray, u: np.ndarray, f_d: np.ndarray,
                          m: float, I: float, L: float, alpha: float, beta: float) -> np.ndarray:
    """``ddq_WC`` solving Eq. 12, ``Mbar ddq + Vbar dq = u - u_d`` with ``u_d = H^T f_d / alpha``.

    Parameters
    ----------
    phi : float
        Platform heading Phi_C, rad.
    dq_WC : (3,) array
        Platform velocity in W, (m/s, m/s, rad/s).
    u : (3,) array
        Wheel motor voltages, V.
    f_d : (3,) array
        Disturbance vector of Eq. 14, (N, N, N m).

    Returns
    -------
    (3,) array
        Platform acceleration in W, (m/s^2, m/s^2, rad/s^2).

    Notes
    -----
    Multiplying Eq. 12 by ``alpha H^{-T}`` gives
    ``M ddq = alpha H^{-T} u - V dq - f_d`` with ``M = diag(m, m, I)`` and
    ``V = diag(1.5 beta, 1.5 beta, 3 beta L^2)`` (Eq. 13), which is solved here.
    """
    S, C = wheel_directions(phi)
    return array3(platform_acceleration_t(S, C, dq_WC, u, f_d, m, I, L, alpha, beta))
