"""Tests of the rate estimators: rates from sampled positions, their lag, and odometry.

The spec and the analysis are omms.sensors.estimators, the estimators and odometry
the kernels of omms.kernels.estimation.

Oracles: constant-rate ramps and sinusoids with closed-form rates, a least-squares
fit of the estimate's phase (independent of the response functions), the
closed-form lags stated in the module docstring, the exact integral of a
constant body-frame velocity, the encoder model of omms.kernels.adc, and the
Python kernels for their numba-compiled twins.
"""
import math

import numpy as np
import pytest

from omms import engine
from omms.config import ConfigError, from_dict
from omms.kernels import adc, estimation
from omms.kernels.platform import wheel_directions, wheel_speeds
from omms.kernels.records import Estimator, EstimatorParams, Method
from omms.sensors import JointSensorSpec, estimators as ve

T = 0.01
K_WHEEL = JointSensorSpec().wheel_counts_per_rad   # 142000 / 2 pi counts/rad
ZERO3 = (0.0, 0.0, 0.0)


def packed(method, **kw):
    return ve.VelocityEstimatorSpec(method=method, **kw).params(T)


def _t3(v):
    """A row of up to three channels as a 3-tuple (missing channels 0)."""
    v = [float(x) for x in v]
    return tuple(v + [0.0] * (3 - len(v)))


def run(vp, z, K=estimation):
    """Estimates for the position samples z (n, channels <= 3), starting from rest."""
    nc = z.shape[1]
    est = Estimator(_t3(z[0]), ZERO3)
    out = np.zeros_like(z)
    for k in range(1, z.shape[0]):
        rate, est = K.rate_estimator_step(est, _t3(z[k]), vp)
        out[k] = rate[:nc]
    return out


def closed_form_lag(method, tau=0.02, omega_n=100.0):
    """The lags stated in the module docstring."""
    if method == "difference":
        return T / 2
    if method == "lowpass":
        p = math.exp(-T / tau)
        return T / 2 + T * p / (1 - p)
    p = math.exp(-omega_n * T)
    return T / 2 + 2 * T * p / (1 - p)


@pytest.mark.parametrize("method", ve.ESTIMATORS)
def test_constant_rate_ramp_is_exact_after_settling(method):
    """Oracle: z = z0 + w t has rate w; every estimator converges to it (1e-11 after 0.6 s)."""
    t = np.arange(201) * T
    w = np.array([0.15, -0.38, 0.68])
    z = 0.3 + t[:, None] * w
    est = run(packed(method), z)
    np.testing.assert_allclose(est[60:], np.broadcast_to(w, est[60:].shape), atol=1e-11)


@pytest.mark.parametrize("method", ["difference", "lowpass"])
def test_encoder_quantised_ramp_within_one_count_per_period(method):
    """Counts of a 0.15 rad/s wheel (33.9 counts per period): each difference is within one
    count per period of the rate, 1/(k T) = 4.4 mrad/s, and so is any low-pass of them; the
    mean over 2 s is exact to 1/(k * 2 s)."""
    t = np.arange(401) * T
    ang = 0.15 * t
    counts = np.array([adc.encoder_count(a, 0.0, K_WHEEL, 0.37) for a in ang])
    z = np.array([adc.encoder_angle(c, 0.0, K_WHEEL) for c in counts])[:, None]
    est = run(packed(method), z)[:, 0]
    settled = est[100:]
    assert np.all(np.abs(settled - 0.15) <= 1.0 / (K_WHEEL * T) + 1e-12)
    assert abs(np.mean(est[201:401]) - 0.15) <= 1.0 / (K_WHEEL * 2.0) + 1e-12
    if method == "lowpass":
        d = run(packed("difference"), z)[100:, 0]
        assert np.std(settled - 0.15) < 0.8 * np.std(d - 0.15)


@pytest.mark.parametrize("method", ve.ESTIMATORS)
@pytest.mark.parametrize("omega", [0.5, 2.0, 20.0])
def test_sinusoid_follows_the_stated_response_and_lag(method, omega):
    """z = A sin(w t).  After settling, the estimate is Im(H(w) j w A e^{j w t}) to 1e-9 (H the
    module's response function); a least-squares fit of its phase gives the lag
    -arg(H)/w, which at w = 0.5 rad/s equals the closed-form lag of the docstring to 0.1 %."""
    A = 0.2
    t = np.arange(int(20.0 / T) + 1) * T
    vp = packed(method)
    est = run(vp, (A * np.sin(omega * t))[:, None])[:, 0]
    H = ve.estimator_response(omega, vp)
    keep = t > 5.0
    expect = (H * 1j * omega * A * np.exp(1j * omega * t)).imag
    np.testing.assert_allclose(est[keep], expect[keep], atol=1e-9 * A * omega)
    M = np.column_stack([np.cos(omega * t[keep]), np.sin(omega * t[keep])])
    c, s = np.linalg.lstsq(M, est[keep], rcond=None)[0]
    gain, phase = math.hypot(c, s) / (A * omega), math.atan2(-s, c)
    assert gain == pytest.approx(abs(H), rel=1e-9)
    assert -phase / omega == pytest.approx(-np.angle(H) / omega, rel=1e-7)
    if omega == 0.5:
        assert -phase / omega == pytest.approx(closed_form_lag(method), rel=1e-3)
        assert ve.low_frequency_lag(vp) == pytest.approx(closed_form_lag(method), rel=1e-5)


def test_difference_response_is_a_half_period_delay():
    """Oracle: (1 - e^{-jwT})/(jwT) = sinc(wT/2) e^{-jwT/2}."""
    for w in (0.1, 3.0, 60.0):
        H = ve.difference_response(w, T)
        assert abs(H) == pytest.approx(math.sin(w * T / 2) / (w * T / 2), rel=1e-12)
        assert np.angle(H) == pytest.approx(-w * T / 2, rel=1e-12)


def test_stated_lags_at_the_defaults():
    """The numbers quoted in docs/sensors.md: 5 ms, 20.4 ms, 16.6 ms."""
    assert ve.low_frequency_lag(packed("difference")) == pytest.approx(0.005, rel=1e-6)
    assert ve.low_frequency_lag(packed("lowpass")) == pytest.approx(0.02041, abs=1e-5)
    assert ve.low_frequency_lag(packed("alpha_beta")) == pytest.approx(0.01664, abs=1e-5)


def test_alpha_beta_gains_place_a_double_pole():
    """Oracle: numpy's roots of z^2 - (2 - alpha - beta) z + (1 - alpha)."""
    for wn in (20.0, 100.0):
        a, b = ve.alpha_beta_gains(wn, T)
        roots = np.roots([1.0, -(2 - a - b), 1 - a])
        np.testing.assert_allclose(roots, [math.exp(-wn * T)] * 2, atol=1e-7)


def test_lowpass_coefficient_is_the_zoh_discretisation():
    """Oracle: the step response of 1/(tau s + 1) sampled every T is 1 - exp(-k T / tau).

    The low-pass estimator fed a unit-rate ramp from rest sees a unit step of its
    difference rate, so its estimate is the low-pass's step response."""
    a = ve.lowpass_coefficient(0.02, T)
    vp = packed("lowpass", tau=0.02)
    assert vp.a == a
    est = Estimator(ZERO3, ZERO3)
    for k in range(1, 11):
        y, est = estimation.rate_estimator_step(est, (k * T, k * T, k * T), vp)
        assert y[0] == pytest.approx(1 - math.exp(-k * T / 0.02), rel=1e-12)


# --------------------------------------------------------------------------- odometry


def test_odometry_exact_for_translation_and_bounded_for_turning():
    """Oracle: constant body velocity v_P and yaw rate w: the exact step is
    R(Phi + wT/2) v_P T sinc(wT/2); the mid-point rule errs by (wT)^2/24 of the step.
    Wheel angle increments are wheel_speeds(0, [v_P, w]) T (Eq. 6 in the body frame)."""
    L, r = 0.18, 0.04
    for w in (0.0, 0.5):
        v_P = np.array([0.02, 0.01])
        S, C = wheel_directions(0.0)
        dwheel = tuple(z * T for z in wheel_speeds(S, C, (v_P[0], v_P[1], w), L, r))
        q = np.array([0.4, 0.4, 0.3])
        q1 = np.array(estimation.odometry_step(tuple(q), dwheel, L, r))
        mid = q[2] + 0.5 * w * T
        c, s = math.cos(mid), math.sin(mid)
        f = 1.0 if w == 0 else math.sin(w * T / 2) / (w * T / 2)
        exact = q[:2] + T * f * np.array([c * v_P[0] - s * v_P[1], s * v_P[0] + c * v_P[1]])
        assert q1[2] == pytest.approx(q[2] + w * T, abs=1e-15)
        step = np.linalg.norm(v_P) * T
        err = np.linalg.norm(q1[:2] - exact)
        assert err <= step * ((w * T) ** 2 / 24 * 1.01) + 1e-17


# --------------------------------------------------------------------------- spec and numba


def test_spec_validation_and_pack():
    with pytest.raises(ConfigError, match="method"):
        from_dict(ve.VelocityEstimatorSpec, {"method": "kalman"})
    with pytest.raises(ConfigError, match="tau"):
        from_dict(ve.VelocityEstimatorSpec, {"tau": 0.0})
    vp = packed("lowpass", tau=0.05)
    assert isinstance(vp, EstimatorParams)
    assert type(vp.method) is int and all(type(v) is float for v in vp[1:])
    assert vp.method == Method.LOWPASS and vp.T == T
    assert vp.a == pytest.approx(1 - math.exp(-0.2))


def test_hot_functions_compile_with_numba_and_agree():
    nb = engine.get("compiled").estimation
    rng = np.random.default_rng(0)
    z = np.cumsum(rng.normal(0.0, 0.01, (30, 3)), axis=0)
    for method in ve.ESTIMATORS:
        vp = packed(method)
        st_py = st_nb = Estimator(_t3(z[0]), ZERO3)
        for k in range(1, 30):
            r_nb, st_nb = nb.rate_estimator_step(st_nb, _t3(z[k]), vp)
            r_py, st_py = estimation.rate_estimator_step(st_py, _t3(z[k]), vp)
            np.testing.assert_allclose(r_nb, r_py, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(np.array(st_nb), np.array(st_py), rtol=1e-13, atol=1e-13)
    q, dw = (0.1, 0.2, 0.3), _t3(rng.normal(0.0, 0.01, 3))
    np.testing.assert_allclose(nb.odometry_step(q, dw, 0.18, 0.04),
                               estimation.odometry_step(q, dw, 0.18, 0.04), rtol=0, atol=1e-15)
