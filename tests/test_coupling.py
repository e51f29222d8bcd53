"""The arm-platform coupling (omms.kernels.coupling) against MuJoCo's inverse dynamics of the
twin."""
import math

import numpy as np
import pytest

import omms
from omms.kernels import arm, coupling
from omms.twin.model import TwinSpec, build_mjcf

mujoco = pytest.importorskip("mujoco")


def _floating_twin(robot, phi, theta):
    """The twin with no gravity and no contacts: a free robot, so that its dynamics are the
    inertial terms alone. The arm sits in the platform's plane (arm_height 0), so that its
    forces do not tilt the free platform, which the planar models cannot do."""
    m = mujoco.MjModel.from_xml_string(build_mjcf(
        robot, TwinSpec(wheel_model="capsule", arm_height=0.0), start=(0.1, -0.2, phi),
        theta0=tuple(theta)))
    m.opt.gravity[:] = 0.0
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    return m, mujoco.MjData(m)


def test_arm_on_a_moving_base_matches_mujoco():
    """Joint torques and the arm's push on the platform, for random states and accelerations:
    Eq. 18 plus omms.coupling's terms against mj_inverse (the links' 1e-6 kg m^2 rotational
    inertia is the only difference)."""
    robot = omms.load("paper").robot
    a = robot.arm
    coef = coupling.moment_coefficients(a.m1, a.m2, a.m3, a.L1, a.L2, a.L3)
    m_arm = a.m1 + a.m2 + a.m3
    rng = np.random.default_rng(7)
    for _ in range(6):
        phi = rng.uniform(-3, 3)
        th = rng.uniform(-2, 2, 3)
        m, d = _floating_twin(robot, phi, th)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        arm_v = [m.jnt_dofadr[m.joint(j).id] for j in ("joint1", "joint2", "joint3")]
        v_C, w, dth = rng.uniform(-0.5, 0.5, 2), rng.uniform(-1, 1), rng.uniform(-1, 1, 3)
        a_C, dw, ddth = rng.uniform(-2, 2, 2), rng.uniform(-3, 3), rng.uniform(-3, 3, 3)
        d.qvel[0:2], d.qvel[5], d.qvel[arm_v] = v_C, w, dth
        d.qacc[0:2], d.qacc[5], d.qacc[arm_v] = a_C, dw, ddth
        mujoco.mj_inverse(m, d)
        f = d.qfrc_inverse
        trig = arm.joint_trig(th)
        M1 = arm.mass_matrix_derived(trig, a.m1, a.m2, a.m3, a.L1, a.L2, a.L3)
        V_fixed = arm.coriolis_derived(trig, dth, a.m1, a.m2, a.m3, a.L1, a.L2, a.L3)
        V_moving = arm.coriolis_derived(trig, dth + np.array([w, 0, 0]), a.m1, a.m2, a.m3,
                                        a.L1, a.L2, a.L3)
        tau = (np.array(M1).reshape(3, 3) @ ddth + np.array(V_fixed)
               + np.array(coupling.base_motion_torques(M1, V_moving, V_fixed, phi, th, dw,
                                                       a_C[0], a_C[1], coef)))
        assert np.allclose(f[arm_v], tau, atol=2e-5)
        mp, Ip = _platform_inertia(m, d)
        push = coupling.arm_reaction(phi, th, w, dth, dw, ddth, a_C[0], a_C[1], f[arm_v[0]], coef,
                                     m_arm)
        # Platform: its own inertia (centripetal terms vanish, C is its centre of mass) plus
        # the arm's push; MuJoCo's base rows are the world force and the body-z torque.
        assert np.allclose(f[0:2], mp * a_C + push[0:2], atol=1e-6)
        assert f[5] == pytest.approx(Ip * dw + push[2], abs=1e-6)


def test_a_still_base_adds_nothing():
    robot = omms.load("paper").robot
    a = robot.arm
    coef = coupling.moment_coefficients(a.m1, a.m2, a.m3, a.L1, a.L2, a.L3)
    th = np.array([0.7, 1.4, -0.6])
    trig = arm.joint_trig(th)
    M1 = arm.mass_matrix_derived(trig, a.m1, a.m2, a.m3, a.L1, a.L2, a.L3)
    V = arm.coriolis_derived(trig, np.array([0.2, -0.1, 0.3]), a.m1, a.m2, a.m3, a.L1, a.L2,
                             a.L3)
    assert np.allclose(coupling.base_motion_torques(M1, V, V, 0.3, th, 0.0, 0.0, 0.0, coef), 0.0)
    # The arm's moment coefficients put its centre of mass where the point masses are.
    p1 = 0.5 * a.L1 * np.array([math.cos(0.7), math.sin(0.7)])
    assert coef[2] == pytest.approx(a.m3 * a.L3 / 2) and p1[0] != 0.0


def _platform_inertia(m, d):
    """Mass and yaw inertia about C of all the twin's bodies but the links (MuJoCo's values)."""
    links = {m.body(f"link{i}").id for i in (1, 2, 3)}
    mp, Ip = 0.0, 0.0
    C = d.body("platform").xpos
    for b in range(1, m.nbody):
        if b in links:
            continue
        R = d.ximat[b].reshape(3, 3)
        r = d.xipos[b] - C
        mp += m.body_mass[b]
        Ip += (R @ np.diag(m.body_inertia[b]) @ R.T)[2, 2] + m.body_mass[b] * (r[0] ** 2 + r[1] ** 2)
    return mp, Ip


def test_coupled_accelerations_match_mujoco_forward_dynamics():
    """The coupled robot's accelerations (the 5 x 5 system of omms.coupling) against
    MuJoCo's forward dynamics of the free twin, for random states, forces and torques. The
    twin's links carry 1e-6 kg m^2 of their own, up to 1.3e-4 of M1's smallest diagonal entry,
    hence the 2e-3 relative tolerance; the coupling terms themselves are of order one."""
    robot = omms.load("paper").robot
    a = robot.arm
    coef = coupling.moment_coefficients(a.m1, a.m2, a.m3, a.L1, a.L2, a.L3)
    rng = np.random.default_rng(11)
    for _ in range(6):
        phi, th = rng.uniform(-3, 3), rng.uniform(-2, 2, 3)
        m, d = _floating_twin(robot, phi, th)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        arm_v = [m.jnt_dofadr[m.joint(j).id] for j in ("joint1", "joint2", "joint3")]
        w, dth = rng.uniform(-1, 1), rng.uniform(-1, 1, 3)
        gen, tau = rng.uniform(-5, 5, 3), rng.uniform(-1, 1, 3)
        d.qvel[0:2], d.qvel[5], d.qvel[arm_v] = rng.uniform(-0.5, 0.5, 2), w, dth
        d.qfrc_applied[0:2], d.qfrc_applied[5], d.qfrc_applied[arm_v] = gen[0:2], gen[2], tau
        mujoco.mj_forward(m, d)
        mp, Ip = _platform_inertia(m, d)
        trig = arm.joint_trig(th)
        M1 = arm.mass_matrix_derived(trig, a.m1, a.m2, a.m3, a.L1, a.L2, a.L3)
        V1m = arm.coriolis_derived(trig, dth + np.array([w, 0, 0]), a.m1, a.m2, a.m3, a.L1,
                                   a.L2, a.L3)
        ddq, ddth = coupling.coupled_accelerations(phi, w, th, dth, gen, tau, M1, V1m, mp, Ip,
                                                   coef, a.m1 + a.m2 + a.m3)
        assert np.allclose(ddq[0:2], d.qacc[0:2], rtol=2e-3, atol=1e-4)
        assert ddq[2] == pytest.approx(d.qacc[5], rel=2e-3, abs=1e-4)
        assert np.allclose(ddth, d.qacc[arm_v], rtol=2e-3, atol=1e-3)


def test_the_paper_law_needs_the_coupling_in_its_model_on_a_coupled_plant():
    """docs/paper-notes.md, "The decoupled models": the paper's law diverges on the coupled
    analytic plant; with the coupling in its model it runs."""
    bare = omms.simulate(omms.load("paper", ["robot.coupled=true"]), duration=3.0)
    assert not bare.completed and bare.t[-1] < 1.5
    both = omms.simulate(omms.load("paper", ["robot.coupled=true", "controller.coupling=model"]),
                         duration=20.0)
    assert both.completed
    assert np.abs(both["e1"][both.t > 10]).max() < 0.01
    # And a coupled model on the decoupled plant is as wrong the other way round.
    wrong = omms.simulate(omms.load("paper", ["controller.coupling=model"]), duration=3.0)
    assert not wrong.completed


def test_experiment_coupled_runs_on_the_twin():
    r = omms.simulate(omms.load("experiment_coupled"), duration=6.0)
    assert r.completed and np.abs(r["e1"][r.t > 3]).max() < 0.05
