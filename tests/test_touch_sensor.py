"""Tests of the Fig. 6 touch sensor against the guide's geometry (Eq. 47).

The spec, the rail's tables and the study helpers are omms.sensors.touch, the
geometry and Eq. 47 the kernels of omms.kernels.touch. Oracles: poses with
readings worked out by hand (line and arc geometry typed out here),
omms.model.path.Path for the guide, omms.kernels.endeffector.tracking_error (Eq. 19)
for the true errors, a brute-force nearest point, and the Python kernels for
their numba-compiled twins.
"""
import math

import numpy as np
import pytest

from omms import engine
from omms.config import ConfigError, from_dict
from omms.kernels import adc, endeffector, touch as kt
from omms.kernels.records import AdcChannel, TouchParams
from omms.model.path import Path, PathSpec, Segment
from omms.sensors import touch as ts

SPEC = ts.TouchSensorSpec()
SP = SPEC.params()
R, B = SPEC.roller_radius, SPEC.roller_offset
PATH = Path(PathSpec())
TABLES = ts.touch_tables(PATH, SPEC)
J = PATH.junctions                       # 0, 0.3, 0.771, 1.071, 2.014, 2.314 m
RHO = 0.3
D_LSB = SPEC.slider_lsb                  # 48.8 um
A_LSB = SPEC.bar_lsb                     # 5.80 mrad
HALF_PI = 0.5 * math.pi


def contact(q_E):
    """Exact geometry for E at q_E with link 3 perpendicular to Phi_E (omms convention)."""
    return kt.contact(tuple(q_E), q_E[2] + HALF_PI, TABLES, SP)


def tracking_error(q_R, q_E):
    """Eq. 19 (m, m, rad) of E at q_E relative to q_R."""
    return np.array(endeffector.tracking_error(tuple(q_R), tuple(q_E), math.cos(q_E[2]),
                                               math.sin(q_E[2])))


def hand_pivot_height(rho, r, b, left):
    """Oracle: the bar is a chord of half-length b of the roller-centre circle, radius
    rho + r (rollers outside a left turn) or rho - r (inside a right turn)."""
    if left:
        return math.sqrt((rho + r) ** 2 - b ** 2) - rho
    return rho - math.sqrt((rho - r) ** 2 - b ** 2)


# --------------------------------------------------------------------------- guide


def test_guide_table_reproduces_the_path():
    """Oracle: omms.model.path.Path.at_arclength on [0, length)."""
    g = TABLES[0]
    s = np.linspace(0.0, PATH.length - 1e-9, 777)
    ref = np.array(PATH.at_arclength(s)).T
    got = np.array([kt.guide_point(g, si) for si in s])
    np.testing.assert_allclose(got, ref, atol=1e-13)


def test_guide_nearest_against_brute_force():
    """Oracle: minimum distance over a dense sampling of the path (0.05 mm spacing)."""
    g = TABLES[0]
    s_dense = np.linspace(0.0, PATH.length, 46275)
    xd, yd, _, _ = PATH.at_arclength(s_dense)
    rng = np.random.default_rng(2)
    for s0 in rng.uniform(0.0, PATH.length, 40):
        x, y, h, _ = (float(v) for v in PATH.at_arclength(s0))
        off = rng.uniform(-0.03, 0.03)
        px, py = x - off * math.sin(h), y + off * math.cos(h)
        s_star = kt.guide_nearest(g, px, py)
        i = np.argmin((xd - px) ** 2 + (yd - py) ** 2)
        assert abs(s_star - s_dense[i]) < 1e-4
        assert s_star == pytest.approx(s0, abs=1e-9)   # the normal through p(s0) is the foot


def test_roller_curve_is_the_offset_of_the_guide():
    """Oracle: c(s) = p(s) - r n(s) typed out; the offset arc's radius is rho + r."""
    g, c, planned = TABLES
    assert np.array_equal(g, planned)            # laid exactly: the rail is the plan
    assert c[1, 4] == pytest.approx(1.0 / (RHO + R))
    for s in (0.1, 0.5, 0.9, 1.5, 2.2):
        x, y, h, _ = kt.guide_point(g, s)
        sc = kt.guide_nearest(c, x + R * math.sin(h), y - R * math.cos(h))
        xc, yc, hc, _ = kt.guide_point(c, sc)
        assert (xc, yc) == pytest.approx((x + R * math.sin(h), y - R * math.cos(h)), abs=1e-12)
        assert hc == pytest.approx(h, abs=1e-12)


# --------------------------------------------------------------------------- known readings


def test_known_readings_on_a_straight_line():
    """Hand geometry on the first line (y = 0.4, heading 0): roller centres on y = 0.389.

    E = (0.5, 0.397), Phi_E = -e3, link 3 at pi/2 - e3: the pivot is where link 3's
    line meets y = 0.389, d_e = -0.008 / cos e3; the bar lies along +x, so psi = pi/2 + e3.
    """
    for e3 in (0.0, 0.05, -0.08):
        q_E = np.array([0.5, 0.397, -e3])
        g = contact(q_E)
        d_e = -0.008 / math.cos(e3)
        assert g.d_e == pytest.approx(d_e, abs=1e-14)
        assert g.psi == pytest.approx(HALF_PI + e3, abs=1e-14)
        x_piv = 0.5 + d_e * math.cos(HALF_PI - e3)
        np.testing.assert_allclose([g.X_Rs, g.Y_Rs, g.Phi_Rs], [x_piv, 0.4, 0.0],
                                   atol=1e-14)
        assert g.ok
        # Eq. 47 equals Eq. 19 relative to R* (exact on a line)
        e = kt.eq47(g.d_e, g.psi, R)
        np.testing.assert_allclose(e, [-R * math.sin(e3), d_e + R * math.cos(e3), e3],
                                   atol=1e-15)
        np.testing.assert_allclose(e, tracking_error([x_piv, 0.4, 0.0], q_E), atol=1e-14)
    # e3 = 0: e2 = -0.008 + 0.011 = 3 mm, the distance of E from the guide
    assert kt.eq47(-0.008, HALF_PI, R)[1] == pytest.approx(0.003)


@pytest.mark.parametrize("left", [True, False])
def test_known_readings_on_an_arc(left):
    """Hand geometry: E on a 0.3 m arc at 45 deg of turn, link 3 along the radius.

    By symmetry the bar is perpendicular to the radius (psi = pi/2) and the pivot sits at
    hand_pivot_height from the guide, so d_e = -h and Eq. 47's e2 = r - h instead of 0.
    """
    angle = 90.0 if left else -90.0
    path = Path(PathSpec(segments=(Segment("line", length=0.3),
                                   Segment("arc", radius=RHO, angle_deg=angle),
                                   Segment("line", length=0.3))))
    tables = ts.touch_tables(path, SPEC)
    s = 0.3 + RHO * math.pi / 4
    x, y, h, k = (float(v) for v in path.at_arclength(s))
    q_E = (x, y, h)
    g = kt.contact(q_E, h + HALF_PI, tables, SP)
    hp = hand_pivot_height(RHO, R, B, left)
    assert kt.pivot_height(R, B, k) == pytest.approx(hp, abs=1e-15)
    assert g.d_e == pytest.approx(-hp, abs=1e-13)
    assert g.psi == pytest.approx(HALF_PI, abs=1e-12)
    e = kt.eq47(g.d_e, g.psi, R)
    np.testing.assert_allclose(e, [0.0, R - hp, 0.0], atol=1e-12)
    np.testing.assert_allclose(kt.eq47_compensated(g.d_e, g.psi, R, B, k), 0.0,
                               atol=1e-12)
    # numbers quoted in docs/sensors.md
    assert (R - hp) * 1e3 == pytest.approx(0.6438 if left else -0.6929, abs=1e-4)


# --------------------------------------------------------------------------- Eq. 47's error


def line_cases(n, seed):
    """Poses with e2 in +-5 mm, e3 in +-5 deg relative to interior points of the three lines."""
    rng = np.random.default_rng(seed)
    segs = [(J[0] + 0.03, J[1] - 0.03), (J[2] + 0.03, J[3] - 0.03), (J[4] + 0.03, J[5] - 0.03)]
    for i in range(n):
        lo, hi = segs[i % 3]
        s = rng.uniform(lo, hi)
        yield ts.pose_with_error(PATH, s, rng.uniform(-0.005, 0.005), rng.uniform(-0.005, 0.005),
                                 e3=rng.uniform(-0.087, 0.087))


def true_error(q_E, g):
    """Oracle: Eq. 19 via endeffector.tracking_error relative to R* (foot under the pivot)."""
    return tracking_error([g.X_Rs, g.Y_Rs, g.Phi_Rs], q_E)


def test_eq47_exact_on_straight_lines_to_quantisation():
    """Exact readings: Eq. 47 = Eq. 19 to 1e-14.  Quantised readings (no noise): within
    half an LSB of d_e and psi, i.e. |de3| <= A/2, |de1| <= r A/2, |de2| <= D/2 + r A/2."""
    for q_E in line_cases(60, 0):
        g = contact(q_E)
        e_true = true_error(q_E, g)
        np.testing.assert_allclose(kt.eq47(g.d_e, g.psi, R), e_true, atol=1e-14)
        np.testing.assert_allclose(ts.touch_reconstruction_error(q_E, q_E[2] + HALF_PI, TABLES,
                                                                 SP, compensate=False), 0.0, atol=1e-14)
        e_q = ts.touch_errors(q_E, q_E[2] + HALF_PI, TABLES, SP, noise=np.zeros(2), kappa=0.0, compensate=False)
        d = np.abs(e_q - e_true)
        assert d[2] <= 0.5 * A_LSB * (1 + 1e-9)
        assert d[0] <= R * 0.5 * A_LSB * (1 + 1e-9)
        assert d[1] <= 0.5 * D_LSB + R * 0.5 * A_LSB * 0.1   # |sin e3| <= 0.09
        rd = kt.readings(g.d_e, g.psi, SP, 0.0, 0.0)
        assert abs(rd[0] - g.d_e) <= 0.5 * D_LSB * (1 + 1e-9)
        assert abs(rd[1] - g.psi) <= 0.5 * A_LSB * (1 + 1e-9)


def arc_cases(n, seed):
    rng = np.random.default_rng(seed)
    segs = [(J[1] + 0.05, J[2] - 0.05), (J[3] + 0.05, J[4] - 0.05)]
    for i in range(n):
        lo, hi = segs[i % 2]
        yield ts.pose_with_error(PATH, rng.uniform(lo, hi), rng.uniform(-0.005, 0.005),
                                 rng.uniform(-0.005, 0.005), e3=rng.uniform(-0.087, 0.087))


def test_eq47_error_on_arcs_is_the_derived_bias():
    """Derived: on an arc the error is exactly delta [-sin e3, cos e3, 0] with
    delta = r - h(kappa) = (rho + r) - sqrt((rho + r)^2 - b^2) = 0.644 mm, so
    |de2| <= delta and |de1| <= delta |sin e3|; the compensated form is exact."""
    delta = R - hand_pivot_height(RHO, R, B, True)
    assert delta == pytest.approx(kt.eq47_arc_bias(R, B, 1 / RHO), abs=1e-15)
    assert delta == pytest.approx(B ** 2 / (2 * (RHO + R)), rel=0.01)      # first order
    for q_E in arc_cases(40, 1):
        g = contact(q_E)
        e_true = true_error(q_E, g)
        e3 = e_true[2]
        err = ts.touch_reconstruction_error(q_E, q_E[2] + HALF_PI, TABLES, SP, compensate=False)
        np.testing.assert_allclose(err, [-delta * math.sin(e3), delta * math.cos(e3), 0.0],
                                   atol=1e-13)
        assert abs(err[1]) <= delta
        np.testing.assert_allclose(ts.touch_reconstruction_error(q_E, q_E[2] + HALF_PI, TABLES,
                                                                 SP, compensate=True), 0.0, atol=1e-13)
        e_q = ts.touch_errors(q_E, q_E[2] + HALF_PI, TABLES, SP, noise=np.zeros(2), kappa=0.0, compensate=False)
        assert abs(e_q[1] - e_true[1]) <= delta + 0.5 * D_LSB + 0.1 * R * A_LSB


def test_eq47_error_near_junctions_is_bounded():
    """Near a junction one roller is on the line and one on the arc: the bar tilts against
    the tangent at R* by up to about b / (4 (rho + r)) = 0.92 deg (first order: the front
    roller leaves the line by b^2 / (2 (rho + r)) over the chord 2b); measured max within 5 %
    of it.  e2 stays within delta; compensated, within 0.6 delta (measured 0.52 delta)."""
    delta = kt.eq47_arc_bias(R, B, 1 / RHO)
    tilt = B / (4 * (RHO + R))
    worst = np.zeros((2, 3))
    rng = np.random.default_rng(4)
    for j in J[1:5]:
        for s in np.linspace(j - 0.03, j + 0.03, 31):
            q_E = ts.pose_with_error(PATH, s, 0.0, rng.uniform(-0.003, 0.003),
                                     e3=rng.uniform(-0.05, 0.05))
            for c, comp in enumerate((False, True)):
                err = ts.touch_reconstruction_error(q_E, q_E[2] + HALF_PI, TABLES, SP, compensate=comp)
                worst[c] = np.maximum(worst[c], np.abs(err))
    assert worst[0, 2] <= 1.05 * tilt and worst[0, 2] >= 0.9 * tilt
    assert worst[1, 2] <= 1.05 * tilt
    assert worst[0, 1] <= delta * (1 + 1e-9)
    assert worst[1, 1] <= 0.6 * delta
    assert worst[0, 0] <= R * 1.05 * tilt + delta * 0.06


def test_eq47_error_along_the_paper_path():
    """The study function: the numbers quoted in docs/sensors.md for e = (0, 0, 0)."""
    s = np.linspace(0.0, PATH.length, 1158)
    err = ts.eq47_error_along_path(PATH, SPEC, s)
    on_line = (s < J[1] - 0.025) | ((s > J[2] + 0.025) & (s < J[3] - 0.025)) | (s > J[4] + 0.025)
    on_arc = ((s > J[1] + 0.025) & (s < J[2] - 0.025)) | ((s > J[3] + 0.025) & (s < J[4] - 0.025))
    assert np.abs(err[on_line]).max() < 1e-13
    np.testing.assert_allclose(err[on_arc, 1], kt.eq47_arc_bias(R, B, 1 / RHO), atol=1e-13)
    assert math.degrees(np.abs(err[:, 2]).max()) == pytest.approx(0.92, abs=0.01)


# --------------------------------------------------------------------------- round trips


def test_round_trip_reading_reconstruction_reading():
    """Readings -> Eq. 47 -> the pose that has those errors relative to R* -> the same readings
    (lines: Eq. 47; arcs: its compensated form)."""
    cases = list(line_cases(12, 5)) + list(arc_cases(12, 6))
    for i, q_E in enumerate(cases):
        g = contact(q_E)
        if i < 12:
            e = kt.eq47(g.d_e, g.psi, R)
        else:
            e = kt.eq47_compensated(g.d_e, g.psi, R, B, g.kappa_Rs)
        phi = g.Phi_Rs - e[2]
        c, s = math.cos(phi), math.sin(phi)
        q_back = np.array([g.X_Rs - (c * e[0] - s * e[1]),
                           g.Y_Rs - (s * e[0] + c * e[1]), phi])
        np.testing.assert_allclose(q_back[:2], q_E[:2], atol=1e-13)
        g2 = contact(q_back)
        np.testing.assert_allclose([g2.d_e, g2.psi], [g.d_e, g.psi], atol=1e-13)
        # and the ADC codes survive value -> code
        for v, ch in ((g.d_e, SP.slider), (g.psi, SP.bar)):
            code = adc.pot_code(v, ch, 0.0)
            assert adc.pot_code(adc.pot_value(code, ch), ch, 0.0) == code


# --------------------------------------------------------------------------- what is observable


def test_along_track_error_is_not_observable_and_shift_reference_restores_it():
    """Two poses 50 mm apart along the same line, same lateral and heading error: identical
    readings, while their e1 relative to R(t) differ by 50 mm.  Given R*'s arc length,
    shift_reference gives Eq. 19 relative to R(t) exactly (lines, and arcs with the
    compensated reconstruction)."""
    qa = ts.pose_with_error(PATH, 0.10, 0.0, 0.002, e3=0.03)
    qb = ts.pose_with_error(PATH, 0.15, 0.0, 0.002, e3=0.03)
    ga, gb = contact(qa), contact(qb)
    np.testing.assert_allclose([ga.d_e, ga.psi], [gb.d_e, gb.psi], atol=1e-15)
    q_R = np.array([float(v) for v in PATH.at_arclength(0.12)[:3]])
    ea, eb = tracking_error(q_R, qa), tracking_error(q_R, qb)
    assert ea[0] - eb[0] == pytest.approx(0.05 * math.cos(0.03), abs=1e-12)
    for q_E, s_R in ((qa, 0.12), (ts.pose_with_error(PATH, 0.6, 0.0, -0.002, e3=-0.04), 0.63)):
        g = contact(q_E)
        e_touch = kt.eq47_compensated(g.d_e, g.psi, R, B, g.kappa_Rs)
        e_R = ts.shift_reference(e_touch, TABLES[0], g.s_Rs, s_R)
        q_R = np.array([float(v) for v in PATH.at_arclength(s_R)[:3]])
        np.testing.assert_allclose(e_R, tracking_error(q_R, q_E), atol=1e-13)


def test_slider_out_of_stroke_is_flagged_and_saturates():
    """e2 = 30 mm puts the pivot beyond the 50 mm stroke centred on d_e = -r."""
    q_E = ts.pose_with_error(PATH, 0.1, 0.0, 0.03, e3=0.0)
    g = contact(q_E)
    assert not g.ok
    rd = kt.readings(g.d_e, g.psi, SP, 0.0, 0.0)
    assert rd[0] == pytest.approx(-R + 0.025 - D_LSB)
    assert contact(ts.pose_with_error(PATH, 0.1, 0.0, 0.02, e3=0.0)).ok


def test_noise_is_seeded_and_reproducible():
    q_E = ts.pose_with_error(PATH, 0.5, 0.0, 0.001, e3=0.02)
    n1 = ts.draw_touch_noise(300, np.random.default_rng(42))
    n2 = ts.draw_touch_noise(300, np.random.default_rng(42))
    n3 = ts.draw_touch_noise(300, np.random.default_rng(43))
    run = [np.array([ts.touch_errors(q_E, q_E[2] + HALF_PI, TABLES, SP, noise=n, kappa=0.0, compensate=False)
                     for n in ns]) for ns in (n1, n2, n3)]
    np.testing.assert_array_equal(run[0], run[1])
    assert not np.array_equal(run[0], run[2])
    # 0.5 LSB rms noise plus quantisation: e3 scatters by about 0.58 LSB rms
    assert np.std(run[0][:, 2]) / A_LSB == pytest.approx(math.sqrt(0.25 + 1 / 12), rel=0.15)


def test_spec_validation_and_path_check():
    with pytest.raises(ConfigError, match="unknown key"):
        from_dict(ts.TouchSensorSpec, {"radius": 0.01})
    with pytest.raises(ConfigError, match="roller_radius"):
        from_dict(ts.TouchSensorSpec, {"roller_radius": -0.01})
    with pytest.raises(ConfigError, match="roller_radius"):
        ts.touch_tables(PATH, ts.TouchSensorSpec(roller_radius=0.2, roller_offset=0.15))
    assert isinstance(SP, TouchParams)
    assert type(SP.roller_radius) is float and type(SP.roller_offset) is float
    for ch in (SP.slider, SP.bar):
        assert isinstance(ch, AdcChannel) and all(type(v) is float for v in ch)
    assert D_LSB == pytest.approx(0.05 / 1024) and A_LSB == pytest.approx(math.radians(340) / 1024)


# --------------------------------------------------------------------------- numba


def test_hot_functions_compile_with_numba_and_agree():
    """The compiled kernels against the Python ones: the geometry, the readings, Eq. 47 and
    its compensated form, composed as touch_errors and touch_reconstruction_error compose
    them, and the rail's nearest point."""
    nb = engine.get("compiled").touch
    rng = np.random.default_rng(9)
    for s in (0.05, 0.3, 0.31, 0.9, 1.5, 2.01, 2.3):
        q_E = ts.pose_with_error(PATH, s, rng.uniform(-0.002, 0.002), rng.uniform(-0.003, 0.003),
                                 e3=rng.uniform(-0.05, 0.05))
        phi3 = q_E[2] + HALF_PI
        noise = rng.standard_normal(2)
        g_nb = nb.contact(tuple(q_E), phi3, TABLES, SP)
        g_py = kt.contact(tuple(q_E), phi3, TABLES, SP)
        np.testing.assert_allclose(np.array(g_nb, dtype=float), np.array(g_py, dtype=float),
                                   rtol=0, atol=1e-13)
        rd_nb = nb.readings(g_nb.d_e, g_nb.psi, SP, noise[0], noise[1])
        np.testing.assert_allclose(rd_nb, kt.readings(g_py.d_e, g_py.psi, SP, noise[0],
                                                      noise[1]), rtol=0, atol=1e-13)
        for comp in (False, True):
            if comp:
                e_nb = nb.eq47_compensated(rd_nb[0], rd_nb[1], R, B, 3.3)
                rec_nb = nb.eq47_compensated(g_nb.d_e, g_nb.psi, R, B, g_nb.kappa_Rs)
            else:
                e_nb = nb.eq47(rd_nb[0], rd_nb[1], R)
                rec_nb = nb.eq47(g_nb.d_e, g_nb.psi, R)
            np.testing.assert_allclose(e_nb, ts.touch_errors(q_E, phi3, TABLES, SP, noise=noise, kappa=3.3,
                                                             compensate=comp), rtol=0, atol=1e-13)
            # touch_reconstruction_error is rec - Eq. 19 relative to R*
            e_true = tracking_error([g_nb.X_Rs, g_nb.Y_Rs, g_nb.Phi_Rs], q_E)
            d = np.array(rec_nb) - e_true
            d[2] = endeffector.wrap_angle(d[2])
            np.testing.assert_allclose(
                d, ts.touch_reconstruction_error(q_E, phi3, TABLES, SP, compensate=comp), rtol=0,
                atol=1e-13)
        x, y = q_E[0] + 0.01 * math.cos(phi3), q_E[1] + 0.01 * math.sin(phi3)
        for table in TABLES:
            assert nb.guide_nearest(table, x, y) == pytest.approx(kt.guide_nearest(table, x, y),
                                                                  abs=1e-14)
            np.testing.assert_allclose(nb.guide_point(table, s), kt.guide_point(table, s),
                                       rtol=0, atol=1e-14)
