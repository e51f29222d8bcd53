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
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["moment_coefficients", "base_motion_torques", "arm_reaction"]


def moment_coefficients(m1: float, m2: float, m3: float, L1: float, L2: float,
                        L3: float) -> np.ndarray:
    """``a_k`` (kg m) of the arm's first mass moment ``c = sum a_k u(psi_k)``.

    Point masses at the link centres (assumption 2): link k's centre and every
    mass beyond it ride on link k.
    """
    out = np.empty(3)
    out[0] = L1 * (0.5 * m1 + m2 + m3)
    out[1] = L2 * (0.5 * m2 + m3)
    out[2] = L3 * 0.5 * m3
    return out


def base_motion_torques(M1: np.ndarray, V1_moving: np.ndarray, V1_fixed: np.ndarray,
                        phi: float, theta: np.ndarray, dd_phi: float, a_C: np.ndarray,
                        coef: np.ndarray) -> np.ndarray:
    """Joint torques (N m) the platform's motion puts on the arm (to be supplied by the motors).

    Parameters
    ----------
    M1 : (3, 3) array
        The arm's inertia matrix at ``theta`` (kg m^2).
    V1_moving, V1_fixed : (3,) arrays
        ``V1(theta, dtheta + e1 dPhi_C)`` and ``V1(theta, dtheta)`` (N m).
    phi : float
        Platform heading Phi_C, rad.
    theta : (3,) array
        Joint angles, rad.
    dd_phi : float
        Platform angular acceleration, rad/s^2.
    a_C : (2,) array
        Acceleration of C in the world frame, m/s^2.
    coef : (3,) array
        From :func:`moment_coefficients`.

    Returns
    -------
    (3,) array
        ``M1 e1 ddPhi_C + V1_moving - V1_fixed + Jc^T a_C``, the terms that the
        paper's Eq. 18 leaves out.
    """
    out = np.empty(3)
    psi = phi
    # Projections of a_C on u_perp(psi_k), link by link.
    proj = np.empty(3)
    for k in range(3):
        psi += theta[k]
        proj[k] = coef[k] * (-math.sin(psi) * a_C[0] + math.cos(psi) * a_C[1])
    for j in range(3):
        jc = 0.0
        for k in range(j, 3):
            jc += proj[k]
        out[j] = M1[j, 0] * dd_phi + V1_moving[j] - V1_fixed[j] + jc
    return out


def arm_reaction(phi: float, theta: np.ndarray, d_phi: float, dtheta: np.ndarray,
                 dd_phi: float, ddtheta: np.ndarray, a_C: np.ndarray, tau1: float,
                 coef: np.ndarray, m_arm: float) -> np.ndarray:
    """The arm's push on the platform as an Eq. 14-style disturbance ``f_d`` (N, N, N m).

    Parameters
    ----------
    phi, d_phi, dd_phi : float
        Platform heading (rad), its rate (rad/s) and acceleration (rad/s^2).
    theta, dtheta, ddtheta : (3,) arrays
        Joint angles (rad), rates (rad/s) and accelerations (rad/s^2).
    a_C : (2,) array
        Acceleration of C, world frame, m/s^2.
    tau1 : float
        Joint 1's motor torque, N m (it reacts on the platform about the vertical).
    coef : (3,) array
        From :func:`moment_coefficients`.
    m_arm : float
        The arm's mass, kg.

    Returns
    -------
    (3,) array
        ``[F_x, F_y, tau1]`` in W: ``F = dd c + m_arm a_C``, the force the
        platform must supply at the hinge, and the motor's reaction.
    """
    fx = m_arm * a_C[0]
    fy = m_arm * a_C[1]
    psi, w, dw = phi, d_phi, dd_phi
    for k in range(3):
        psi += theta[k]
        w += dtheta[k]
        dw += ddtheta[k]
        c, s = math.cos(psi), math.sin(psi)
        # d^2/dt^2 of a_k u(psi_k) = a_k (dw u_perp - w^2 u)
        fx += coef[k] * (-dw * s - w * w * c)
        fy += coef[k] * (dw * c - w * w * s)
    out = np.empty(3)
    out[0], out[1], out[2] = fx, fy, tau1
    return out
