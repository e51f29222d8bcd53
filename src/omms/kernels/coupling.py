"""The arm-platform coupling that the paper's models (Eqs. 12 and 18) leave out.

The arm stands on the platform at C with vertical joint axes. On the real robot
(and on the MuJoCo twin) the two act on each other:

* the platform's motion drives the arm. Link 1's angle in the world is
  ``Phi_C + theta1``, and C accelerates with ``a_C``, so Lagrange's equations
  of the arm on the moving base are (derived here, checked against MuJoCo's
  inverse dynamics in tests/test_coupling.py)::

      tau = M1(theta) (ddtheta + e1 ddPhi_C) + V1(theta, dtheta + e1 dPhi_C)
            + Jc^T a_C                                           (N m)

  with ``e1 = [1, 0, 0]`` and ``Jc`` the Jacobian of the arm's first mass
  moment ``c = sum m_i p_i`` (relative to C, world frame) by the joint angles;
* the arm pushes back on the platform: at the hinge of joint 1, which sits on
  C's vertical axis, with the force ``F = dd c + m_arm a_C`` (the rate of the
  arm's momentum; N, world frame) and, about the vertical, with the motor's
  reaction ``-tau1``. In the form of Eq. 14's disturbance (``M ddq = ... - f_d``)
  the platform sees ``f_d = [F_x, F_y, tau1]``.

The first mass moment of the planar chain is ``c = sum_k a_k u(psi_k)`` with the
links' world angles ``psi_k = Phi_C + theta1 + ... + thetak``,
``u(psi) = [cos psi, sin psi]`` and the coefficients of :func:`moment_coefficients`.

With both pieces, the analytic plant can be the coupled robot too
(``robot.coupled = true``, :func:`coupled_accelerations`): the platform's yaw
equation about C has only ``-tau1`` from the arm, which gives ``ddPhi_C``; then
the arm's equations and the platform's translation form a symmetric 5 x 5 system
in ``(a_C, ddtheta)``::

    [(m + m_arm) I2   Jc ] [a_C    ]   [F_wheels - f_d + sum a_k w_k^2 u_k - Jc e1 ddPhi_C]
    [Jc^T             M1 ] [ddtheta] = [tau - V1(theta, dtheta + e1 dPhi_C) - M1 e1 ddPhi_C]

with ``w_k`` the links' world angular rates.
"""
from __future__ import annotations

import math

from . import kernel
from .linalg3 import solve3

__all__ = ["moment_coefficients", "base_motion_torques", "arm_reaction", "coupled_accelerations"]


@kernel
def moment_coefficients(m1: float, m2: float, m3: float, L1: float, L2: float, L3: float):
    """``(a_1, a_2, a_3)`` (kg m) of the arm's first mass moment ``c = sum a_k u(psi_k)``.

    Point masses at the link centres (assumption 2): link k's centre and every
    mass beyond it ride on link k.
    """
    return (L1 * (0.5 * m1 + m2 + m3), L2 * (0.5 * m2 + m3), L3 * 0.5 * m3)


@kernel
def base_motion_torques(M1, V1_moving, V1_fixed, phi: float, theta, dd_phi: float,
                        ax: float, ay: float, coef):
    """Joint torques (N m) the platform's motion puts on the arm (for the motors to supply).

    Parameters
    ----------
    M1 : 9-tuple
        The arm's inertia matrix at ``theta``, row-major (kg m^2; omms.kernels.arm.mass_matrix).
    V1_moving, V1_fixed : 3-tuples
        ``V1(theta, dtheta + e1 dPhi_C)`` and ``V1(theta, dtheta)`` (N m).
    phi : float
        Platform heading Phi_C, rad.
    theta : 3-tuple or (3,) array
        Joint angles, rad.
    dd_phi : float
        Platform angular acceleration, rad/s^2.
    ax, ay : float
        Acceleration of C in the world frame, m/s^2.
    coef : 3-tuple
        From :func:`moment_coefficients`.

    Returns
    -------
    3-tuple
        ``M1 e1 ddPhi_C + V1_moving - V1_fixed + Jc^T a_C``, the terms that the
        paper's Eq. 18 leaves out.
    """
    # Projections of a_C on u_perp(psi_k), link by link; Jc^T a_C sums them from j on.
    psi1 = phi + theta[0]
    psi2 = psi1 + theta[1]
    psi3 = psi2 + theta[2]
    p1 = coef[0] * (-math.sin(psi1) * ax + math.cos(psi1) * ay)
    p2 = coef[1] * (-math.sin(psi2) * ax + math.cos(psi2) * ay)
    p3 = coef[2] * (-math.sin(psi3) * ax + math.cos(psi3) * ay)
    return (M1[0] * dd_phi + V1_moving[0] - V1_fixed[0] + p1 + p2 + p3,
            M1[3] * dd_phi + V1_moving[1] - V1_fixed[1] + p2 + p3,
            M1[6] * dd_phi + V1_moving[2] - V1_fixed[2] + p3)


@kernel
def arm_reaction(phi: float, theta, d_phi: float, dtheta, dd_phi: float, ddtheta, ax: float,
                 ay: float, tau1: float, coef, m_arm: float):
    """The arm's push on the platform as an Eq. 14-style disturbance ``f_d`` (N, N, N m).

    Parameters
    ----------
    phi, d_phi, dd_phi : float
        Platform heading (rad), its rate (rad/s) and acceleration (rad/s^2).
    theta, dtheta, ddtheta : 3-tuples or (3,) arrays
        Joint angles (rad), rates (rad/s) and accelerations (rad/s^2).
    ax, ay : float
        Acceleration of C, world frame, m/s^2.
    tau1 : float
        Joint 1's motor torque, N m (it reacts on the platform about the vertical).
    coef : 3-tuple
        From :func:`moment_coefficients`.
    m_arm : float
        The arm's mass, kg.

    Returns
    -------
    3-tuple
        ``(F_x, F_y, tau1)`` in W: ``F = dd c + m_arm a_C``, the force the
        platform must supply at the hinge, and the motor's reaction.
    """
    fx = m_arm * ax
    fy = m_arm * ay
    psi, w, dw = phi, d_phi, dd_phi
    for k in range(3):
        psi += theta[k]
        w += dtheta[k]
        dw += ddtheta[k]
        c, s = math.cos(psi), math.sin(psi)
        # d^2/dt^2 of a_k u(psi_k) = a_k (dw u_perp - w^2 u)
        fx += coef[k] * (-dw * s - w * w * c)
        fy += coef[k] * (dw * c - w * w * s)
    return (fx, fy, tau1)


@kernel
def coupled_accelerations(phi: float, d_phi: float, theta, dtheta, gen, tau_net, M1, V1_moving,
                          m: float, I: float, coef, m_arm: float):
    """Accelerations of the coupled robot: platform ``(a_x, a_y, ddPhi_C)`` and ``ddtheta``.

    Parameters
    ----------
    phi, d_phi : float
        Platform heading (rad) and its rate (rad/s).
    theta, dtheta : 3-tuples or (3,) arrays
        Joint angles (rad) and rates (rad/s).
    gen : 3-tuple
        The platform's generalised force without the arm, ``alpha H^-T u - V dq - f_d``
        (N, N, N m; Eq. 12 multiplied by ``alpha H^-T``).
    tau_net : 3-tuple
        Net joint torques, motor less ``tau_1d`` (and less G1 for the printed arm), N m.
        Joint 1's reacts on the platform.
    M1 : 9-tuple
        The arm's inertia matrix, row-major, kg m^2.
    V1_moving : 3-tuple
        ``V1(theta, dtheta + e1 dPhi_C)``, N m.
    m, I : float
        The platform's mass (kg) and yaw inertia about C (kg m^2), without the arm.
    coef : 3-tuple
        From :func:`moment_coefficients`.
    m_arm : float
        The arm's mass, kg.

    Returns
    -------
    (ddq, ddtheta) : two 3-tuples
        ``ddq_WC`` in W (m/s^2, m/s^2, rad/s^2) and the joint accelerations (rad/s^2).
    """
    dd_phi = (gen[2] - tau_net[0]) / I
    # Jc's columns (2-vectors): Jc_j = sum_{k >= j} a_k u_perp(psi_k).
    psi1 = phi + theta[0]
    psi2 = psi1 + theta[1]
    psi3 = psi2 + theta[2]
    c1, s1, c2, s2, c3, s3 = (math.cos(psi1), math.sin(psi1), math.cos(psi2), math.sin(psi2),
                              math.cos(psi3), math.sin(psi3))
    j3x, j3y = -coef[2] * s3, coef[2] * c3
    j2x, j2y = j3x - coef[1] * s2, j3y + coef[1] * c2
    j1x, j1y = j2x - coef[0] * s1, j2y + coef[0] * c1
    w1 = d_phi + dtheta[0]
    w2 = w1 + dtheta[1]
    w3 = w2 + dtheta[2]
    cx = coef[0] * w1 * w1 * c1 + coef[1] * w2 * w2 * c2 + coef[2] * w3 * w3 * c3
    cy = coef[0] * w1 * w1 * s1 + coef[1] * w2 * w2 * s2 + coef[2] * w3 * w3 * s3
    rx = gen[0] + cx - j1x * dd_phi
    ry = gen[1] + cy - j1y * dd_phi
    ra = (tau_net[0] - V1_moving[0] - M1[0] * dd_phi,
          tau_net[1] - V1_moving[1] - M1[3] * dd_phi,
          tau_net[2] - V1_moving[2] - M1[6] * dd_phi)
    # Schur complement on a_C: (mt I2 - Jc M1^-1 Jc^T) a_C = r_xy - Jc M1^-1 r_a.
    z = solve3(M1, ra)
    yx = solve3(M1, (j1x, j2x, j3x))
    yy = solve3(M1, (j1y, j2y, j3y))
    mt = m + m_arm
    a11 = mt - (j1x * yx[0] + j2x * yx[1] + j3x * yx[2])
    a12 = -(j1x * yy[0] + j2x * yy[1] + j3x * yy[2])
    a22 = mt - (j1y * yy[0] + j2y * yy[1] + j3y * yy[2])
    bx = rx - (j1x * z[0] + j2x * z[1] + j3x * z[2])
    by = ry - (j1y * z[0] + j2y * z[1] + j3y * z[2])
    det = a11 * a22 - a12 * a12
    ax = (a22 * bx - a12 * by) / det
    ay = (a11 * by - a12 * bx) / det
    ddth = (z[0] - yx[0] * ax - yy[0] * ay, z[1] - yx[1] * ax - yy[1] * ay,
            z[2] - yx[2] * ax - yy[2] * ay)
    return (ax, ay, dd_phi), ddth
