"""Independent-oracle tests of omms.kernels.arm (Eqs. 16-18 and the appendix).

Oracles: central finite differences, numpy.linalg.det, a sympy Lagrangian
derivation written here, Pinocchio's CRBA / RNEA on an equivalent model, and
conservation of kinetic energy of the unforced arm.

The kernels take tuples (link_vectors, joint_trig) and return tuples, 9-tuples
for matrices; the helpers below wrap them as arrays for numpy.
"""
import math

import numpy as np
import pytest
import sympy as sp

from omms.kernels import arm


def fk_local(theta, L1, L2, L3):
    """Eq. 16 as an array, from the kernel's link vectors."""
    return np.array(arm.fk_local(*arm.link_vectors(theta, L1, L2, L3)))


def jacobian(theta, L1, L2, L3):
    """Eq. 17 as a 3x3 array."""
    X, Y, _ = arm.link_vectors(theta, L1, L2, L3)
    return np.array(arm.jacobian(X, Y)).reshape(3, 3)


def mass_matrix_derived(theta, m1, m2, m3, L1, L2, L3):
    return np.array(arm.mass_matrix_derived(arm.joint_trig(theta), m1, m2, m3, L1, L2,
                                            L3)).reshape(3, 3)


def coriolis_derived(theta, dtheta, m1, m2, m3, L1, L2, L3):
    return np.array(arm.coriolis_derived(arm.joint_trig(theta), dtheta, m1, m2, m3, L1, L2, L3))


def mass_matrix_printed(theta, m1, m2, m3, Lo):
    return np.array(arm.mass_matrix_printed(arm.joint_trig(theta), m1, m2, m3, Lo)).reshape(3, 3)


def coriolis_printed(theta, dtheta, m1, m2, m3, Lo):
    return np.array(arm.coriolis_printed(arm.joint_trig(theta), dtheta, m1, m2, m3, Lo))


def random_arm(rng):
    """Unequal link lengths (m) and masses (kg)."""
    L = rng.uniform(0.1, 0.4, size=3)
    m = rng.uniform(0.3, 2.0, size=3)
    return m, L


# --------------------------------------------------------------------------
# Kinematics
# --------------------------------------------------------------------------

def test_fk_local_hand_values():
    """Oracle: hand geometry; straight arm along x, and the desired posture (45, 90, -45) deg."""
    np.testing.assert_allclose(fk_local(np.zeros(3), 0.1, 0.2, 0.3), [0.6, 0.0, 0.0],
                               atol=1e-15)
    th = np.radians([45.0, 90.0, -45.0])
    s = math.sqrt(0.5)
    # link1 at 45 deg, link2 at 135 deg, link3 at 90 deg
    np.testing.assert_allclose(fk_local(th, 0.1, 0.2, 0.3),
                               [0.1 * s - 0.2 * s, 0.1 * s + 0.2 * s + 0.3, math.pi / 2],
                               atol=1e-15)


def test_jacobian_matches_finite_differences():
    """Oracle: central finite differences of fk_local (Eq. 16 -> Eq. 17)."""
    rng = np.random.default_rng(11)
    h = 1e-6
    for _ in range(10):
        _, L = random_arm(rng)
        th = rng.uniform(-math.pi, math.pi, size=3)
        J = jacobian(th, *L)
        Jfd = np.empty((3, 3))
        for j in range(3):
            d = np.zeros(3)
            d[j] = h
            Jfd[:, j] = (fk_local(th + d, *L) - fk_local(th - d, *L)) / (2 * h)
        np.testing.assert_allclose(J, Jfd, rtol=0, atol=1e-8)


def test_jacobian_det():
    """Oracle: numpy.linalg.det of the Jacobian and the closed form L1 L2 sin(theta2)."""
    rng = np.random.default_rng(12)
    for _ in range(10):
        _, L = random_arm(rng)
        th = rng.uniform(-math.pi, math.pi, size=3)
        d = arm.jacobian_det(th, L[0], L[1])
        assert d == pytest.approx(np.linalg.det(jacobian(th, *L)), rel=1e-10, abs=1e-14)
        assert d == pytest.approx(L[0] * L[1] * math.sin(th[1]), rel=1e-12, abs=1e-15)
    assert arm.jacobian_det(np.array([0.3, 0.0, 1.0]), 0.2, 0.3) == 0.0


# --------------------------------------------------------------------------
# Dynamics: sympy Lagrangian oracle
# --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def lagrange():
    """M(q) = d^2T/d(dq)^2 and V(q, dq) = d/dt(dT/d dq) - dT/dq at zero acceleration."""
    q = sp.symbols("q1:4")
    w = sp.symbols("w1:4")
    m = sp.symbols("m1:4")
    Ls = sp.symbols("L1:4")
    a1, a12, a123 = q[0], q[0] + q[1], q[0] + q[1] + q[2]
    e = lambda a: sp.Matrix([sp.cos(a), sp.sin(a)])  # noqa: E731
    p1 = Ls[0] / 2 * e(a1)
    p2 = Ls[0] * e(a1) + Ls[1] / 2 * e(a12)
    p3 = Ls[0] * e(a1) + Ls[1] * e(a12) + Ls[2] / 2 * e(a123)
    T = 0
    for mi, pi in zip(m, (p1, p2, p3)):
        v = pi.jacobian(sp.Matrix(q)) * sp.Matrix(w)
        T += sp.Rational(1, 2) * mi * (v.T * v)[0, 0]
    T = sp.expand(T)
    M = sp.hessian(T, w)
    dTdw = [sp.diff(T, wi) for wi in w]
    # d/dt(dT/dw_i) with ddq = 0 is sum_k d(dT/dw_i)/dq_k * w_k
    V = [sum(sp.diff(dTdw[i], q[k]) * w[k] for k in range(3)) - sp.diff(T, q[i])
         for i in range(3)]
    args = (q, w, m, Ls)
    fM = sp.lambdify(args, M, "numpy")
    fV = sp.lambdify(args, V, "numpy")
    return (lambda th, mm, LL: np.array(fM(th, np.zeros(3), mm, LL), dtype=float),
            lambda th, dth, mm, LL: np.array(fV(th, dth, mm, LL), dtype=float))


def test_mass_matrix_derived_vs_sympy_lagrangian(lagrange):
    """Oracle: sympy Hessian of the kinetic energy of three point masses at link centres."""
    fM, _ = lagrange
    rng = np.random.default_rng(13)
    for _ in range(10):
        m, L = random_arm(rng)
        th = rng.uniform(-math.pi, math.pi, size=3)
        np.testing.assert_allclose(mass_matrix_derived(th, *m, *L), fM(th, m, L),
                                   rtol=1e-12, atol=1e-14)


def test_coriolis_derived_vs_sympy_lagrangian(lagrange):
    """Oracle: Lagrange's equations from sympy with zero acceleration."""
    _, fV = lagrange
    rng = np.random.default_rng(14)
    for _ in range(10):
        m, L = random_arm(rng)
        th = rng.uniform(-math.pi, math.pi, size=3)
        dth = rng.normal(size=3) * 2
        np.testing.assert_allclose(coriolis_derived(th, dth, *m, *L), fV(th, dth, m, L),
                                   rtol=1e-11, atol=1e-13)


def test_mass_matrix_derived_spd_on_grid():
    """Oracle: symmetry and numpy eigenvalues > 0 over a (theta2, theta3) grid."""
    rng = np.random.default_rng(15)
    m, L = random_arm(rng)
    g = np.linspace(-math.pi, math.pi, 37)
    for t2 in g:
        for t3 in g:
            M = mass_matrix_derived(np.array([0.7, t2, t3]), *m, *L)
            np.testing.assert_array_equal(M, M.T)
            assert np.linalg.eigvalsh(M).min() > 0


# --------------------------------------------------------------------------
# Dynamics: Pinocchio oracle
# --------------------------------------------------------------------------

def pinocchio_arm(m, L):
    pin = pytest.importorskip("pinocchio")
    model = pin.Model()
    parent = 0
    offsets = (0.0, L[0], L[1])
    for i in range(3):
        placement = pin.SE3(np.eye(3), np.array([offsets[i], 0.0, 0.0]))
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"j{i + 1}")
        inertia = pin.Inertia(float(m[i]), np.array([L[i] / 2, 0.0, 0.0]), np.zeros((3, 3)))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        parent = jid
    model.gravity.linear = np.zeros(3)
    return pin, model, model.createData()


def test_mass_matrix_and_coriolis_vs_pinocchio():
    """Oracle: Pinocchio CRBA (inertia) and RNEA with zero acceleration and gravity (V1)."""
    rng = np.random.default_rng(16)
    for _ in range(8):
        m, L = random_arm(rng)
        pin, model, data = pinocchio_arm(m, L)
        th = rng.uniform(-math.pi, math.pi, size=3)
        dth = rng.normal(size=3) * 2
        Mp = pin.crba(model, data, th).copy()
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        np.testing.assert_allclose(mass_matrix_derived(th, *m, *L), Mp, rtol=1e-10,
                                   atol=1e-13)
        Vp = pin.rnea(model, data, th, dth, np.zeros(3)).copy()
        np.testing.assert_allclose(coriolis_derived(th, dth, *m, *L), Vp, rtol=1e-10,
                                   atol=1e-13)


def test_joint_accelerations_vs_pinocchio_aba():
    """Oracle: Pinocchio ABA forward dynamics for a random torque (derived variant)."""
    rng = np.random.default_rng(17)
    for _ in range(5):
        m, L = random_arm(rng)
        pin, model, data = pinocchio_arm(m, L)
        th = rng.uniform(-math.pi, math.pi, size=3)
        dth, tau = rng.normal(size=3), rng.normal(size=3)
        got = arm.joint_accelerations(th, dth, tau, *m, *L, 9.8, False)
        np.testing.assert_allclose(got, pin.aba(model, data, th, dth, tau), rtol=1e-9,
                                   atol=1e-9)


# --------------------------------------------------------------------------
# Energy conservation of the unforced arm
# --------------------------------------------------------------------------

def test_unforced_arm_conserves_kinetic_energy():
    """Oracle: physics; with tau = 0 (no gravity work in the horizontal plane) 0.5 qd^T M qd is
    constant, and so is the momentum (M qd)_1 conjugate to the cyclic coordinate theta1."""
    rng = np.random.default_rng(18)
    m, L = random_arm(rng)
    x = np.concatenate([rng.uniform(-1, 1, size=3),
                        np.array([1.0, -2.0, 3.0]) * rng.uniform(0.8, 1.2, size=3)])

    def f(x):
        return np.concatenate([x[3:], arm.joint_accelerations(x[:3], x[3:], np.zeros(3), *m, *L,
                                                              9.8, False)])

    def energy(x):
        return 0.5 * x[3:] @ mass_matrix_derived(x[:3], *m, *L) @ x[3:]

    def momentum1(x):
        return (mass_matrix_derived(x[:3], *m, *L) @ x[3:])[0]

    E0, p0 = energy(x), momentum1(x)
    h = 1e-3
    Es, ps, q2 = [], [], []  # q2: relative joint angles theta2, theta3
    for _ in range(int(3.0 / h)):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        Es.append(energy(x))
        ps.append(momentum1(x))
        q2.append(x[1:3].copy())
    assert np.max(np.abs(np.array(Es) / E0 - 1.0)) < 1e-8
    assert np.max(np.abs(np.array(ps) - p0)) < 1e-8 * abs(p0) + 1e-10
    # the motion must actually have exercised the configuration dependence of M
    assert np.all(np.ptp(np.array(q2), axis=0) > 0.8)


# --------------------------------------------------------------------------
# The appendix as printed
# --------------------------------------------------------------------------

PAPER_M, PAPER_L = 0.95, 0.18


def test_printed_mass_matrix_not_positive_definite_on_large_region():
    """Oracle: numpy eigenvalues; the printed M1 is indefinite on > 10 % of the (theta2, theta3) plane."""
    g = np.linspace(-math.pi, math.pi, 61)
    bad = 0
    for t2 in g:
        for t3 in g:
            M = mass_matrix_printed(np.array([0.0, t2, t3]), PAPER_M, PAPER_M, PAPER_M, PAPER_L)
            np.testing.assert_array_equal(M, M.T)
            bad += np.linalg.eigvalsh(M).min() <= 0
    assert bad / g.size ** 2 > 0.10


def test_printed_mass_matrix_differs_from_derived(lagrange):
    """Oracle: sympy Lagrangian; printed M12 lacks the constant (m2/4 + 5 m3/4) L^2 term."""
    fM, _ = lagrange
    m = np.array([0.8, 1.1, 1.3])
    L = np.full(3, PAPER_L)
    # at theta2 = theta3 = pi/2 every cosine vanishes: the printed M12 is 0, the true one is not
    th = np.array([0.2, math.pi / 2, math.pi / 2])  # c2 = 0, c3 = 0, c23 = -1
    Mp = mass_matrix_printed(th, *m, PAPER_L)
    Mt = fM(th, m, L)
    const12 = (m[1] / 4 + m[2] + m[2] / 4) * PAPER_L ** 2
    assert Mt[0, 1] - Mp[0, 1] == pytest.approx(const12, rel=1e-12)
    assert mass_matrix_derived(th, *m, *L)[0, 1] == pytest.approx(Mt[0, 1], rel=1e-12)
    assert not np.allclose(Mp, Mt, rtol=1e-3)


def test_printed_mass_matrix_agrees_with_lagrangian_where_it_should(lagrange):
    """Oracle: sympy Lagrangian with L1 = L2 = L3; printed M22 and M33 are right."""
    fM, _ = lagrange
    rng = np.random.default_rng(19)
    for _ in range(8):
        m = rng.uniform(0.3, 2.0, size=3)
        th = rng.uniform(-math.pi, math.pi, size=3)
        Mp = mass_matrix_printed(th, *m, PAPER_L)
        Mt = fM(th, m, np.full(3, PAPER_L))
        assert Mp[1, 1] == pytest.approx(Mt[1, 1], rel=1e-12)
        assert Mp[2, 2] == pytest.approx(Mt[2, 2], rel=1e-12)
        Md = mass_matrix_derived(th, *m, PAPER_L, PAPER_L, PAPER_L)
        assert Mp[1, 1] == pytest.approx(Md[1, 1], rel=1e-12)
        assert Mp[2, 2] == pytest.approx(Md[2, 2], rel=1e-12)
        # the constant term of M11 agrees too; M12, M13, M23 lack constants, M11 halves its c2 term
        assert Mp[0, 0] - Md[0, 0] == pytest.approx(
            -(m[1] / 2 + m[2]) * PAPER_L ** 2 * math.cos(th[1]), rel=1e-9, abs=1e-15)
        # and the derived code equals the Lagrangian for equal links too
        np.testing.assert_allclose(mass_matrix_derived(th, *m, *np.full(3, PAPER_L)), Mt,
                                   rtol=1e-12)


def test_printed_terms_typed_from_appendix():
    """Oracle: appendix entries typed out at one state (M11, V11, V21, V31, G11 as printed)."""
    m1, m2, m3, Lo, g = 0.7, 0.9, 1.2, 0.2, 9.8
    t1, t2, t3 = 0.3, -1.1, 0.8
    w1, w2, w3 = 0.5, -1.5, 2.0
    th, dth = np.array([t1, t2, t3]), np.array([w1, w2, w3])
    L2o = Lo ** 2
    M11 = ((m1 + 5 * m2 + 9 * m3) * L2o / 4 + (m2 / 2 + m3) * L2o * math.cos(t2)
           + m3 * L2o * math.cos(t2 + t3) + m3 * L2o * math.cos(t3))
    assert mass_matrix_printed(th, m1, m2, m3, Lo)[0, 0] == pytest.approx(M11, rel=1e-14)
    h = m3 / 2 * L2o
    s2, s3, s23 = math.sin(t2), math.sin(t3), math.sin(t2 + t3)
    V11 = (-(m2 / 2 + m3) * L2o * (2 * w1 * w2 + w2 ** 2) * s2
           - h * (2 * w1 * w2 + 2 * w1 * w3 + 2 * w2 * w3 + w2 ** 2 + w3 ** 2) * s23
           - h * (2 * w1 * w3 + 2 * w2 * w3 + w3 ** 2) * s3)
    V21 = (-(m2 / 2 + m3) * L2o * w1 * w2 * s2 - h * (w1 * w2 + w1 * w3) * s23
           - h * (2 * w1 * w3 + 2 * w2 * w3 + w3 ** 2) * s3)
    Vp = coriolis_printed(th, dth, m1, m2, m3, Lo)
    assert Vp[0] == pytest.approx(V11, rel=1e-13)
    assert Vp[1] == pytest.approx(V21, rel=1e-13)
    V31 = (-h * (w1 * w2 + w1 * w3) * math.sin(t2 + t3) - h * (w1 * w3 + w2 * w3) * math.sin(t3)
           + h * (w1 ** 2 + w1 * w2 + w1 * w3) * math.sin(t2 + t3)
           + h * (w1 ** 2 + w2 ** 2 + 2 * w1 * w2 + w1 * w3 + w2 * w3) * math.sin(t3))
    assert coriolis_printed(th, dth, m1, m2, m3, Lo)[2] == pytest.approx(V31, rel=1e-13)
    G11 = ((m1 / 2 + m2 + m3) * g * Lo * math.cos(t1) + (m2 / 2 + m3) * g * Lo * math.cos(t1 + t2)
           + m3 / 2 * g * Lo * math.cos(t1 + t2 + t3))
    assert arm.gravity_printed(th, m1, m2, m3, Lo, g)[0] == pytest.approx(G11, rel=1e-14)


def test_derived_variant_has_no_gravity():
    """Oracle: vertical joint axes, gravity does no work; joint_accelerations ignores g."""
    rng = np.random.default_rng(20)
    m, L = random_arm(rng)
    th, dth, tau = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    a = arm.joint_accelerations(th, dth, tau, *m, *L, 9.8, False)
    b = arm.joint_accelerations(th, dth, tau, *m, *L, 0.0, False)
    np.testing.assert_array_equal(a, b)
