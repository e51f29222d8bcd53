"""Independent-oracle tests of omms.kernels.endeffector (Eqs. 15, 19, 33-35, 48, Table 2).

Oracles: homogeneous transforms written here, finite differences along smooth
motions, rotation invariance, and the paper's Eqs. 33 / 48 typed out.

The kernels take the cosine and sine of the frame angle and the arm's local
pose; the helpers below feed them from ``(q_WC, theta)`` and return arrays.
"""
import math

import numpy as np
import pytest

from omms.kernels import arm
from omms.kernels import endeffector as ee
from omms.kernels.linalg3 import matvec3


def p_PE(theta, L1, L2, L3):
    """E in the platform frame (Eq. 16), from the arm kernels."""
    return arm.fk_local(*arm.link_vectors(theta, L1, L2, L3))


def q_WE(q_WC, theta, L1, L2, L3):
    return np.array(ee.q_WE(q_WC, math.cos(q_WC[2]), math.sin(q_WC[2]), p_PE(theta, L1, L2, L3)))


def V_WE(q_WC, dq_WC, theta, dtheta, L1, L2, L3):
    X, Y, t123 = arm.link_vectors(theta, L1, L2, L3)
    jd = matvec3(arm.jacobian(X, Y), dtheta)
    return np.array(ee.V_WE(dq_WC, math.cos(q_WC[2]), math.sin(q_WC[2]), arm.fk_local(X, Y, t123),
                            jd))


def tracking_error(q_R, q_E):
    return np.array(ee.tracking_error(q_R, q_E, math.cos(q_E[2]), math.sin(q_E[2])))


def posture_error(q_WC, q_E, p_P):
    return np.array(ee.posture_error(q_WC, math.cos(q_WC[2]), math.sin(q_WC[2]), q_E, p_P))


def posture_error_rate(q_WC, dq_WC, V_E, e, p_P):
    return np.array(ee.posture_error_rate(dq_WC, math.cos(q_WC[2]), math.sin(q_WC[2]), V_E, e,
                                          p_P))

L_PAPER = (0.18, 0.18, 0.18)
THETA_D = np.radians([45.0, 90.0, -45.0])


def rot(a):
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def fk_world_oracle(q_WC, theta, L):
    """End point of the planar chain by composing rotations and translations, and Phi_E with the
    module's documented convention Phi_E = Phi_C + theta123 - pi/2 (intended velocity is
    perpendicular to link 3)."""
    p = np.array(q_WC[:2], dtype=float)
    a = q_WC[2]
    for Li, ti in zip(L, theta):
        a += ti
        p = p + rot(a) @ np.array([Li, 0.0])
    return np.array([p[0], p[1], q_WC[2] + sum(theta) - math.pi / 2])


def random_state(rng):
    L = tuple(rng.uniform(0.1, 0.3, size=3))
    q_WC = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-math.pi, math.pi)])
    theta = rng.uniform(-math.pi, math.pi, size=3)
    return L, q_WC, theta


def test_q_WE_against_chain_composition():
    """Oracle: composition of planar rigid transforms along the chain."""
    rng = np.random.default_rng(41)
    for _ in range(10):
        L, q_WC, theta = random_state(rng)
        np.testing.assert_allclose(q_WE(q_WC, theta, *L), fk_world_oracle(q_WC, theta, L),
                                   atol=1e-14)


def test_platform_pose_for_round_trip():
    """Oracle: identity; platform_pose_for inverts q_WE for fixed theta (both directions)."""
    rng = np.random.default_rng(42)
    for _ in range(10):
        L, q_WC, theta = random_state(rng)
        qE = q_WE(q_WC, theta, *L)
        back = ee.platform_pose_for(qE, theta, *L)
        np.testing.assert_allclose(back[:2], q_WC[:2], atol=1e-14)
        assert ee.wrap_angle(back[2] - q_WC[2]) == pytest.approx(0.0, abs=1e-14)
        qE2 = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3)])
        np.testing.assert_allclose(q_WE(ee.platform_pose_for(qE2, theta, *L), theta, *L), qE2,
                                   atol=1e-14)


def smooth_motion(rng):
    """Random smooth q_WC(t), theta(t) and their exact time derivatives."""
    a0, a1 = rng.normal(size=6) * 0.5, rng.normal(size=6) * 0.5
    w = rng.uniform(0.5, 2.0, size=6)
    b = rng.uniform(-1, 1, size=6)

    def f(t):
        x = b + a0 * np.sin(w * t) + a1 * np.cos(0.5 * w * t)
        dx = a0 * w * np.cos(w * t) - a1 * 0.5 * w * np.sin(0.5 * w * t)
        return x[0:3], dx[0:3], x[3:6], dx[3:6]
    return f


def test_V_WE_matches_finite_differences():
    """Oracle: central finite differences of q_WE along a random smooth motion (Eq. 15)."""
    rng = np.random.default_rng(43)
    h = 1e-6
    for _ in range(6):
        L = tuple(rng.uniform(0.1, 0.3, size=3))
        f = smooth_motion(rng)
        for t in rng.uniform(0, 5, size=3):
            qC, dqC, th, dth = f(t)
            V = V_WE(qC, dqC, th, dth, *L)
            qp = fk_world_oracle(f(t + h)[0], f(t + h)[2], L)
            qm = fk_world_oracle(f(t - h)[0], f(t - h)[2], L)
            np.testing.assert_allclose(V, (qp - qm) / (2 * h), rtol=0, atol=1e-8)


def test_tracking_error_is_A_times_difference():
    """Oracle: Eq. 19 as a matrix product e_o = A(Phi_E) (q_R - q_E)."""
    rng = np.random.default_rng(44)
    for _ in range(10):
        qR = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)])
        qE = qR + rng.normal(size=3) * np.array([0.1, 0.1, 0.5])
        c, s = math.cos(qE[2]), math.sin(qE[2])
        A = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        np.testing.assert_allclose(tracking_error(qR, qE), A @ (qR - qE), atol=1e-14)


def test_tracking_error_rotation_invariance():
    """Oracle: rotating and translating the world frame leaves e_o unchanged (it lives in E's frame)."""
    rng = np.random.default_rng(45)
    for _ in range(10):
        qR = rng.normal(size=3)
        qE = qR + rng.normal(size=3) * 0.2
        psi, tr = rng.uniform(-math.pi, math.pi), rng.normal(size=2)

        def move(q):
            p = rot(psi) @ q[:2] + tr
            return np.array([p[0], p[1], q[2] + psi])
        np.testing.assert_allclose(tracking_error(move(qR), move(qE)),
                                   tracking_error(qR, qE), atol=1e-13)


def test_tracking_error_wraps_heading():
    """Oracle: angles 2 pi apart are the same heading."""
    e = tracking_error(np.array([0.0, 0.0, math.pi - 0.1]), np.array([0.0, 0.0, -math.pi + 0.1]))
    assert e[2] == pytest.approx(-0.2, abs=1e-12)


def test_target_point_is_eq33():
    """Oracle: Eq. 33, P = [0, D, 0] in the platform frame with D = L1 sin45 + L2 sin135 + L3."""
    for L in (L_PAPER, (0.1, 0.25, 0.3)):
        D = L[0] * math.sin(math.pi / 4) + L[1] * math.sin(3 * math.pi / 4) + L[2]
        pP = ee.target_point_local(THETA_D, *L)
        if L[0] == L[1]:
            np.testing.assert_allclose(pP, [0.0, D, 0.0], atol=1e-15)
        else:
            # with L1 != L2 the posture's x offset is (L1 - L2) cos45, and y is still D
            np.testing.assert_allclose(pP, [(L[0] - L[1]) * math.sqrt(0.5), D, 0.0], atol=1e-15)


def test_posture_error_zero_at_desired_posture():
    """Oracle: Eq. 34 / 48; e = 0 whenever theta = theta_d, for any platform pose."""
    rng = np.random.default_rng(46)
    pP = ee.target_point_local(THETA_D, *L_PAPER)
    for _ in range(10):
        q_WC = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-4, 4)])
        e = posture_error(q_WC, q_WE(q_WC, THETA_D, *L_PAPER), pP)
        np.testing.assert_allclose(e, 0.0, atol=1e-14)


def test_posture_error_equals_eq48():
    """Oracle: Eq. 48 typed out (e4 = x_E - x_P, e5 = y_E - D, e6 = theta123 - pi/2), equal links."""
    rng = np.random.default_rng(47)
    L1, L2, L3 = L_PAPER
    D = L1 * math.sin(math.pi / 4) + L2 * math.sin(3 * math.pi / 4) + L3
    pP = ee.target_point_local(THETA_D, *L_PAPER)
    for _ in range(10):
        q_WC = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-4, 4)])
        t = THETA_D + rng.normal(size=3) * 0.3
        e = posture_error(q_WC, q_WE(q_WC, t, *L_PAPER), pP)
        e48 = [L1 * math.cos(t[0]) + L2 * math.cos(t[0] + t[1]) + L3 * math.cos(sum(t)),
               L1 * math.sin(t[0]) + L2 * math.sin(t[0] + t[1]) + L3 * math.sin(sum(t)) - D,
               sum(t) - math.pi / 2]
        np.testing.assert_allclose(e, e48, atol=1e-14)


def test_posture_error_rate_matches_finite_differences():
    """Oracle: central finite differences of posture_error along a smooth motion (Eq. 35)."""
    rng = np.random.default_rng(48)
    h = 1e-6
    for L in (L_PAPER, (0.12, 0.2, 0.25)):
        pP = ee.target_point_local(THETA_D, *L)
        for _ in range(4):
            f = smooth_motion(rng)

            def e_at(t):
                qC, _, th, _ = f(t)
                return posture_error(qC, q_WE(qC, th, *L), pP)
            for t in rng.uniform(0, 5, size=3):
                qC, dqC, th, dth = f(t)
                qE = q_WE(qC, th, *L)
                VE = V_WE(qC, dqC, th, dth, *L)
                de = posture_error_rate(qC, dqC, VE, posture_error(qC, qE, pP), pP)
                dfd = (e_at(t + h) - e_at(t - h)) / (2 * h)
                dfd[2] = ee.wrap_angle(e_at(t + h)[2] - e_at(t - h)[2]) / (2 * h)
                np.testing.assert_allclose(de, dfd, rtol=0, atol=1e-8)


def test_posture_error_rate_is_printed_eq35_for_paper_posture():
    """Oracle: Eq. 35 typed out, G (V_E - V_C) + [w (e5 + D), -w e4, 0], equal links (x_P = 0)."""
    rng = np.random.default_rng(49)
    L = L_PAPER
    D = L[0] * math.sin(math.pi / 4) + L[1] * math.sin(3 * math.pi / 4) + L[2]
    pP = ee.target_point_local(THETA_D, *L)
    for _ in range(6):
        qC = rng.normal(size=3)
        dqC = rng.normal(size=3)
        th, dth = THETA_D + rng.normal(size=3) * 0.2, rng.normal(size=3)
        qE = q_WE(qC, th, *L)
        VE = V_WE(qC, dqC, th, dth, *L)
        e = posture_error(qC, qE, pP)
        c, s = math.cos(qC[2]), math.sin(qC[2])
        G = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1.0]])
        w = dqC[2]
        want = G @ (VE - dqC) + np.array([w * (e[1] + D), -w * e[0], 0.0])
        np.testing.assert_allclose(posture_error_rate(qC, dqC, VE, e, pP), want, atol=1e-14)


def test_table2_angle_convention():
    """Oracle: Table 2 with the arm at (45, 90, -45) deg and Phi_E = 5 deg: Phi_C = 5 deg,
    and e6 = theta123 - pi/2 = Phi_E - Phi_C (Eq. 48)."""
    qE = np.array([0.395, 0.395, math.radians(5.0)])
    qC = ee.platform_pose_for(qE, THETA_D, *L_PAPER)
    assert math.degrees(qC[2]) == pytest.approx(5.0, abs=1e-12)
    # E sits D ahead of C along the platform's Y0 axis
    D = 0.18 * (2 * math.sqrt(0.5) + 1)
    np.testing.assert_allclose(qE[:2] - qC[:2], D * np.array([-math.sin(qC[2]), math.cos(qC[2])]),
                               atol=1e-14)
    pP = ee.target_point_local(THETA_D, *L_PAPER)
    for dth in (np.zeros(3), np.array([0.1, -0.05, 0.2])):
        th = THETA_D + dth
        qE2 = q_WE(qC, th, *L_PAPER)
        e = posture_error(qC, qE2, pP)
        assert e[2] == pytest.approx(sum(th) - math.pi / 2, abs=1e-14)
        assert e[2] == pytest.approx(qE2[2] - qC[2], abs=1e-14)


def test_kinematics_record_against_the_oracles():
    """Oracle: chain composition (q_WE), finite differences (V_WE, de/dt), Eq. 19 as A (q_R - q_E),
    Eq. 34 as G (q_E - q_C) - p_P and det J = L1 L2 sin(theta2), all through one call of
    kinematics(), the form the control laws use."""
    rng = np.random.default_rng(50)
    h = 1e-6
    for L in (L_PAPER, (0.12, 0.2, 0.25)):
        pP = ee.target_point_local(THETA_D, *L)
        f = smooth_motion(rng)
        for t in rng.uniform(0, 5, size=4):
            qC, dqC, th, dth = f(t)
            qR = fk_world_oracle(qC, th, L) + rng.normal(size=3) * np.array([0.05, 0.05, 0.3])
            k = ee.kinematics(tuple(qC), tuple(dqC), tuple(th), tuple(dth), tuple(qR), *L, pP)
            qE = fk_world_oracle(qC, th, L)
            np.testing.assert_allclose(k.q_WE, qE, atol=1e-14)
            qp = fk_world_oracle(f(t + h)[0], f(t + h)[2], L)
            qm = fk_world_oracle(f(t - h)[0], f(t - h)[2], L)
            np.testing.assert_allclose(k.V_WE, (qp - qm) / (2 * h), rtol=0, atol=1e-8)
            assert k.detJ == pytest.approx(L[0] * L[1] * math.sin(th[1]), rel=1e-12, abs=1e-15)
            c, s = math.cos(qE[2]), math.sin(qE[2])
            A = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
            d = qR - qE
            d[2] = (d[2] + math.pi) % (2 * math.pi) - math.pi
            np.testing.assert_allclose(k.e_o, A @ d, atol=1e-14)
            cC, sC = math.cos(qC[2]), math.sin(qC[2])
            G = np.array([[cC, sC, 0.0], [-sC, cC, 0.0], [0.0, 0.0, 1.0]])
            e = G @ (qE - qC) - np.array(pP)
            e[2] = (e[2] + math.pi) % (2 * math.pi) - math.pi
            np.testing.assert_allclose(k.e, e, atol=1e-14)

            def e_at(tt):
                q, _, a, _ = f(tt)
                return posture_error(q, fk_world_oracle(q, a, L), pP)
            dfd = (e_at(t + h) - e_at(t - h)) / (2 * h)
            dfd[2] = ee.wrap_angle(e_at(t + h)[2] - e_at(t - h)[2]) / (2 * h)
            np.testing.assert_allclose(k.de, dfd, rtol=0, atol=1e-8)
            assert (k.c_C, k.s_C, k.c_E, k.s_E) == pytest.approx((cC, sC, c, s), abs=1e-15)
