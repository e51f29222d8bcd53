"""A disturbance observer for tau_1d (Eq. 18) and f_d (Eq. 14): not in the paper.

``controller.disturbance = "observer"`` puts in place of the true values of
Eqs. 22 and 38 the estimates of this observer: the residual of the controller's
own model over the last period, from the command that acted and the measured
rate change, low-pass filtered at ``gains.observer_bandwidth``::

    tau_d_hat <- tau_d_hat + g (tau_applied - M1 (dtheta_k - dtheta_k-1)/T - V1 - G1 - tau_d_hat)
    f_d_hat   <- f_d_hat + g (alpha H^-T u_applied - V dq_k - M (dq_k - dq_k-1)/T - f_d_hat)

with ``g = 1 - exp(-bandwidth T)``. With the coupling in the model
(``controller.coupling = "model"``) the coupling terms at the measured
accelerations are part of the model, and the observer estimates what remains.
"""
from __future__ import annotations

import math

from .. import coupling, kernel
from ..arm import coriolis
from ..linalg3 import add3, div3, mattvec3, matvec3, scale3, sub3
from ..platform import wheel_matrix

__all__ = ["update"]


@kernel
def update(prev_a, prev_p, y, trig, M1, V1, G1, S, C, st, ctl):
    """The observer's new estimates of tau_1d (N m) and f_d (N, N, N m), two 3-tuples.

    Parameters
    ----------
    prev_a, prev_p : 3-tuples
        The last estimates.
    y : Measurement
        This tick's (its rates, and what acted over the last period).
    trig, M1, V1, G1
        omms.kernels.arm.joint_trig of the measured angles and the model's arm terms.
    S, C : 3-tuples
        Wheel directions at the measured heading.
    st : PaperState
        The last tick's measured rates.
    ctl : Controller
    """
    mp, gains, T = ctl.model, ctl.gains, ctl.T
    th, dth, dqC, phi = y.theta, y.dtheta, y.dq_WC, y.q_WC[2]
    ga = 1.0 - math.exp(-gains.observer_bandwidth[0] * T)
    gp = 1.0 - math.exp(-gains.observer_bandwidth[1] * T)
    acc = div3(sub3(dth, st.dtheta_prev), T)
    raw_a = sub3(sub3(sub3(y.tau_applied, matvec3(M1, acc)), V1), G1)          # Eq. 18
    alpha, beta, Lp = mp.alpha, mp.beta, mp.L
    gen = mattvec3(wheel_matrix(S, C, Lp), y.u_applied)
    dv = div3(sub3(dqC, st.dq_WC_prev), T)
    raw_p = (alpha * gen[0] - 1.5 * beta * dqC[0] - mp.m * dv[0],              # Eq. 12
             alpha * gen[1] - 1.5 * beta * dqC[1] - mp.m * dv[1],
             alpha * gen[2] - 3.0 * beta * Lp * Lp * dqC[2] - mp.I * dv[2])
    if ctl.options.coupling:
        V1m = coriolis(trig, (dth[0] + dqC[2], dth[1], dth[2]), mp.m1, mp.m2, mp.m3, mp.L1,
                       mp.L2, mp.L3, mp.printed)
        coef = coupling.moment_coefficients(mp.m1, mp.m2, mp.m3, mp.L1, mp.L2, mp.L3)
        raw_a = sub3(raw_a, coupling.base_motion_torques(M1, V1m, V1, phi, th, dv[2], dv[0],
                                                         dv[1], coef))
        raw_p = sub3(raw_p, coupling.arm_reaction(phi, th, dqC[2], dth, dv[2], acc, dv[0],
                                                  dv[1], y.tau_applied[0], coef,
                                                  mp.m1 + mp.m2 + mp.m3))
    return (add3(prev_a, scale3(sub3(raw_a, prev_a), ga)),
            add3(prev_p, scale3(sub3(raw_p, prev_p), gp)))
