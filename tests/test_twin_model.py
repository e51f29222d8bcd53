"""The MuJoCo twin's generated model (issue 4): structure, masses, kinematics, open loop."""
import math

import numpy as np
import pytest

import omms
from omms import pack
from omms.config import ConfigError
from omms.kernels import arm
from omms.kernels.arm import fk_local, link_vectors
from omms.kernels.platform import wheel_directions, wheel_matrix
from omms.kernels.records import Command
from omms.twin.model import TwinSpec, build_mjcf, mass_budget, rolling_radius_profile

mujoco = pytest.importorskip("mujoco")
THD = np.radians([45.0, 90.0, -45.0])


def _wheel_matrix(phi, L):
    """H^{-1} of Eqs. 5-6 at heading phi as a 3x3 array."""
    return np.array(wheel_matrix(*wheel_directions(phi), L)).reshape(3, 3)


@pytest.fixture(scope="module")
def robot():
    return omms.load("paper", ["robot.platform.motor_constants=physical"]).robot


def _model(robot, **kw):
    m = mujoco.MjModel.from_xml_string(build_mjcf(robot, **kw))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    return m, d


def test_structure_and_masses(robot):
    m, _ = _model(robot)
    spec = TwinSpec()
    # Free base (6) + 3 wheels x (1 + 6 rollers) + 3 arm joints.
    assert m.nv == 6 + 3 * (1 + spec.rollers) + 3 and m.nu == 6
    b = mass_budget(robot, spec, THD)
    assert sum(m.body_mass) == pytest.approx(robot.platform.m + 3 * 0.95)
    assert b["body_yaw_inertia"] + b["wheel_yaw_inertia"] == pytest.approx(robot.platform.I)
    # Read as the whole robot's, Table 1's I could not hold the arm at its posture.
    assert b["arm_yaw_inertia"] + b["wheel_yaw_inertia"] > robot.platform.I


def test_arm_kinematics_equal_eq16(robot):
    rng = np.random.default_rng(0)
    for _ in range(5):
        th = rng.uniform(-1.5, 1.5, 3)
        start = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3))
        m, d = _model(robot, start=start, theta0=tuple(th))
        mujoco.mj_forward(m, d)
        p = fk_local(*link_vectors(tuple(th), robot.arm.L1, robot.arm.L2, robot.arm.L3))
        c, s = math.cos(start[2]), math.sin(start[2])
        want = (start[0] + c * p[0] - s * p[1], start[1] + s * p[0] + c * p[1])
        got = d.site("E").xpos
        assert got[0] == pytest.approx(want[0], abs=1e-9)
        assert got[1] == pytest.approx(want[1], abs=1e-9)


def test_capsule_wheels_weigh_the_same_with_fewer_joints(robot):
    m, _ = _model(robot, spec=TwinSpec(wheel_model="capsule"))
    assert m.nv == 6 + 3 + 3 and m.nu == 6
    assert sum(m.body_mass) == pytest.approx(robot.platform.m + 3 * 0.95)
    with pytest.raises(ConfigError, match="twin.wheel_model"):
        omms.load("experiment", ["twin.wheel_model=mecanum"])


@pytest.mark.parametrize("wheels", ["rollers", "capsule"])
@pytest.mark.parametrize("twist", [(0.05, 0.0, 0.0), (0.0, 0.05, 0.0), (0.0, 0.0, 0.3)],
                         ids=["straight", "sideways", "rotation"])
def test_open_loop_twist_matches_eqs_5_to_12(robot, twist, wheels):
    """Constant voltages that hold a body twist by Eqs. 5-12 give that twist on the twin
    (mean over 1-3 s; heading 0, so the platform and world frames agree). Measured: the
    rollers within 0.11 %, the capsule 0.65 % slow (its contact sinks 0.18 mm into the
    floor, a shorter rolling radius; studies/twin_wheel_models.py)."""
    m, d = _model(robot, spec=TwinSpec(wheel_model=wheels))
    p = robot.platform
    for _ in range(300):
        mujoco.mj_step(m, d)
    z = _wheel_matrix(0.0, p.L) @ np.array(twist) / p.r
    d.ctrl[:3] = p.beta_eff * p.r * z / p.alpha_eff   # Eq. 11 with no net rim force
    seen = []
    for i in range(3000):
        mujoco.mj_step(m, d)
        if i >= 1000:
            seen.append((d.qvel[0], d.qvel[1], d.qvel[5]))
    got = np.mean(seen, axis=0)
    scale = max(abs(twist[0]), abs(twist[1]), 0.18 * abs(twist[2]))
    # Within 1 % of the twist (yaw rate weighed by the wheel lever L = 0.18 m).
    assert np.allclose(got[0:2], twist[0:2], atol=0.01 * scale)
    assert got[2] == pytest.approx(twist[2], abs=0.01 * scale / 0.18)


def test_rolling_radius_nearly_constant(robot):
    prof = rolling_radius_profile(robot.platform.r, TwinSpec())
    assert prof.min() == pytest.approx(robot.platform.r, rel=0.01)
    assert (prof.max() - prof.min()) / robot.platform.r < 0.005


def test_settles_on_its_rollers(robot):
    m, d = _model(robot)
    for _ in range(500):
        mujoco.mj_step(m, d)
    # The chassis rests at the rolling radius, level.
    assert d.qpos[2] == pytest.approx(robot.platform.r, abs=1e-3)
    assert abs(d.qpos[4]) < 1e-3 and abs(d.qpos[5]) < 1e-3


def test_twin_state_is_consistent_with_its_own_motion():
    """The twin's state (omms layout) against finite differences of its own positions."""
    from omms.twin.plant import TwinPlant
    s = omms.load("paper", ["plant=mujoco", "robot.platform.motor_constants=physical"])
    x0 = pack.initial_state(s)
    tw = TwinPlant(s, x0)
    assert np.allclose(np.array(tw.state())[:6], np.array(x0)[:6], atol=1e-9)
    p = s.robot.platform
    u = p.beta_eff * (_wheel_matrix(x0.Phi_C, p.L) @ np.array([0.02, 0.01, 0.2])) / p.alpha_eff
    cmd = Command(tuple(float(v) for v in u), (0.01, -0.005, 0.002))
    # The command held over each 10 ms period, without any disturbance.
    run, x, st = pack.run_records(s, 60)
    assert run.T == 0.01 and not run.servo.slaves.on
    run = run._replace(plant=run.plant._replace(disturbance=pack.disturbance_record(None)))
    xs = []
    for k in range(60):
        xs.append(np.array(tw.state()))
        x, st, _status = tw.advance(k, x, cmd, st, run)
    xs = np.array(xs)
    rate = (xs[42] - xs[40]) / 0.02
    assert np.allclose(rate[[0, 1, 2, 3, 4, 5]], xs[41][[6, 7, 8, 9, 10, 11]], rtol=0.02, atol=2e-4)


def test_closed_loop_on_the_twin_runs_and_stays_bounded():
    s = omms.load("realistic_ideal_sensors", ["plant=mujoco"])
    r = omms.simulate(s, duration=5.0)
    assert r.completed and np.all(np.isfinite(r.data))
    assert np.abs(r["e1"]).max() < 0.05 and np.abs(r["u1"]).max() <= 24.0
    # The slave loops run on the twin too, and they keep the paper's loop from diverging.
    h = omms.simulate(omms.load("paper", ["plant=mujoco", "hierarchy.enabled=true"]),
                      duration=4.0)
    assert h.completed and np.abs(h["e1"][h.t > 3]).max() < 0.01


def test_a_diverging_twin_run_stops_with_a_message():
    """The paper's own loop (disturbance known, Table 1 motors) is unstable on the coupled twin;
    MuJoCo's own reset on bad accelerations must not hide that."""
    r = omms.simulate(omms.load("paper", ["plant=mujoco"]), duration=5.0)
    assert not r.completed and "diverged" in r.status
    assert np.all(np.isfinite(r.data[:-1, :20]))


def test_twin_arm_dynamics_equal_the_derived_lagrangian(robot):
    """MuJoCo's mass matrix and bias forces of the arm (platform welded) against Eq. 18 as
    derived; they differ only by the links' tiny rotational inertia (3 x 1e-6 kg m^2)."""
    a = robot.arm
    rng = np.random.default_rng(3)
    for _ in range(4):
        th = rng.uniform(-2.0, 2.0, 3)
        m, d = _model(robot, theta0=tuple(th), fixed_base=True)
        av = [m.jnt_dofadr[m.joint(j).id] for j in ("joint1", "joint2", "joint3")]
        d.qvel[av] = rng.uniform(-1.0, 1.0, 3)
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        trig = arm.joint_trig(tuple(th))
        Md = np.array(arm.mass_matrix_derived(trig, a.m1, a.m2, a.m3, a.L1, a.L2,
                                              a.L3)).reshape(3, 3)
        assert np.allclose(M[np.ix_(av, av)], Md, atol=4e-6)
        V = np.array(arm.coriolis_derived(trig, tuple(d.qvel[av]), a.m1, a.m2, a.m3, a.L1,
                                          a.L2, a.L3))
        assert np.allclose(d.qfrc_bias[av], V, atol=1e-10)


def test_centre_of_mass_stays_inside_the_wheel_triangle(robot):
    """Over the joint angles a realistic run visits (and a margin around them), the whole
    robot's centre of mass projects inside the triangle of wheel contacts."""
    r = omms.simulate(omms.load("realistic_ideal_sensors"), duration=30.0)
    lo = np.array([r[f"theta{i}"].min() for i in (1, 2, 3)]) - 0.1
    hi = np.array([r[f"theta{i}"].max() for i in (1, 2, 3)]) + 0.1
    L = robot.platform.L
    contacts = [np.array([L * math.cos(a), L * math.sin(a)]) for a in (0, 2 * math.pi / 3,
                                                                          4 * math.pi / 3)]
    worst = np.inf
    grid = np.meshgrid(*[np.linspace(a, b, 5) for a, b in zip(lo, hi)])
    for th in np.array(grid).reshape(3, -1).T:
        m, d = _model(robot, theta0=tuple(th))
        mujoco.mj_forward(m, d)
        com = d.subtree_com[m.body("platform").id][:2]
        for i in range(3):
            a, b = contacts[i], contacts[(i + 1) % 3]
            inward = np.array([-(b - a)[1], (b - a)[0]]) / np.linalg.norm(b - a)  # CCW: left
            worst = min(worst, float(np.dot(com - a, inward)))
    assert worst > 0.02  # at least 2 cm inside every edge


def test_braked_wheels_take_the_arms_reaction(robot):
    """With the wheels braked, a torque on joint 1 pushes back on the platform; the floor must
    supply the yaw moment that keeps it still, which by the momentum balance about C (the
    joint's reaction force passes through C's vertical axis) equals the joint torque."""
    m, d = _model(robot)
    wheel_dofs = [m.jnt_dofadr[m.joint(j).id] for j in ("wheel1", "wheel2", "wheel3")]
    m.dof_damping[wheel_dofs] = 1e4          # brakes
    for _ in range(500):
        mujoco.mj_step(m, d)
    tau = 0.5
    d.ctrl[:] = 0.0
    d.ctrl[3] = tau
    centre = d.body("platform").xpos.copy()
    moments = []
    for k in range(100):
        mujoco.mj_step(m, d)
        mz = 0.0
        for i in range(d.ncon):
            c = d.contact[i]
            f6 = np.zeros(6)
            mujoco.mj_contactForce(m, d, i, f6)
            f = c.frame.reshape(3, 3).T @ f6[:3]       # contact frame -> world
            sign = 1.0 if m.geom_bodyid[c.geom2] != 0 else -1.0   # the force on the robot
            arm_ = c.pos - centre
            mz += sign * (arm_[0] * f[1] - arm_[1] * f[0])
        if k >= 20:
            moments.append(mz)
    assert np.mean(moments) == pytest.approx(tau, rel=0.05)
    assert abs(d.qvel[5]) < 1e-3                 # the platform stays put
