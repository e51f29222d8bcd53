"""Tests of the joint sensors: potentiometers through the PIC18F452's ADC, encoders, Eq. 48.

The spec is omms.sensors.joints (JointSensorSpec), the models are the kernels of
omms.kernels.adc. Oracles: hand arithmetic of the ADC transfer function and of
encoder counts (Section 4.3 gear ratios), omms.kernels.endeffector.posture_error
(Eq. 34) for Eq. 48, and the Python kernels for their numba-compiled twins.
"""
import math

import numpy as np
import pytest

import omms
from omms import engine
from omms.sim import pack
from omms.config import ConfigError, from_dict
from omms.kernels import adc, endeffector
from omms.kernels.arm import fk_local, link_vectors
from omms.kernels.records import AdcChannel
from omms.sensors import joints as js

SPEC = js.JointSensorSpec()
CH = SPEC.pot_channels()
K_JOINT = SPEC.joint_counts_per_rad
K_WHEEL = SPEC.wheel_counts_per_rad
LSB_V = 5.0 / 1024
POT_LSB = math.radians(340.0) / 1024


def channel(i):
    return CH[i]


def pots_read(theta, chans, noise, K=adc):
    """Measured joint angles (rad) from the three potentiometers, one noise sample each."""
    return np.array([K.pot_read(float(theta[i]), chans[i], float(noise[i])) for i in range(3)])


def encoder_counts(angles, angles0, k, phases, K=adc):
    """Counts of one encoder per channel of ``angles`` (rad), as float64."""
    return np.array([K.encoder_count(float(a), float(a0), k, float(p))
                     for a, a0, p in zip(angles, angles0, phases)])


def encoder_angles(counts, angles0, k, K=adc):
    """Angles (rad) reconstructed from counts, per channel."""
    return np.array([K.encoder_angle(float(c), float(a0), k) for c, a0 in zip(counts, angles0)])


def eq48(theta, p_P, L1, L2, L3):
    """Eq. 48 typed out: ``[e4, e5, e6]`` (m, m, rad) in P from the joint angles."""
    t1 = theta[0]
    t12 = t1 + theta[1]
    t123 = t12 + theta[2]
    return np.array([L1 * math.cos(t1) + L2 * math.cos(t12) + L3 * math.cos(t123) - p_P[0],
                     L1 * math.sin(t1) + L2 * math.sin(t12) + L3 * math.sin(t123) - p_P[1],
                     t123 - 0.5 * math.pi - p_P[2]])


# --------------------------------------------------------------------------- ADC


def test_adc_transfer_function_by_hand():
    """Oracle: 10 bits at 5 V: 1 LSB = 4.8828 mV, round to nearest, codes 0..1023."""
    assert adc.adc_code(0.0, 5.0, 1024.0) == 0.0
    assert adc.adc_code(2.5, 5.0, 1024.0) == 512.0
    assert adc.adc_code(0.49 * LSB_V, 5.0, 1024.0) == 0.0
    assert adc.adc_code(0.51 * LSB_V, 5.0, 1024.0) == 1.0
    assert adc.adc_code(100.4 * LSB_V, 5.0, 1024.0) == 100.0
    assert adc.adc_code(5.0, 5.0, 1024.0) == 1023.0          # full scale saturates
    assert adc.adc_code(-1.0, 5.0, 1024.0) == 0.0
    assert adc.adc_code(7.0, 5.0, 1024.0) == 1023.0


def test_joint_pot_known_readings():
    """Oracle: hand arithmetic. Joint 2's pot is centred at 90 deg over 340 deg.

    theta2 = 90 deg sits at 2.5 V: code 512, read back as -80 + 512 * 340/1024 = 90 deg.
    Joint 1 (centre 45 deg, x_min = -125 deg) at 46 deg: u = 171/340, code
    round(515.01) = 515, read back as -125 + 515 * 0.33203125 = 45.99609375 deg.
    """
    th = np.radians([46.0, 90.0, -45.0])
    meas = pots_read(th, CH, np.zeros(3))
    assert adc.pot_code(th[1], channel(1), 0.0) == 512.0
    assert adc.pot_code(th[0], channel(0), 0.0) == 515.0
    np.testing.assert_allclose(np.degrees(meas), [-125 + 515 * 340 / 1024, 90.0, -45.0],
                               atol=1e-12)


def test_pot_quantisation_within_half_lsb_and_round_trip():
    """Oracle: an ideal round-to-nearest quantiser errs by at most LSB/2 inside its range;
    reading -> value -> reading returns the same code."""
    ch = channel(2)
    x_min = ch.x_min
    x = x_min + np.linspace(0.0, 1023.5 * POT_LSB, 20001)
    for xi in x[::7]:
        code = adc.pot_code(xi, ch, 0.0)
        val = adc.pot_value(code, ch)
        assert abs(val - xi) <= 0.5 * POT_LSB * (1 + 1e-9)
        assert adc.pot_code(val, ch, 0.0) == code
    # outside the electrical travel the reading saturates at the ends
    assert adc.pot_read(x_min - 0.3, ch, 0.0) == pytest.approx(x_min)
    assert adc.pot_read(x_min + 7.0, ch, 0.0) == pytest.approx(x_min + 1023 * POT_LSB)


def test_linearity_error_shape():
    """Oracle: lin * cos(2 pi u) of full scale: +lin at the ends and -lin at mid-travel."""
    ch = js.adc_channel(0.0, 1.0, 5.0, 10, noise_lsb=0.0, linearity=0.01)
    assert adc.pot_voltage(0.0, ch) == pytest.approx(0.05)
    assert adc.pot_voltage(0.5, ch) == pytest.approx(2.5 - 0.05)
    assert adc.pot_voltage(0.25, ch) == pytest.approx(1.25)


def test_pot_noise_is_seeded_and_has_the_stated_size():
    """Same seed, same readings; the error has std sqrt(sigma^2 + 1/12) LSB (noise plus
    uniform quantisation; Oracle: variance of the sum of independent errors)."""
    th = np.radians([45.3, 90.1, -44.8])
    n1 = np.random.default_rng(7).standard_normal((4000, 3))
    n2 = np.random.default_rng(7).standard_normal((4000, 3))
    n3 = np.random.default_rng(8).standard_normal((4000, 3))
    r1 = np.array([pots_read(th, CH, n) for n in n1])
    r2 = np.array([pots_read(th, CH, n) for n in n2])
    r3 = np.array([pots_read(th, CH, n) for n in n3])
    np.testing.assert_array_equal(r1, r2)
    assert not np.array_equal(r1, r3)
    std = np.std(r1 - th, axis=0) / POT_LSB
    assert np.all(np.abs(std - math.sqrt(0.25 + 1 / 12)) < 0.05)


# --------------------------------------------------------------------------- encoders


def test_encoder_resolution_from_section_4_3():
    """Oracle: 500 lines x 4 on the motor shaft; 144:1 (arm) and 71:1 (wheels). The run's
    Sensing record carries the spec's counts per rad."""
    assert SPEC.joint_counts_per_rad * 2 * math.pi == pytest.approx(288000.0)
    assert SPEC.wheel_counts_per_rad * 2 * math.pi == pytest.approx(142000.0)
    sc = omms.load("paper", ["sensors.mode=hardware"])
    assert sc.sensors.joint == SPEC
    sn, _ = pack.sensing_records(sc, pack.initial_state(sc), 1, np.random.default_rng(0))
    assert sn.k_joint == SPEC.joint_counts_per_rad
    assert sn.k_wheel == SPEC.wheel_counts_per_rad


@pytest.mark.parametrize("phase", [0.0, 0.25, 0.7])
def test_encoder_counts_for_known_rotations(phase):
    """Oracle: one wheel revolution is 142 000 counts, one joint revolution 288 000; a quarter
    wheel turn back is -35 500 and 10 deg of joint 8000 counts.  Each rotation is taken a
    quarter count past the edge, so the count is the same for every phase below 0.75 (and
    floating-point rounding exactly at an edge cannot decide the test)."""
    kw, kj = K_WHEEL, K_JOINT
    a0 = 0.3
    for k, rot, n in ((kw, 2 * math.pi, 142000), (kj, 2 * math.pi, 288000),
                      (kw, -0.5 * math.pi, -35500), (kj, math.radians(10.0), 8000)):
        assert adc.encoder_count(a0 + rot + 0.25 / k, a0, k, phase) == float(n)
    assert adc.encoder_count(a0, a0, kw, phase) == 0.0
    assert adc.encoder_count(a0 + 0.8 / kw, a0, kw, 0.25) == 1.0
    assert adc.encoder_count(a0 - 0.3 / kw, a0, kw, 0.25) == -1.0


def test_encoder_angle_within_one_count():
    """Oracle: floor loses less than one count; reconstruction stays within 1/k of the truth."""
    rng = np.random.default_rng(3)
    k = K_WHEEL
    ang = rng.uniform(-20.0, 20.0, 500)
    ph = rng.random(500)
    counts = encoder_counts(ang, np.zeros(500), k, ph)
    assert np.all(counts == np.round(counts))
    err = encoder_angles(counts, np.zeros(500), k) - ang
    assert np.all(np.abs(err) < 1.0 / k)


def test_encoder_phases_reproducible():
    """The power-up phases a run draws (omms.sim.pack.sensing_records): same seed, same phases,
    each in [0, 1)."""
    sc = omms.load("paper", ["sensors.mode=hardware"])
    x0 = pack.initial_state(sc)
    a, _ = pack.sensing_records(sc, x0, 1, np.random.default_rng(11))
    b, _ = pack.sensing_records(sc, x0, 1, np.random.default_rng(11))
    pa = np.array(a.phase_joint + a.phase_wheel)
    pb = np.array(b.phase_joint + b.phase_wheel)
    np.testing.assert_array_equal(pa, pb)
    assert np.all((pa >= 0) & (pa < 1))


# --------------------------------------------------------------------------- Eq. 48


def test_eq48_against_the_posture_error_of_eq34():
    """Oracle: endeffector.posture_error (Eq. 34) on the true poses; Eq. 48 with p_P = [0, D, 0]
    at the paper's posture (D of Eq. 33) is zero there."""
    L = 0.18
    th_d = tuple(np.radians([45.0, 90.0, -45.0]))
    p_P = endeffector.target_point_local(th_d, L, L, L)
    D = L * math.sin(math.pi / 4) + L * math.sin(3 * math.pi / 4) + L
    np.testing.assert_allclose(p_P, [0.0, D, 0.0], atol=1e-15)
    np.testing.assert_allclose(eq48(th_d, p_P, L, L, L), 0.0, atol=1e-15)
    rng = np.random.default_rng(5)
    for _ in range(20):
        th = tuple(np.array(th_d) + rng.uniform(-0.3, 0.3, 3))
        q_WC = tuple(rng.uniform(-1, 1, 3))
        c, s = math.cos(q_WC[2]), math.sin(q_WC[2])
        q_E = endeffector.q_WE(q_WC, c, s, fk_local(*link_vectors(th, L, L, L)))
        np.testing.assert_allclose(eq48(th, p_P, L, L, L),
                                   endeffector.posture_error(q_WC, c, s, q_E, p_P), atol=1e-13)


# --------------------------------------------------------------------------- spec


def test_spec_validation():
    with pytest.raises(ConfigError, match="adc_bits"):
        from_dict(js.JointSensorSpec, {"adc_bits": 0})
    with pytest.raises(ConfigError, match="pot_range_deg"):
        from_dict(js.JointSensorSpec, {"pot_range_deg": 400.0})
    with pytest.raises(ConfigError, match="quadrature"):
        from_dict(js.JointSensorSpec, {"quadrature": 3})
    with pytest.raises(ConfigError, match="unknown key"):
        from_dict(js.JointSensorSpec, {"bits": 10})
    s = from_dict(js.JointSensorSpec, {"adc_bits": 12, "joint_lines": 1000})
    assert s.pot_lsb == pytest.approx(math.radians(340) / 4096)
    chans = s.pot_channels()
    assert len(chans) == 3
    for ch in chans:
        assert isinstance(ch, AdcChannel) and all(type(v) is float for v in ch)
        assert ch.levels == 4096.0


# --------------------------------------------------------------------------- numba


def test_hot_functions_compile_with_numba_and_agree():
    nb = engine.get("compiled")
    rng = np.random.default_rng(1)
    th = np.radians([45.0, 90.0, -45.0]) + rng.uniform(-0.5, 0.5, 3)
    noise = rng.standard_normal(3)
    np.testing.assert_array_equal(pots_read(th, CH, noise, nb.adc), pots_read(th, CH, noise))
    ang, ph = rng.uniform(-9, 9, 3), rng.random(3)
    for k in (K_JOINT, K_WHEEL):
        c = encoder_counts(ang, np.zeros(3), k, ph, nb.adc)
        np.testing.assert_array_equal(c, encoder_counts(ang, np.zeros(3), k, ph))
        np.testing.assert_array_equal(encoder_angles(c, np.zeros(3), k, nb.adc),
                                      encoder_angles(c, np.zeros(3), k))
    # Eq. 48 from the compiled kernels: Eq. 34 with the platform at the origin of W.
    p_P = (0.0, 0.43, 0.0)
    tht = tuple(float(v) for v in th)
    p_PE = nb.arm.fk_local(*nb.arm.link_vectors(tht, 0.18, 0.18, 0.18))
    q_E = nb.endeffector.q_WE((0.0, 0.0, 0.0), 1.0, 0.0, p_PE)
    np.testing.assert_allclose(nb.endeffector.posture_error((0.0, 0.0, 0.0), 1.0, 0.0, q_E, p_P),
                               eq48(th, p_P, 0.18, 0.18, 0.18), rtol=0, atol=1e-15)
