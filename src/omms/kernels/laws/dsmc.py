"""The differential sliding-mode controller (DSMC) of the platform, Eqs. 33-40 and 45.

The platform moves so that the end-effector E sits at the target point P of the
desired arm posture (Eq. 33): the posture error ``e`` (Eq. 34) and its rate
(Eq. 35) form the sliding surface ``S = de + k e`` (Eq. 37). With the voltages of
Eq. 38 the platform's Eq. 12 becomes ``ddq_C - ddq_E = eta`` (Eq. 39), and ``eta``
of Eq. 40 (Eq. 45 with the boundary layer) makes ``S`` obey
``dS/dt = -Q S - P sat(S/delta)`` (Eq. 42; tests/test_reaching_laws.py).
"""
from __future__ import annotations

from .. import kernel
from ..linalg3 import add3, div3, mattvec3, mul3, sub3
from ..platform import wheel_matrix_inverse
from ..records import OmegaDot, QddRef
from .sliding import switch

__all__ = ["surface", "reference_acceleration", "auxiliary_input", "generalized_force",
           "voltages"]


@kernel
def surface(de, e, k):
    """``S = de + k e`` (m/s, m/s, rad/s), Eq. 37."""
    return add3(de, mul3(k, e))                                                # Eq. 37


@kernel
def reference_acceleration(mode: int, A_R, V_E, V_E_prev, started: bool, T: float):
    """The reference acceleration ``ddq_E`` of Eq. 38 (W), by the QddRef ``mode``.

    ``REFERENCE``: the reference's own (the path's); ``DIFFERENCE``: the measured
    ``V_E`` differenced over the last period; ``ZERO``.
    """
    if mode == QddRef.REFERENCE:
        return A_R
    if mode == QddRef.DIFFERENCE and started:
        return div3(sub3(V_E, V_E_prev), T)
    return (0.0, 0.0, 0.0)


@kernel
def auxiliary_input(S, e, de, k, Q, P, delta: float, mode: int, p_P, omega_c: float,
                    qdd_ref, omega_mode: int, omega_prev: float, started: bool, T: float,
                    c_C: float, s_C: float):
    """``eta = G^-1 (Q S + P sat(S, delta) + Delta_1)`` (W), Eq. 45 (Eq. 40 with sign).

    Parameters
    ----------
    S, e, de : 3-tuples
        Eq. 37's surface and Eqs. 34-35's error and rate.
    k, Q, P : 3-tuples
        Gains k4..k6, Q4..Q6, P4..P6.
    delta : float
        Eq. 46's boundary layer; ``mode`` the Switching.
    p_P : 3-tuple
        The target point in P (Eq. 33): ``e + p_P`` is E's position in P, ``D`` of
        Eqs. 35-36 generalised to any desired posture.
    omega_c : float
        Measured platform yaw rate, rad/s.
    qdd_ref : 3-tuple
        Eq. 38's reference acceleration.
    omega_mode : int
        OmegaDot: what stands for d(omega_c)/dt in Delta_1.
    omega_prev, started, T
        Last yaw rate (rad/s), whether it exists, control period (s).
    c_C, s_C : float
        cos and sin of the measured Phi_C (G of Eq. 34).

    Returns
    -------
    eta : 3-tuple
        m/s^2, m/s^2, rad/s^2, in W.
    domega : float
        The d(omega_c)/dt used in Delta_1, rad/s^2.

    Notes
    -----
    Row 3 of ``G^-1`` is ``[0 0 1]`` and row 3 of Delta_1 has no ``domega_c``, so
    ``eta3`` is known first and fixes the platform's commanded angular acceleration
    (``COMMANDED``: ``ddq_E,3 + eta3``).
    """
    eta3 = Q[2] * S[2] + P[2] * switch(S[2], delta, mode) + k[2] * de[2]      # Eq. 45, row 3
    if omega_mode == OmegaDot.COMMANDED:
        domega = qdd_ref[2] + eta3
    elif omega_mode == OmegaDot.DIFFERENCE and started:
        domega = (omega_c - omega_prev) / T
    else:
        domega = 0.0
    om = omega_c
    ax, ay = e[0] + p_P[0], e[1] + p_P[1]
    # Delta_1 of Eq. 40: the rotating-frame terms of Eq. 36's dd e (with ax, ay for
    # e4 and e5 + D) plus k de.
    d1 = domega * ay + 2.0 * om * de[1] + om * om * ax + k[0] * de[0]          # Eqs. 36, 40
    d2 = -domega * ax - 2.0 * om * de[0] + om * om * ay + k[1] * de[1]         # Eqs. 36, 40
    z0 = Q[0] * S[0] + P[0] * switch(S[0], delta, mode) + d1                   # Eq. 45
    z1 = Q[1] * S[1] + P[1] * switch(S[1], delta, mode) + d2
    return (c_C * z0 - s_C * z1, s_C * z0 + c_C * z1, eta3), domega            # G^-1 (...)


@kernel
def generalized_force(acc, dq_WC, model):
    """``M acc + V dq_WC`` (N, N, N m), W: Eq. 38 multiplied by ``alpha H^-T`` (Eq. 13).

    ``acc = ddq_E + eta`` is the acceleration Eq. 39 gives the platform; ``model``
    the controller's Robot (m, I, beta, L).
    """
    beta, Lp = model.beta, model.L
    return (model.m * acc[0] + 1.5 * beta * dq_WC[0],                          # Eqs. 13, 38
            model.m * acc[1] + 1.5 * beta * dq_WC[1],
            model.I * acc[2] + 3.0 * beta * Lp * Lp * dq_WC[2])


@kernel
def voltages(gen, S, C, model):
    """``u = H^T gen / alpha`` (V): the voltages of Eq. 38 from its generalized force.

    ``gen`` is :func:`generalized_force` plus the disturbance term (``f_d``: then
    ``H^T f_d / alpha = u_d`` of Eq. 13) and whatever else the model adds; ``S, C``
    the wheel directions at the measured heading.
    """
    return div3(mattvec3(wheel_matrix_inverse(S, C, model.L), gen), model.alpha)  # Eq. 38
