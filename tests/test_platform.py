"""Independent-oracle tests of omms.kernels.platform (paper Eqs. 1-14).

Oracles are the paper's printed formulas typed out here, numpy's linear
algebra, and a direct Newton evaluation of Eqs. 9-11 written in this file.
"""
import math

import numpy as np
import pytest

from omms.kernels import platform

L_DEF = 0.18
R_DEF = 0.04
SQ3 = math.sqrt(3.0)


def paper_Hinv(phi, L):
    """H^{-1} exactly as printed in Eqs. 5/6."""
    return np.array([
        [-math.sin(phi), math.cos(phi), L],
        [-math.sin(math.pi / 3 - phi), -math.cos(math.pi / 3 - phi), L],
        [math.sin(math.pi / 3 + phi), -math.cos(math.pi / 3 + phi), L],
    ])


def rot(phi):
    """R(Phi) of Eq. 1."""
    return np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])


#: Tangential drive directions in the platform frame (Eq. 3 as printed, values only):
#: D1 = [0, 1], D2 = -1/2 [sqrt3, 1], D3 = 1/2 [sqrt3, -1].
D_PLATFORM = (np.array([0.0, 1.0]), -0.5 * np.array([SQ3, 1.0]), 0.5 * np.array([SQ3, -1.0]))
#: Wheel positions / L in the platform frame (Eq. 2): radial (axle) directions.
P_UNIT = (np.array([1.0, 0.0]), 0.5 * np.array([-1.0, SQ3]), -0.5 * np.array([1.0, SQ3]))


def trig(phi):
    """``(S, C)`` of the heading, which every kernel of omms.kernels.platform takes."""
    return platform.wheel_directions(phi)


def mat(M9):
    """A row-major 9-tuple as a 3x3 array."""
    return np.array(M9).reshape(3, 3)


def random_cases(seed, n=8):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        phi = rng.uniform(-2 * math.pi, 2 * math.pi)
        L = rng.uniform(0.1, 0.4)
        yield rng, phi, L


def test_wheel_matrix_equals_printed_eq5():
    """Oracle: the printed Eq. 5 matrix entries, typed independently."""
    for _, phi, L in random_cases(1):
        np.testing.assert_allclose(mat(platform.wheel_matrix(*trig(phi), L)), paper_Hinv(phi, L),
                                   rtol=0, atol=1e-14)


def test_wheel_matrix_gram_structure():
    """Oracle: H^{-T} H^{-1} = diag(3/2, 3/2, 3 L^2) (orthogonality of the three rows' trig parts)."""
    for _, phi, L in random_cases(2):
        B = mat(platform.wheel_matrix(*trig(phi), L))
        np.testing.assert_allclose(B.T @ B, np.diag([1.5, 1.5, 3 * L * L]), rtol=0, atol=1e-13)


def test_wheel_matrix_inverse_is_numpy_inverse():
    """Oracle: numpy.linalg.inv of the printed H^{-1}."""
    for _, phi, L in random_cases(3):
        np.testing.assert_allclose(mat(platform.wheel_matrix_inverse(*trig(phi), L)),
                                   np.linalg.inv(paper_Hinv(phi, L)), rtol=1e-12, atol=1e-12)


def test_wheel_kinematics_round_trip():
    """Oracle: identity; wheel_speeds followed by platform_velocity returns dq."""
    for rng, phi, L in random_cases(4, n=12):
        r = rng.uniform(0.02, 0.1)
        dq = rng.normal(size=3) * np.array([0.5, 0.5, 2.0])
        z = platform.wheel_speeds(*trig(phi), dq, L, r)
        np.testing.assert_allclose(platform.platform_velocity(*trig(phi), z, L, r), dq,
                                   rtol=1e-12, atol=1e-13)
        # and the other way round
        z2 = rng.normal(size=3)
        dq2 = platform.platform_velocity(*trig(phi), z2, L, r)
        np.testing.assert_allclose(platform.wheel_speeds(*trig(phi), dq2, L, r), z2,
                                   rtol=1e-12, atol=1e-13)


def test_wheel_speeds_equal_rim_speed_of_contact_point():
    """Oracle: rigid-body velocity of wheel i's centre, projected on its world drive direction (Eq. 4)."""
    for rng, phi, L in random_cases(5):
        r = 0.04
        dq = rng.normal(size=3)
        z = platform.wheel_speeds(*trig(phi), dq, L, r)
        for i in range(3):
            p_w = rot(phi) @ (L * P_UNIT[i])                  # wheel centre offset in W
            v_w = dq[:2] + dq[2] * np.array([-p_w[1], p_w[0]])  # v_C + omega x p
            d_w = rot(phi) @ D_PLATFORM[i]
            assert z[i] * r == pytest.approx(v_w @ d_w, abs=1e-13)


def test_straight_line_steady_state_wheel_speeds():
    """Oracle: hand calculation, 0.01 m/s along X0 at phi = 0 gives (0, -sqrt3/2, +sqrt3/2) * 0.01/r."""
    z = platform.wheel_speeds(*trig(0.0), np.array([0.01, 0.0, 0.0]), L_DEF, R_DEF)
    np.testing.assert_allclose(z, [0.0, -0.2165063509, 0.2165063509], atol=1e-9)
    assert z[1] == pytest.approx(-0.21, abs=0.01)  # paper: omega2 = -omega3 = -0.21 rad/s
    assert z[1] == pytest.approx(-z[2], abs=1e-15)


def test_body_velocity_eq8():
    """Oracle: projection of dq on the heading (printed Eq. 8)."""
    for rng, phi, _ in random_cases(6):
        dq = rng.normal(size=3)
        v = platform.body_velocity(phi, dq)
        assert v[0] == pytest.approx(math.cos(phi) * dq[0] + math.sin(phi) * dq[1], abs=1e-14)
        assert v[1] == dq[2]


def paper_eq14(phi, fM, fA, L):
    """f_d of Eq. 14, each component typed out as printed."""
    f1 = (-fM[0] * math.sin(phi) - fM[1] * math.sin(math.pi / 3 - phi)
          + fM[2] * math.sin(math.pi / 3 + phi)
          + fA[0] * math.cos(phi) + fA[1] * math.cos(2 * math.pi / 3 + phi)
          + fA[2] * math.cos(4 * math.pi / 3 + phi))
    f2 = (fM[0] * math.cos(phi) - fM[1] * math.cos(math.pi / 3 - phi)
          - fM[2] * math.cos(math.pi / 3 + phi)
          + fA[0] * math.sin(phi) + fA[1] * math.sin(2 * math.pi / 3 + phi)
          + fA[2] * math.sin(4 * math.pi / 3 + phi))
    f3 = L * (fM[0] + fM[1] + fM[2])
    return np.array([f1, f2, f3])


def test_friction_disturbance_equals_printed_eq14():
    """Oracle: the printed Eq. 14 component formulas."""
    for rng, phi, L in random_cases(7, n=12):
        fM = rng.uniform(-4, 4, size=3)
        fA = rng.uniform(-3, 3, size=3)
        np.testing.assert_allclose(platform.friction_disturbance(*trig(phi), fM, fA, L),
                                   paper_eq14(phi, fM, fA, L), rtol=0, atol=1e-13)


def newton_acceleration(phi, dq, u, fM, fA, m, I, L, r, alpha, beta):
    """Eqs. 9-11 evaluated directly: wheel forces along world drive directions, axial F_A."""
    z = paper_Hinv(phi, L) @ dq / r         # wheel angular velocities (Eq. 6)
    force = np.zeros(2)
    torque = 0.0
    F_A = np.zeros(2)
    for i in range(3):
        v_wi = r * z[i]                       # rim speed
        f_i = alpha * u[i] - beta * v_wi      # Eq. 11
        force += (f_i - fM[i]) * (rot(phi) @ D_PLATFORM[i])
        torque += L * (f_i - fM[i])           # Eq. 10
        F_A += fA[i] * (rot(phi) @ P_UNIT[i])  # axial (radial) directions, as printed F_A
    acc_xy = (force - F_A) / m                # Eq. 9
    return np.array([acc_xy[0], acc_xy[1], torque / I])


def test_platform_acceleration_against_newton():
    """Oracle: direct Newton-Euler sum over wheels of Eqs. 9-11 (no matrices from the code);
    f_d comes from friction_disturbance, so the chain Eq. 14 -> Eq. 12 is checked end to end."""
    rng = np.random.default_rng(8)
    for _ in range(12):
        phi = rng.uniform(-math.pi, math.pi)
        m, I = rng.uniform(5, 15), rng.uniform(0.1, 0.5)
        L, r = rng.uniform(0.1, 0.3), rng.uniform(0.02, 0.08)
        alpha, beta = rng.uniform(0.05, 0.2), rng.uniform(1, 20)
        dq = rng.normal(size=3) * 0.3
        u = rng.uniform(-24, 24, size=3)
        fM = rng.uniform(-4, 4, size=3)
        fA = rng.uniform(-3, 3, size=3)
        fd = platform.friction_disturbance(*trig(phi), fM, fA, L)
        got = platform.platform_acceleration(*trig(phi), dq, u, fd, m, I, L, alpha, beta)
        want = newton_acceleration(phi, dq, u, fM, fA, m, I, L, r, alpha, beta)
        np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-12)


def test_eq13_matrices_consistent_with_acceleration():
    """Oracle: Eq. 12 residual, Mbar ddq + Vbar dq = u - u_d, u_d = H^T f_d / alpha, H = inv(printed H^-1)."""
    rng = np.random.default_rng(9)
    for _ in range(10):
        phi = rng.uniform(-math.pi, math.pi)
        m, I, L = rng.uniform(5, 15), rng.uniform(0.1, 0.5), rng.uniform(0.1, 0.3)
        alpha, beta = rng.uniform(0.05, 0.2), rng.uniform(1, 20)
        dq, u = rng.normal(size=3), rng.uniform(-24, 24, size=3)
        fd = rng.normal(size=3) * 3
        ddq = platform.platform_acceleration(*trig(phi), dq, u, fd, m, I, L, alpha, beta)
        Mbar, Vbar = map(mat, platform.eq13_matrices(*trig(phi), m, I, L, alpha, beta))
        H = np.linalg.inv(paper_Hinv(phi, L))
        np.testing.assert_allclose(Mbar, H.T @ np.diag([m, m, I]) / alpha, rtol=1e-12)
        np.testing.assert_allclose(Vbar, H.T @ np.diag([1.5 * beta, 1.5 * beta, 3 * beta * L * L])
                                   / alpha, rtol=1e-12)
        u_d = H.T @ fd / alpha
        np.testing.assert_allclose(Mbar @ ddq + Vbar @ dq, u - u_d, rtol=1e-10, atol=1e-10)


def test_friction_disturbance_opposes_motion_direction():
    """Oracle: physics sign check, equal positive f_M on all wheels give pure torque L*sum f_M
    and no net force; a positive f_A on all wheels gives no net force (symmetric radial)."""
    fd = platform.friction_disturbance(*trig(0.3), np.full(3, 2.0), np.zeros(3), 0.2)
    np.testing.assert_allclose(fd, [0.0, 0.0, 1.2], atol=1e-14)
    fd = platform.friction_disturbance(*trig(0.3), np.zeros(3), np.full(3, 2.0), 0.2)
    np.testing.assert_allclose(fd, [0.0, 0.0, 0.0], atol=1e-14)


def test_axial_slip_velocity_is_radial_projection():
    """Oracle: wheel-centre velocity projected on the world radial (axle) direction; zero for pure spin."""
    for rng, phi, L in random_cases(10):
        dq = rng.normal(size=3)
        va = platform.axial_slip_velocity(*trig(phi), dq)
        for i in range(3):
            p_w = rot(phi) @ (L * P_UNIT[i])
            v_w = dq[:2] + dq[2] * np.array([-p_w[1], p_w[0]])
            assert va[i] == pytest.approx(v_w @ (rot(phi) @ P_UNIT[i]), abs=1e-13)
