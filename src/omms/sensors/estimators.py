"""Rate estimates from sampled position readings (encoder counts, potentiometers), and odometry.

The controllers need joint rates ``dtheta`` and the platform velocity
``dq_WC``; the robot measures only angles, every ``T`` seconds (10 ms,
Section 4.4).  Three estimators, selected by :class:`VelocityEstimatorSpec`:

============  ===================================================  ==========================
method        estimate at sample k                                 low-frequency lag
============  ===================================================  ==========================
difference    ``d_k = (z_k - z_{k-1}) / T``: the mean rate over    ``T/2`` = 5 ms
              the last period; resolution one count per period
lowpass       ``y_k = y_{k-1} + a (d_k - y_{k-1})``,               ``T/2 + T p / (1 - p)``
              ``a = 1 - p``, ``p = exp(-T/tau)`` (the exact ZOH    = 20.4 ms at tau = 20 ms
              discretisation of ``1 / (tau s + 1)``)               (~= tau)
alpha_beta    alpha-beta tracker on the positions: predict         ``T/2 + 2 T p / (1 - p)``
              ``x + T v``, correct by ``alpha``, ``beta / T``;     = 16.6 ms at 100 rad/s
              double pole ``p = exp(-omega_n T)``                  (~= 2 / omega_n - T/2)
============  ===================================================  ==========================

The exact frequency responses (from position to the rate estimate, divided
by the true rate ``j omega``) are :func:`difference_response`,
:func:`lowpass_response` and :func:`alpha_beta_response`; docs/sensors.md
tabulates their gain and lag at the frequencies that matter here.  Every
estimator is exact (after it settles) on a constant-rate ramp; the lowpass
and alpha-beta estimators also average the one-count quantisation of the
difference.

The estimators themselves, and odometry, are kernels (omms.kernels.estimation);
this module holds their spec and their analysis.
"""
from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

from ..config import one_of, param, positive
from ..kernels.records import EstimatorParams, Method, enum_names

__all__ = ["ESTIMATORS", "VelocityEstimatorSpec", "lowpass_coefficient", "alpha_beta_gains",
           "difference_response", "lowpass_response", "alpha_beta_response",
           "estimator_response", "low_frequency_lag"]

ESTIMATORS = enum_names(Method)


@dataclass(frozen=True)
class VelocityEstimatorSpec:
    """How rates are estimated from sampled positions (module docstring, docs/sensors.md).

    =========  =====  ====================================================
    field      unit   meaning
    =========  =====  ====================================================
    method     -      ``difference``, ``lowpass`` or ``alpha_beta``
    tau        s      time constant of the low-pass (``lowpass``)
    omega_n    rad/s  bandwidth of the alpha-beta tracker (``alpha_beta``)
    =========  =====  ====================================================
    """

    method: str = param("difference", "", "docs/sensors.md", one_of(*ESTIMATORS))
    tau: float = param(0.02, "s", "assumption: 2 control periods", positive)
    omega_n: float = param(100.0, "rad/s", "assumption", positive)

    def params(self, T: float) -> EstimatorParams:
        """The kernels' :class:`~omms.kernels.records.EstimatorParams` for sample period ``T`` (s)."""
        alpha, beta = alpha_beta_gains(self.omega_n, T)
        return EstimatorParams(ESTIMATORS.index(self.method), float(T),
                               lowpass_coefficient(self.tau, T), alpha, beta)


def lowpass_coefficient(tau: float, T: float) -> float:
    """``a = 1 - exp(-T / tau)``: exact ZOH discretisation of ``1 / (tau s + 1)`` (tau, T in s)."""
    return 1.0 - math.exp(-T / tau)


def alpha_beta_gains(omega_n: float, T: float):
    """``(alpha, beta)`` placing both poles of the alpha-beta tracker at ``p = exp(-omega_n T)``.

    The error dynamics have characteristic polynomial ``z^2 - (2 - alpha - beta) z
    + (1 - alpha)``; ``(z - p)^2`` gives ``alpha = 1 - p^2``, ``beta = (1 - p)^2``
    (critically damped).  ``omega_n`` in rad/s, ``T`` in s.
    """
    p = math.exp(-omega_n * T)
    return 1.0 - p * p, (1.0 - p) * (1.0 - p)


# --------------------------------------------------------------------------- frequency responses


def difference_response(omega: float, T: float) -> complex:
    """Rate estimate / true rate for ``z = exp(j omega t)``: ``(1 - e^{-j w T}) / (j w T)``.

    Equals ``sinc(w T / 2) e^{-j w T / 2}``: a pure delay of ``T/2`` (omega rad/s, T s).
    """
    q = cmath.exp(-1j * omega * T)
    return (1.0 - q) / (1j * omega * T)


def lowpass_response(omega: float, T: float, a: float) -> complex:
    """:func:`difference_response` times the low-pass ``a / (1 - (1 - a) e^{-j w T})``."""
    q = cmath.exp(-1j * omega * T)
    return difference_response(omega, T) * a / (1.0 - (1.0 - a) * q)


def alpha_beta_response(omega: float, T: float, alpha: float, beta: float) -> complex:
    """Velocity estimate / true rate of the alpha-beta tracker in steady state.

    From the z-transform of the alpha-beta step (omms.kernels.estimation) with ``q = e^{-j w T}``:
    ``[1 - (1-alpha) q, -(1-alpha) T q; beta q / T, 1 - q + beta q] [X; V] = [alpha; beta/T] Z``.
    """
    q = cmath.exp(-1j * omega * T)
    a11, a12 = 1.0 - (1.0 - alpha) * q, -(1.0 - alpha) * T * q
    a21, a22 = beta * q / T, 1.0 - q + beta * q
    b1, b2 = alpha, beta / T
    det = a11 * a22 - a12 * a21
    v = (a11 * b2 - a21 * b1) / det
    return v / (1j * omega)


def estimator_response(omega: float, ep: EstimatorParams) -> complex:
    """Frequency response of the estimator ``ep`` at ``omega`` (rad/s)."""
    if ep.method == Method.ALPHA_BETA:
        return alpha_beta_response(omega, ep.T, ep.alpha, ep.beta)
    if ep.method == Method.LOWPASS:
        return lowpass_response(omega, ep.T, ep.a)
    return difference_response(omega, ep.T)


def low_frequency_lag(ep: EstimatorParams, omega: float = 1e-3) -> float:
    """Time lag (s) of the estimate behind the true rate, ``-phase / omega`` at small ``omega``.

    Closed forms (``p`` as in the module docstring): ``T/2`` (difference),
    ``T/2 + T p / (1 - p)`` (lowpass), ``T/2 + 2 T p / (1 - p)`` (alpha-beta).
    """
    return -cmath.phase(estimator_response(omega, ep)) / omega
