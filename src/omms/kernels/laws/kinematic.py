"""The kinematic controller (KC) of the arm, Eq. 21.

It turns the tracking error ``e_o`` (Eq. 19) into the joint rates ``dtheta_d``
under which Eq. 29, ``de_o/dt = -K e_o``, holds whatever the platform does.
"""
from __future__ import annotations

from .. import kernel
from ..linalg3 import solve3
from ..records import PhiDotE

__all__ = ["DET_J_MIN", "desired_rates"]

#: |det J| below this (m^2) means the Jacobian of Eq. 17 is singular.
DET_J_MIN = 1e-8


@kernel
def desired_rates(kin, V_R, dq_WC, K, phi_dot_E: int):
    """``dtheta_d`` of Eq. 21 (rad/s), zero where the Jacobian is singular.

    Parameters
    ----------
    kin : Kinematics
        The measured kinematics (omms.kernels.endeffector.kinematics).
    V_R : 3-tuple
        The reference's velocity in W.
    dq_WC : 3-tuple
        The measured platform velocity in W.
    K : 3-tuple
        Gains k1..k3, 1/s.
    phi_dot_E : int
        PhiDotE: the Phi_E rate inside dA/dt A^-1.

    Notes
    -----
    ``dtheta_d = J^-1 Rot^-1 [A^-1 (dA/dt A^-1 + K) e_o + V_R - V_C - W_C x Rot p_PE]``:
    the bracket is the end-effector velocity that makes Eq. 29 hold, less the part
    the platform's motion already gives (Eq. 15).
    """
    eo = kin.e_o
    cE, sE, cC, sC = kin.c_E, kin.s_E, kin.c_C, kin.s_C
    if phi_dot_E == PhiDotE.COMMANDED:
        # The Phi_E rate that Eq. 21 itself commands (row 3 of Eq. 29): it makes
        # dA/dt A^-1 exact whenever the arm follows dtheta_d, without an algebraic loop.
        phidot_E = V_R[2] + K[2] * eo[2]
    else:
        phidot_E = kin.V_WE[2]
    # (dA/dt A^-1 + K) e_o, in the end-effector frame                          # Eq. 21
    w0 = phidot_E * eo[1] + K[0] * eo[0]
    w1 = -phidot_E * eo[0] + K[1] * eo[1]
    w2 = K[2] * eo[2]
    # A^-1 (...) + V_R: the end-effector velocity Eq. 29 asks for, in W         # Eq. 21
    VE_des = (V_R[0] + cE * w0 - sE * w1, V_R[1] + sE * w0 + cE * w1, V_R[2] + w2)
    pE = kin.p_PE
    rx, ry = cC * pE[0] - sC * pE[1], sC * pE[0] + cC * pE[1]
    om = dq_WC[2]
    # less V_C and W_C x (Rot p_PE) (Eq. 15), rotated into P by Rot^-1         # Eq. 21
    gx = VE_des[0] - dq_WC[0] + om * ry
    gy = VE_des[1] - dq_WC[1] - om * rx
    local = (cC * gx + sC * gy, -sC * gx + cC * gy, VE_des[2] - om)
    if abs(kin.detJ) > DET_J_MIN:
        return solve3(kin.J, local)                                            # Eq. 21: J^-1
    return (0.0, 0.0, 0.0)
