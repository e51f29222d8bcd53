"""Rate estimates from sampled position readings (encoder counts, potentiometers), and odometry.

The controllers need joint rates ``dtheta`` and the platform velocity ``dq_WC``;
the robot measures only angles, every ``T`` seconds (10 ms, Section 4.4). Three
estimators (:class:`~omms.kernels.records.EstimatorParams`; their frequency
responses and lags are in omms.sensors.estimators and docs/sensors.md):

============  ===================================================
method        estimate at sample k
============  ===================================================
difference    ``d_k = (z_k - z_{k-1}) / T``
lowpass       ``y_k = y_{k-1} + a (d_k - y_{k-1})``, ``a = 1 - exp(-T/tau)``
alpha_beta    predict ``x + T v``, correct by ``alpha`` and ``beta / T``
============  ===================================================

An :class:`~omms.kernels.records.Estimator` holds, per channel, the last position
(difference, lowpass) or the position estimate (alpha-beta), and the rate estimate.
"""
from __future__ import annotations

from . import kernel
from .linalg3 import matvec3
from .platform import wheel_directions, wheel_matrix_inverse
from .records import Estimator, Method

__all__ = ["rate_estimator_step", "odometry_step"]


@kernel
def rate_estimator_step(est, z, ep):
    """One estimator step at a sample instant.

    Parameters
    ----------
    est : Estimator
        The estimator's state.
    z : 3-tuple
        Positions sampled now (rad or m).
    ep : EstimatorParams

    Returns
    -------
    rate : 3-tuple
        Rate estimate, unit of ``z`` per second.
    est : Estimator
        The new state.
    """
    T = ep.T
    if ep.method == Method.ALPHA_BETA:
        # predict x + T v; correct with the residual r = z - x_p
        x, v = est.pos, est.rate
        xp = (x[0] + T * v[0], x[1] + T * v[1], x[2] + T * v[2])
        r = (z[0] - xp[0], z[1] - xp[1], z[2] - xp[2])
        g = ep.beta / T
        x_new = (xp[0] + ep.alpha * r[0], xp[1] + ep.alpha * r[1], xp[2] + ep.alpha * r[2])
        v_new = (v[0] + g * r[0], v[1] + g * r[1], v[2] + g * r[2])
        return v_new, Estimator(x_new, v_new)
    zp = est.pos
    d = ((z[0] - zp[0]) / T, (z[1] - zp[1]) / T, (z[2] - zp[2]) / T)
    if ep.method == Method.LOWPASS:
        y = est.rate
        a = ep.a
        d = (y[0] + a * (d[0] - y[0]), y[1] + a * (d[1] - y[1]), y[2] + a * (d[2] - y[2]))
    return d, Estimator(z, d)


@kernel
def odometry_step(q_WC, dwheel, L: float, r: float):
    """Dead reckoning of the platform over one period from the wheel encoders.

    Parameters
    ----------
    q_WC : 3-tuple
        Platform posture ``[X_C, Y_C, Phi_C]`` in W at the previous sample, m, m, rad.
    dwheel : 3-tuple
        Wheel-angle increments since then (encoder angles), rad.
    L, r : float
        Wheel distance from C and wheel radius (Table 1), m.

    Returns
    -------
    3-tuple
        ``q_WC`` now (m, m, rad, W): Eq. 7 integrated with the mid-point heading,
        ``dq = r H(Phi_C + dPhi/2) dwheel``, ``dPhi = r sum(dwheel) / (3 L)``.
        Exact for translation; for a constant body velocity and yaw rate w it errs
        by ``(w T)^2 / 24`` of the step.
    """
    dphi = r * (dwheel[0] + dwheel[1] + dwheel[2]) / (3.0 * L)
    S, C = wheel_directions(q_WC[2] + 0.5 * dphi)
    v = matvec3(wheel_matrix_inverse(S, C, L), dwheel)
    return (q_WC[0] + r * v[0], q_WC[1] + r * v[1], q_WC[2] + dphi)
