"""Three-link SCARA-type arm: kinematics (Eqs. 16-17) and dynamics (Eq. 18, appendix).

Joint angles ``theta = [theta1, theta2, theta3]`` (rad) are measured in the
platform frame P, about vertical axes through the arm base, which sits at the
platform centre C.  ``p_PE`` is the position of the end-effector E in P (m) and
``phi_PE = theta1 + theta2 + theta3`` the direction of link 3 in P (rad).

Two dynamics variants exist (``dynamics`` of :class:`omms.model.params.ArmParams`):

``derived``
    Lagrange's equations for point masses at the link centres (assumption 2);
    the joint axes are vertical, so gravity does no work: ``G1 = 0``.
``printed``
    The appendix exactly as printed (``L1 = L2 = L3 = Lo``), with its gravity
    vector.  Its inertia matrix is not positive definite everywhere.

docs/paper-notes.md lists every difference between the two, term by term.
"""
from __future__ import annotations

import math

from . import kernel
from .linalg3 import solve3

__all__ = ["link_vectors", "fk_local", "jacobian", "jacobian_det", "joint_trig",
           "mass_matrix", "coriolis", "gravity", "mass_matrix_derived", "coriolis_derived",
           "mass_matrix_printed", "coriolis_printed", "gravity_printed", "joint_accelerations"]

# Angles enter through link_vectors (kinematics) and joint_trig (dynamics), so a
# caller that needs several quantities computes them once. Matrices are row-major
# 9-tuples (omms.kernels.linalg3).


@kernel
def link_vectors(theta, L1: float, L2: float, L3: float):
    """``(X, Y, theta123)``: the links as vectors in P (m) and link 3's direction (rad).

    ``X = (L1 cos t1, L2 cos t12, L3 cos t123)``, ``Y`` likewise with sines, where
    ``t1 = theta1``, ``t12 = t1 + theta2``, ``t123 = t12 + theta3``.
    """
    t1 = theta[0]
    t12 = t1 + theta[1]
    t123 = t12 + theta[2]
    return ((L1 * math.cos(t1), L2 * math.cos(t12), L3 * math.cos(t123)),
            (L1 * math.sin(t1), L2 * math.sin(t12), L3 * math.sin(t123)), t123)


@kernel
def fk_local(X, Y, t123: float):
    """``1q_E = [x_E, y_E, phi_E]`` of Eq. 16: E in the platform frame (m, m, rad).

    From :func:`link_vectors`.
    """
    return (X[0] + X[1] + X[2], Y[0] + Y[1] + Y[2], t123)


@kernel
def jacobian(X, Y):
    """Jacobian ``J`` of Eq. 17 (9-tuple): ``d(1q_E)/dt = J dtheta`` in P. From :func:`link_vectors`."""
    return (-Y[2] - Y[1] - Y[0], -Y[2] - Y[1], -Y[2],
            X[2] + X[1] + X[0], X[2] + X[1], X[2],
            1.0, 1.0, 1.0)


@kernel
def jacobian_det(theta, L1: float, L2: float) -> float:
    """``det J = L1 L2 sin(theta2)`` (m^2): zero when links 1 and 2 are aligned (after Eq. 21)."""
    return L1 * L2 * math.sin(theta[1])


@kernel
def joint_trig(theta):
    """``(c2, c3, c23, s2, s3, s23)``: cosines and sines of theta2, theta3 and theta2 + theta3.

    The inertia matrix and the Coriolis terms depend on the joint angles only through these.
    Two sines and cosines; those of theta2 + theta3 by the angle-sum formulas (equal
    to the direct ones within rounding, and a third cheaper in the plant).
    """
    c2, s2 = math.cos(theta[1]), math.sin(theta[1])
    c3, s3 = math.cos(theta[2]), math.sin(theta[2])
    return (c2, c3, c2 * c3 - s2 * s3, s2, s3, s2 * c3 + c2 * s3)


@kernel
def _derived_coefficients(m1, m2, m3, L1, L2, L3):
    # Constant parts of M and the amplitudes of its cos(theta2), cos(theta2+theta3)
    # and cos(theta3) terms (see module docstring and tests/test_arm.py).
    a2 = (0.5 * m2 + m3) * L1 * L2
    a23 = 0.5 * m3 * L1 * L3
    a3 = 0.5 * m3 * L2 * L3
    k33 = 0.25 * m3 * L3 * L3
    k22 = 0.25 * m2 * L2 * L2 + m3 * L2 * L2 + k33
    k11 = 0.25 * m1 * L1 * L1 + m2 * L1 * L1 + m3 * L1 * L1 + k22
    return k11, k22, k33, a2, a23, a3


@kernel
def mass_matrix_derived(trig, m1, m2, m3, L1, L2, L3):
    """Inertia matrix ``M1(theta)`` from Lagrange's equations (point masses), kg m^2.

    ``trig`` from :func:`joint_trig`.
    """
    k11, k22, k33, a2, a23, a3 = _derived_coefficients(m1, m2, m3, L1, L2, L3)
    c2, c3, c23 = trig[0], trig[1], trig[2]
    M00 = k11 + 2.0 * a2 * c2 + 2.0 * a23 * c23 + 2.0 * a3 * c3
    M01 = k22 + a2 * c2 + a23 * c23 + 2.0 * a3 * c3
    M02 = k33 + a23 * c23 + a3 * c3
    M11 = k22 + 2.0 * a3 * c3
    M12 = k33 + a3 * c3
    return (M00, M01, M02, M01, M11, M12, M02, M12, k33)


@kernel
def coriolis_derived(trig, dtheta, m1, m2, m3, L1, L2, L3):
    """Centripetal and Coriolis torques ``V1(theta, dtheta)`` (N m) from the same Lagrangian.

    ``V1_i = sum_jk (dM_ij/dtheta_k - 1/2 dM_jk/dtheta_i) dtheta_j dtheta_k``;
    M depends on theta2 and theta3 only.
    """
    _, _, _, a2, a23, a3 = _derived_coefficients(m1, m2, m3, L1, L2, L3)
    s2, s3, s23 = trig[3], trig[4], trig[5]
    # dM/dtheta2 and dM/dtheta3 (symmetric), upper triangle entries.
    d2_11 = -2.0 * a2 * s2 - 2.0 * a23 * s23
    d2_12 = -a2 * s2 - a23 * s23
    d2_13 = -a23 * s23
    d3_11 = -2.0 * a23 * s23 - 2.0 * a3 * s3
    d3_12 = -a23 * s23 - 2.0 * a3 * s3
    d3_13 = -a23 * s23 - a3 * s3
    d3_22 = -2.0 * a3 * s3
    d3_23 = -a3 * s3
    w1, w2, w3 = dtheta[0], dtheta[1], dtheta[2]
    # Mdot = dM2 * w2 + dM3 * w3
    md11 = d2_11 * w2 + d3_11 * w3
    md12 = d2_12 * w2 + d3_12 * w3
    md13 = d2_13 * w2 + d3_13 * w3
    md22 = d3_22 * w3
    md23 = d3_23 * w3
    mdw0 = md11 * w1 + md12 * w2 + md13 * w3
    mdw1 = md12 * w1 + md22 * w2 + md23 * w3
    mdw2 = md13 * w1 + md23 * w2
    q2 = d2_11 * w1 * w1 + 2.0 * d2_12 * w1 * w2 + 2.0 * d2_13 * w1 * w3
    q3 = (d3_11 * w1 * w1 + 2.0 * d3_12 * w1 * w2 + 2.0 * d3_13 * w1 * w3
          + d3_22 * w2 * w2 + 2.0 * d3_23 * w2 * w3)
    return (mdw0, mdw1 - 0.5 * q2, mdw2 - 0.5 * q3)


@kernel
def mass_matrix_printed(trig, m1, m2, m3, Lo):
    """``M1`` exactly as printed in the appendix (symmetric, not always positive definite)."""
    L2o = Lo * Lo
    c2, c3, c23 = trig[0], trig[1], trig[2]
    M00 = ((m1 + 5 * m2 + 9 * m3) * L2o / 4 + (m2 / 2 + m3) * L2o * c2
           + m3 * L2o * c23 + m3 * L2o * c3)
    M01 = (m2 / 2 + m3) * L2o * c2 + m3 / 2 * L2o * c23 + m3 * L2o * c3
    M02 = m3 / 2 * L2o * c23 + m3 / 2 * L2o * c3
    M11 = (m2 / 4 + m3) * L2o + m3 / 4 * L2o + m3 * L2o * c3
    M12 = m3 / 2 * L2o * c3
    M22 = m3 / 4 * L2o
    return (M00, M01, M02, M01, M11, M12, M02, M12, M22)


@kernel
def coriolis_printed(trig, dtheta, m1, m2, m3, Lo):
    """``V1`` exactly as printed in the appendix (V11, V21, V31), N m."""
    L2o = Lo * Lo
    s2, s3, s23 = trig[3], trig[4], trig[5]
    w1, w2, w3 = dtheta[0], dtheta[1], dtheta[2]
    h = m3 / 2 * L2o
    v1 = (-(m2 / 2 + m3) * L2o * (2 * w1 * w2 + w2 * w2) * s2
          - h * (2 * w1 * w2 + 2 * w1 * w3 + 2 * w2 * w3 + w2 * w2 + w3 * w3) * s23
          - h * (2 * w1 * w3 + 2 * w2 * w3 + w3 * w3) * s3)
    v2 = (-(m2 / 2 + m3) * L2o * w1 * w2 * s2
          - h * (w1 * w2 + w1 * w3) * s23
          - h * (2 * w1 * w3 + 2 * w2 * w3 + w3 * w3) * s3)
    v3 = (-h * (w1 * w2 + w1 * w3) * s23
          - h * (w1 * w3 + w2 * w3) * s3
          + h * (w1 * w1 + w1 * w2 + w1 * w3) * s23
          + h * (w1 * w1 + w2 * w2 + 2 * w1 * w2 + w1 * w3 + w2 * w3) * s3)
    return (v1, v2, v3)


@kernel
def gravity_printed(theta, m1, m2, m3, Lo, g):
    """``G1`` as printed (an arm moving in a vertical plane), N m."""
    t1 = theta[0]
    t12 = t1 + theta[1]
    t123 = t12 + theta[2]
    return ((m1 / 2 + m2 + m3) * g * Lo * math.cos(t1)
            + (m2 / 2 + m3) * g * Lo * math.cos(t12) + m3 / 2 * g * Lo * math.cos(t123),
            (m2 / 2 + m3) * g * Lo * math.cos(t12) + m3 / 2 * g * Lo * math.cos(t123),
            m3 / 2 * g * Lo * math.cos(t123))


@kernel
def mass_matrix(trig, m1, m2, m3, L1, L2, L3, printed: bool):
    """``M1(theta)`` of Eq. 18 (kg m^2, 9-tuple) of the selected variant, from :func:`joint_trig`."""
    if printed:
        return mass_matrix_printed(trig, m1, m2, m3, L1)
    return mass_matrix_derived(trig, m1, m2, m3, L1, L2, L3)


@kernel
def coriolis(trig, dtheta, m1, m2, m3, L1, L2, L3, printed: bool):
    """``V1(theta, dtheta)`` of Eq. 18 (N m) of the selected variant, from :func:`joint_trig`."""
    if printed:
        return coriolis_printed(trig, dtheta, m1, m2, m3, L1)
    return coriolis_derived(trig, dtheta, m1, m2, m3, L1, L2, L3)


@kernel
def gravity(theta, m1, m2, m3, L1, g, printed: bool):
    """``G1(theta)`` of Eq. 18 (N m) of the selected variant (zero for the derived SCARA model)."""
    if printed:
        return gravity_printed(theta, m1, m2, m3, L1, g)
    return (0.0, 0.0, 0.0)


@kernel(inline=True)
def joint_accelerations(theta, dtheta, tau, m1, m2, m3, L1, L2, L3, g, printed: bool):
    """``ddtheta`` (rad/s^2) solving Eq. 18, ``M1 ddtheta = tau - V1 - G1`` (tau includes -tau_1d)."""
    trig = joint_trig(theta)
    M = mass_matrix(trig, m1, m2, m3, L1, L2, L3, printed)
    V = coriolis(trig, dtheta, m1, m2, m3, L1, L2, L3, printed)
    if printed:
        G = gravity_printed(theta, m1, m2, m3, L1, g)
        rhs = (tau[0] - V[0] - G[0], tau[1] - V[1] - G[1], tau[2] - V[2] - G[2])
    else:
        rhs = (tau[0] - V[0], tau[1] - V[1], tau[2] - V[2])
    return solve3(M, rhs)
