"""End-effector posture and velocity in the world frame, and the error vectors.

Angle convention (derived in docs/paper-notes.md, "Phi_E"): ``Phi_E`` is the
direction of the end-effector's intended velocity, perpendicular to link 3,

    Phi_E = Phi_C + (theta1 + theta2 + theta3) - pi/2,

which makes Table 2 (Phi_R = 0, Phi_E = 5 deg with the arm at its desired
posture theta123 = 90 deg, hence Phi_C = 5 deg) and Eq. 48
(e6 = theta123 - pi/2 = Phi_E - Phi_P with Phi_P = Phi_C, Eq. 33) agree.

The functions take the cosine and sine of the angle that rotates their frames
(``c, s``), so that a caller computes each once; :func:`kinematics` computes
all of them for one measurement.
"""
from __future__ import annotations

import math

from . import kernel
from .arm import fk_local, jacobian, jacobian_det, link_vectors
from .linalg3 import matvec3
from .records import Kinematics

__all__ = ["wrap_angle", "q_WE", "V_WE", "tracking_error", "posture_error",
           "posture_error_rate", "target_point_local", "platform_pose_for", "kinematics"]


@kernel
def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi), rad."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@kernel
def q_WE(q_WC, c: float, s: float, p_PE):
    """End-effector posture ``[X_E, Y_E, Phi_E]`` in W (m, m, rad), Eqs. 15-16.

    ``c, s = cos, sin(Phi_C)``; ``p_PE`` from omms.kernels.arm.fk_local.
    """
    return (q_WC[0] + c * p_PE[0] - s * p_PE[1], q_WC[1] + s * p_PE[0] + c * p_PE[1],
            q_WC[2] + p_PE[2] - 0.5 * math.pi)


@kernel
def V_WE(dq_WC, c: float, s: float, p_PE, jd):
    """End-effector velocity ``V_E = dq_WE/dt`` in W (m/s, m/s, rad/s), Eq. 15.

    ``V_E = V_C + W_C x (Rot p_PE) + Rot J dtheta``, where the printed product
    ``W_C 0Rot1 1q_E`` is read as the cross product of the yaw rate with the arm's
    position vector (docs/paper-notes.md). ``c, s = cos, sin(Phi_C)``,
    ``jd = J dtheta`` (a 3-tuple).
    """
    rx, ry = c * p_PE[0] - s * p_PE[1], s * p_PE[0] + c * p_PE[1]
    w = dq_WC[2]
    return (dq_WC[0] - w * ry + c * jd[0] - s * jd[1],
            dq_WC[1] + w * rx + s * jd[0] + c * jd[1],
            w + jd[2])


@kernel
def tracking_error(q_R, q_E, c: float, s: float):
    """``e_o = A(Phi_E) (q_R - q_E)`` of Eq. 19 (m, m, rad), end-effector frame.

    ``c, s = cos, sin(Phi_E)``.
    """
    dx, dy = q_R[0] - q_E[0], q_R[1] - q_E[1]
    return (c * dx + s * dy, -s * dx + c * dy, wrap_angle(q_R[2] - q_E[2]))


@kernel
def posture_error(q_WC, c: float, s: float, q_E, p_P):
    """``e = G(Phi_C) (q_E - q_C) - p_P`` of Eq. 34 (m, m, rad), platform frame.

    ``c, s = cos, sin(Phi_C)``; ``p_P`` from :func:`target_point_local`.
    """
    dx, dy = q_E[0] - q_WC[0], q_E[1] - q_WC[1]
    return (c * dx + s * dy - p_P[0], -s * dx + c * dy - p_P[1],
            wrap_angle(q_E[2] - q_WC[2] - p_P[2]))


@kernel
def posture_error_rate(dq_WC, c: float, s: float, V_E, e, p_P):
    """``de/dt`` of Eq. 35 (m/s, m/s, rad/s): ``G (V_E - V_C) + omega_c [e5 + y_P, -(e4 + x_P), 0]``.

    ``c, s = cos, sin(Phi_C)``.
    """
    dvx, dvy = V_E[0] - dq_WC[0], V_E[1] - dq_WC[1]
    w = dq_WC[2]
    return (c * dvx + s * dvy + w * (e[1] + p_P[1]),
            -s * dvx + c * dvy - w * (e[0] + p_P[0]),
            V_E[2] - dq_WC[2])


@kernel
def target_point_local(theta_d, L1: float, L2: float, L3: float):
    """Target point P in the platform frame, ``[x_P, y_P, phi_P]`` (m, m, rad), Eq. 33.

    For the paper's posture (45, 90, -45) deg this is ``[0, D, 0]`` with
    ``D = L1 sin(pi/4) + L2 sin(3 pi/4) + L3`` (Eq. 33); ``phi_P`` is the offset
    of Phi_E from Phi_C at the desired posture.
    """
    X, Y, t123 = link_vectors(theta_d, L1, L2, L3)
    p = fk_local(X, Y, t123)
    return (p[0], p[1], p[2] - 0.5 * math.pi)


@kernel
def platform_pose_for(q_E, theta, L1: float, L2: float, L3: float):
    """Platform posture ``q_WC`` that puts the end-effector at ``q_E`` with joints ``theta``.

    Builds Table 2's initial state from ``(X_E, Y_E, Phi_E)``; the exact inverse of
    :func:`q_WE` for fixed ``theta``. Returns (m, m, rad), W.
    """
    X, Y, t123 = link_vectors(theta, L1, L2, L3)
    p = fk_local(X, Y, t123)
    phi_c = q_E[2] - p[2] + 0.5 * math.pi
    c, s = math.cos(phi_c), math.sin(phi_c)
    return (q_E[0] - (c * p[0] - s * p[1]), q_E[1] - (s * p[0] + c * p[1]), phi_c)


@kernel
def kinematics(q_WC, dq_WC, theta, dtheta, q_R, L1: float, L2: float, L3: float, p_P):
    """The end-effector's kinematics and errors for one posture (a :class:`Kinematics`).

    Parameters
    ----------
    q_WC, dq_WC : 3-tuples
        Platform posture (m, m, rad) and its rate in W.
    theta, dtheta : 3-tuples
        Joint angles (rad) and rates (rad/s).
    q_R : 3-tuple
        The reference posture in W (m, m, rad).
    L1, L2, L3 : float
        Link lengths, m.
    p_P : 3-tuple
        The target point in P (:func:`target_point_local`).
    """
    X, Y, t123 = link_vectors(theta, L1, L2, L3)
    p_PE = fk_local(X, Y, t123)
    J = jacobian(X, Y)
    c_C, s_C = math.cos(q_WC[2]), math.sin(q_WC[2])
    qE = q_WE(q_WC, c_C, s_C, p_PE)
    VE = V_WE(dq_WC, c_C, s_C, p_PE, matvec3(J, dtheta))
    c_E, s_E = math.cos(qE[2]), math.sin(qE[2])
    e = posture_error(q_WC, c_C, s_C, qE, p_P)
    return Kinematics(p_PE, J, qE, VE, jacobian_det(theta, L1, L2),
                      tracking_error(q_R, qE, c_E, s_E), e,
                      posture_error_rate(dq_WC, c_C, s_C, VE, e, p_P), c_C, s_C, c_E, s_E)
