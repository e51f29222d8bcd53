"""The integral sliding-mode controller (ISMC) of the arm, Eqs. 22-26 and 44.

With ``tau_M`` of Eq. 22 the arm's Eq. 18 becomes ``ddtheta - ddtheta_d = mu``
(Eq. 23), and ``mu`` of Eq. 26 (Eq. 44 with the boundary layer) makes the
integral sliding surface ``S_v`` obey ``dS_v/dt = -Q_v S_v - P_v sat(S_v/delta)``
(Eqs. 30-31; tests/test_reaching_laws.py checks this along a run).
"""
from __future__ import annotations

from .. import kernel
from ..linalg3 import add3, matvec3, mul3, scale3, sub3
from .sliding import switch

__all__ = ["velocity_error", "surface", "auxiliary_input", "torque", "integral"]


@kernel
def velocity_error(dtheta, dtheta_d):
    """``e_v = dtheta - dtheta_d`` (rad/s), Eq. 24."""
    return sub3(dtheta, dtheta_d)                                              # Eq. 24


@kernel
def surface(e_v, Kv, Iv):
    """``S_v = e_v + K_v int e_v dt`` (rad/s), Eq. 25; ``Iv`` the integral (rad)."""
    return add3(e_v, mul3(Kv, Iv))                                             # Eq. 25


@kernel
def auxiliary_input(Sv, e_v, Qv, Pv, Kv, delta: float, mode: int):
    """``mu = -Q_v S_v - P_v sat(S_v, delta) - K_v e_v`` (rad/s^2), Eq. 44 (Eq. 26 with sign).

    ``mode`` is the Switching of the run.
    """
    return (-Qv[0] * Sv[0] - Pv[0] * switch(Sv[0], delta, mode) - Kv[0] * e_v[0],  # Eq. 44
            -Qv[1] * Sv[1] - Pv[1] * switch(Sv[1], delta, mode) - Kv[1] * e_v[1],
            -Qv[2] * Sv[2] - Pv[2] * switch(Sv[2], delta, mode) - Kv[2] * e_v[2])


@kernel
def torque(M1, V1, G1, ddtheta_d, mu):
    """``tau_M = M1 (ddtheta_d + mu) + V1 + G1`` (N m), Eq. 22 without its tau_1d term.

    The caller adds the disturbance term (known or estimated) where the law uses one.
    """
    return add3(add3(matvec3(M1, add3(ddtheta_d, mu)), V1), G1)               # Eq. 22


@kernel
def integral(Iv, e_v, T: float, hold, started: bool, anti_windup: bool):
    """The integral of Eq. 25 one period on: ``Iv + e_v T`` (rad).

    With ``anti_windup`` (conditional integration) a joint whose torque the
    actuators clipped during the last period (``hold[i]``, the clip flags of tau1..3)
    keeps its integral.
    """
    new = add3(Iv, scale3(e_v, T))                                             # Eq. 25
    if anti_windup and started:
        return (Iv[0] if hold[0] else new[0], Iv[1] if hold[1] else new[1],
                Iv[2] if hold[2] else new[2])
    return new
