"""The kinematic controller (Eq. 21) against its own closed-loop promise, Eq. 29.

If the joints follow the commanded rates dtheta_d exactly, the tracking error
obeys de_o/dt = -K e_o, i.e. e_i(t) = e_i(0) exp(-k_i t), whatever the platform
does.  The oracle is that exponential; the closed loop is integrated here with
RK4 (1 ms), dtheta_d taken from the log of omms.kernels.laws.paper.paper_law at
every RK stage, the platform moved along a prescribed smooth motion, and e_o computed
with an in-test forward-kinematics/error formula (independent of omms).
"""
import dataclasses
import math

import numpy as np
import pytest

import omms
from omms.sim import pack
from omms.kernels.endeffector import kinematics
from omms.kernels.laws.paper import paper_law
from omms.kernels.records import Measurement, Reference
from omms.model.path import PathSpec, Segment

ZERO3 = (0.0, 0.0, 0.0)


def fk_world(qC, th, L):
    """End-effector pose in W, Phi_E = Phi_C + theta123 - pi/2 (package convention, Table 2)."""
    a1, a12, a123 = qC[2] + th[0], qC[2] + th[0] + th[1], qC[2] + th[0] + th[1] + th[2]
    return np.array([qC[0] + L[0] * math.cos(a1) + L[1] * math.cos(a12) + L[2] * math.cos(a123),
                     qC[1] + L[0] * math.sin(a1) + L[1] * math.sin(a12) + L[2] * math.sin(a123),
                     a123 - math.pi / 2])


def e_o(qR, qE):
    """Eq. 19 written out."""
    c, s = math.cos(qE[2]), math.sin(qE[2])
    d = qR - qE
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1],
                     (d[2] + math.pi) % (2 * math.pi) - math.pi])


def platform_motion(qC0):
    """A prescribed smooth platform motion q_WC(t) near the reference, with its exact rate."""
    def q(t):
        return qC0 + np.array([0.01 * t + 0.003 * math.sin(1.3 * t),
                               0.004 * (1 - math.cos(0.9 * t)),
                               0.05 * math.sin(0.7 * t)])

    def dq(t):
        return np.array([0.01 + 0.0039 * math.cos(1.3 * t), 0.0036 * math.sin(0.9 * t),
                         0.035 * math.cos(0.7 * t)])
    return q, dq


def setup(scenario):
    ctl = pack.controller_record(scenario)
    a = scenario.robot.arm
    L = (a.L1, a.L2, a.L3)
    ini = scenario.initial
    th0 = np.radians(ini.theta_deg)
    qE0 = np.array([ini.X_E, ini.Y_E, math.radians(ini.Phi_E_deg)])
    # platform pose that puts E at Table 2's qE0 (by hand: Phi_C = Phi_E + pi/2 - theta123)
    phiC = qE0[2] + math.pi / 2 - th0.sum()
    p = fk_world(np.array([0.0, 0.0, phiC]), th0, L)
    qC0 = np.array([qE0[0] - p[0], qE0[1] - p[1], phiC])
    return ctl, L, th0, qC0


def paper_sample(q_WC, dq_WC, th, dth, ref, ctl):
    """One sample of the paper's law from its initial state, on a measurement with no
    disturbance and nothing applied or clipped before; ``ref`` is a 9-row of
    Path.reference. Returns the Kinematics the law was given and its PaperLog."""
    y = Measurement(tuple(q_WC), tuple(dq_WC), tuple(th), tuple(dth), ZERO3, ZERO3, (False,) * 6,
                    ZERO3, ZERO3)
    r = Reference(tuple(ref[0:3]), tuple(ref[3:6]), tuple(ref[6:9]))
    m = ctl.model
    kin = kinematics(y.q_WC, y.dq_WC, y.theta, y.dtheta, r.q_R, m.L1, m.L2, m.L3, ctl.p_P)
    _, _, _, log = paper_law(y, r, kin, pack.initial_law_state(), ctl)
    return kin, log


def desired_rates(t, th, dth_guess, path, qC, dqC, ctl):
    _, log = paper_sample(qC(t), dqC(t), th, dth_guess, path.reference(t)[0], ctl)
    return np.array([log.dtheta1_d, log.dtheta2_d, log.dtheta3_d])


def run_closed_loop(scenario, t_end=3.0, h=1e-3, iterations=1):
    """Integrate dtheta/dt = dtheta_d(t, theta) by RK4; return times and e_o(t).

    ``iterations`` > 1 solves the algebraic loop dtheta = dtheta_d(dtheta) by
    fixed-point iteration (needed when Eq. 21 uses the measured Phi_E rate).
    """
    ctl, L, th, qC0 = setup(scenario)
    path = scenario.path_model
    qC, dqC = platform_motion(qC0)
    guess = np.zeros(3)

    def f(t, th):
        nonlocal guess
        d = guess
        for _ in range(iterations):
            d = desired_rates(t, th, d, path, qC, dqC, ctl)
        guess = d
        return d

    ts = [0.0]
    es = [e_o(path.reference(0.0)[0, 0:3], fk_world(qC(0.0), th, L))]
    t = 0.0
    for _ in range(int(round(t_end / h))):
        k1 = f(t, th)
        k2 = f(t + h / 2, th + h / 2 * k1)
        k3 = f(t + h / 2, th + h / 2 * k2)
        k4 = f(t + h, th + h * k3)
        th = th + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
        ts.append(t)
        es.append(e_o(path.reference(t)[0, 0:3], fk_world(qC(t), th, L)))
    return np.array(ts), np.array(es), np.array(ctl.gains.K)


def with_gains_and_path(scenario, K=None, path=None, phi_dot_E=None):
    ctrl = scenario.controller
    if K is not None:
        ctrl = dataclasses.replace(ctrl, gains=dataclasses.replace(ctrl.gains, K=K))
    if phi_dot_E is not None:
        ctrl = dataclasses.replace(ctrl, phi_dot_E=phi_dot_E)
    out = dataclasses.replace(scenario, controller=ctrl)
    if path is not None:
        out = dataclasses.replace(out, path=path)
    return out


ARC_PATH = PathSpec(X0=0.4, Y0=0.4, heading0_deg=0.0, speed=0.01,
                    segments=(Segment("arc", radius=0.3, angle_deg=90.0),))


def assert_exponential(ts, es, K, rtol):
    assert np.all(np.abs(es[0]) > 1e-3), "the test needs a non-zero initial error"
    want = es[0] * np.exp(-np.outer(ts, K))
    rel = np.abs(es / want - 1.0)
    assert rel.max() < rtol, f"max relative deviation {rel.max():.3g}"
    # and the error really decayed by orders of magnitude (not a trivially static loop)
    assert np.all(np.abs(es[-1]) < 0.1 * np.abs(es[0]))


@pytest.mark.parametrize("K, path", [
    (None, None),                 # paper scenario as loaded: K = 1.7, straight first segment
    ((1.2, 1.7, 2.3), ARC_PATH),  # distinct gains, turning reference (dPhi_R != 0)
], ids=["paper", "arc-distinct-gains"])
def test_error_decays_exponentially_when_rates_are_followed(K, path):
    """Oracle: Eq. 29, e_i(t) = e_i(0) exp(-k_i t), from Table 2's initial error."""
    sc = with_gains_and_path(omms.load("paper"), K=K, path=path)
    ts, es, Kg = run_closed_loop(sc, t_end=3.0)
    if K is not None:
        np.testing.assert_array_equal(Kg, K)
    assert_exponential(ts, es, Kg, rtol=1e-8)


def test_measured_phi_rate_variant_also_decays_exponentially():
    """Oracle: Eq. 29 again, with Eq. 21's Phi_E rate taken from the measured V_E; the algebraic
    loop dtheta = dtheta_d(dtheta) is solved by fixed-point iteration at each stage."""
    sc = with_gains_and_path(omms.load("paper"), K=(1.2, 1.7, 2.3), path=ARC_PATH,
                             phi_dot_E="measured")
    ts, es, Kg = run_closed_loop(sc, t_end=2.0, h=2e-3, iterations=3)
    assert_exponential(ts, es, Kg, rtol=1e-8)


def test_commanded_rates_do_not_depend_on_measured_joint_rates():
    """Oracle: Eq. 21 reads q_E, V_R, V_C, W_C but not dtheta; with the default (commanded Phi_E
    rate) the log's dtheta_d must not change when y's dtheta does."""
    sc = omms.load("paper")
    ctl, L, th0, qC0 = setup(sc)
    path = sc.path_model
    qC, dqC = platform_motion(qC0)
    rng = np.random.default_rng(51)
    for _ in range(5):
        t = rng.uniform(0, 10)
        th = th0 + rng.normal(size=3) * 0.1
        a = desired_rates(t, th, np.zeros(3), path, qC, dqC, ctl)
        b = desired_rates(t, th, rng.normal(size=3), path, qC, dqC, ctl)
        np.testing.assert_array_equal(a, b)
        # the e1..e3 the law is given (and the tick logs, omms.kernels.tick.write_row) equal
        # the in-test Eq. 19
        ref = path.reference(t)[0]
        kin, _ = paper_sample(qC(t), dqC(t), th, np.zeros(3), ref, ctl)
        np.testing.assert_allclose(kin.e_o, e_o(ref[0:3], fk_world(qC(t), th, L)), atol=1e-15)


def test_zero_error_and_static_scene_gives_zero_rates():
    """Oracle: Eq. 21 with e_o = 0, V_R = 0 and a resting platform commands dtheta_d = 0."""
    sc = omms.load("paper")
    ctl, L, th0, qC0 = setup(sc)
    th = th0 + np.array([0.1, -0.2, 0.15])
    qE = fk_world(qC0, th, L)
    ref = np.concatenate([qE, np.zeros(6)])
    kin, log = paper_sample(qC0, np.zeros(3), th, np.zeros(3), ref, ctl)
    np.testing.assert_allclose([log.dtheta1_d, log.dtheta2_d, log.dtheta3_d], 0.0, atol=1e-15)
    np.testing.assert_allclose(kin.e_o, 0.0, atol=1e-15)
