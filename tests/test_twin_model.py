"""The MuJoCo twin's generated model (issues 4 and 13): structure, masses, kinematics, rolling
radius and cogging, open loop with both motor sets."""
import math
import subprocess
import sys

import numpy as np
import pytest

import omms
from omms.sim import pack
from omms.config import ConfigError
from omms.kernels import arm
from omms.kernels.arm import fk_local, link_vectors
from omms.kernels.platform import wheel_directions, wheel_matrix
from omms.kernels.records import Command
from omms.twin.model import ROLLERS6, ROLLERS6_OVERRIDES, TwinSpec, build_mjcf, cogging_torque, mass_budget, profile_slope, rolling_radius_profile

mujoco = pytest.importorskip("mujoco")
THD = np.radians([45.0, 90.0, -45.0])


def _wheel_matrix(phi, L):
    """H^{-1} of Eqs. 5-6 at heading phi as a 3x3 array."""
    return np.array(wheel_matrix(*wheel_directions(phi), L)).reshape(3, 3)


@pytest.fixture(scope="module")
def robot():
    return omms.load("paper", ["robot.platform.motor_constants=physical"]).robot


def _model(robot, **kw):
    """The compiled twin (``build_mjcf(robot, **kw)``) and its data at the keyframe."""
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


@pytest.fixture(scope="module")
def table_robot():
    """The robot with Table 1's motor constants (alpha 0.087 N/V, beta 11.4 kg/s), as the
    `experiment` and `experiment_coupled` scenarios run it."""
    return omms.load("paper", ["robot.platform.motor_constants=table"]).robot


def _steady_twist(p, u, mass, offset):
    """Steady body twist (m/s, m/s, rad/s) of Eqs. 5-12 under constant voltages ``u`` (V),
    for a rigid robot of mass ``mass`` (kg) whose mass centre sits ``offset`` (m, platform
    frame) from C. With ``offset = 0`` it is Eq. 12's, ``alpha u = beta r H^-1 xi``; off C
    (the arm puts the twin's 4.6 cm out) a turning robot needs a centripetal force, which
    only the wheels' drive directions can give: Eq. 11's rim forces then are not zero."""
    W = _wheel_matrix(0.0, p.L)
    left = lambda a: np.array([-a[1], a[0]])     # z x a

    def residual(xi):
        force = W.T @ (p.alpha_eff * u - p.beta_eff * (W @ xi))   # (F_x, F_y, N_C)
        accel = xi[2] * left(xi[:2] + xi[2] * left(offset))      # of the mass centre
        moment = offset[0] * force[1] - offset[1] * force[0]     # about C, for none about it
        return np.r_[force[:2] - mass * accel, force[2] - moment]

    xi = np.linalg.solve(W, p.alpha_eff * u / p.beta_eff)     # Eq. 12's: the start
    for _ in range(20):                                         # Newton, numerical Jacobian
        f0 = residual(xi)
        J = np.column_stack([(residual(xi + 1e-7 * e) - f0) / 1e-7 for e in np.eye(3)])
        xi = xi - np.linalg.solve(J, f0)
    assert np.abs(residual(xi)).max() < 1e-10
    return xi


def _open_loop(robot, spec, twist, duration, window):
    """Hold the voltages of Eqs. 5-12 for ``twist`` (body frame) on the twin, the arm locked
    (one rigid body, as Eq. 12 takes it). Returns the twin's mean body twist over the last
    ``window`` s of ``duration`` s, its error against :func:`_steady_twist` as a fraction of
    the twist's size (yaw rate weighed by the wheel lever L), and the voltages."""
    m, d = _model(robot, spec=spec, arm_locked=True)
    p = robot.platform
    for _ in range(300):                              # settle on the floor
        mujoco.mj_step(m, d)
    pid = m.body("platform").id
    offset = d.subtree_com[pid][:2] - d.xpos[pid][:2]
    u = p.beta_eff * (_wheel_matrix(0.0, p.L) @ np.array(twist)) / p.alpha_eff  # no rim force
    d.ctrl[:3] = u
    steps = int(round(duration / m.opt.timestep))
    seen = []
    for i in range(steps):
        mujoco.mj_step(m, d)
        if i >= steps - int(round(window / m.opt.timestep)):
            v = d.xmat[pid].reshape(3, 3).T @ d.qvel[:3]   # world -> platform frame
            seen.append((v[0], v[1], d.qvel[5]))
    got = np.mean(seen, axis=0)
    want = _steady_twist(p, u, float(np.sum(m.body_mass)), offset)
    weight = np.array([1.0, 1.0, p.L])
    scale = np.max(np.abs(np.array(twist) * weight))
    return got, np.abs(got - want) * weight / scale, u


TWISTS = {"straight": (0.05, 0.0, 0.0), "sideways": (0.0, 0.05, 0.0),
          "rotation": (0.0, 0.0, 0.3)}
#: (motor constants, wheels) -> (TwinSpec, duration s, averaging window s, tolerance); the
#: comment: the worst of the three twists as measured. Table 1's motors settle in 0.75 s
#: (63 %), the physical ones in 0.01 s.
OPEN_LOOP = {
    ("physical", "rollers"): (TwinSpec(), 3.0, 2.0, 0.0005),             # 0.013 %
    ("physical", "capsule"): (TwinSpec(wheel_model="capsule"), 3.0, 2.0, 0.01),   # 0.66 %
    ("table", "rollers"): (TwinSpec(), 8.0, 3.0, 0.008),                 # 0.39 %
    ("table", "capsule"): (TwinSpec(wheel_model="capsule", axial_friction=1e-4), 8.0, 3.0,
                           0.025),                                       # 1.67 %
}


@pytest.mark.parametrize("twist", list(TWISTS), ids=list(TWISTS))
@pytest.mark.parametrize("case", list(OPEN_LOOP), ids=["-".join(c) for c in OPEN_LOOP])
def test_open_loop_twist_matches_eqs_5_to_12(robot, table_robot, case, twist):
    """Constant voltages that hold a body twist by Eqs. 5-12 give that twist on the twin: the
    mean platform-frame twist over the last 2-3 s, the arm locked, against the steady state
    of Eqs. 5-12 for the twin's mass and mass centre (:func:`_steady_twist`), as a fraction of
    the twist (yaw weighed by L). Measured (issue 13; docs/twin.md), worst of the three:

    * physical motors (beta 797 kg/s): rollers 0.013 % (tolerance 0.05 %); capsule 0.66 %
      slow (1 %: its contact sinks 0.18 mm into the floor, a shorter rolling radius);
    * Table 1's motors (beta 11.4 kg/s, so any resisting force shows): rollers 0.39 % slow
      (0.8 %); the capsule with ``axial_friction = 1e-4`` 1.2 % in straight drive and 1.7 %
      in rotation (2.5 %; its two end contacts, 0.1 mm apart, scrub as it turns). With the
      default 0.003 it is 23-29 % slow (:func:`test_capsule_axial_friction_slows_table_motors`).

    Six-roller wheels of issue 4 (``ROLLERS6``) with Table 1's motors: 24-51 % slow,
    their hand-over dips lock the most loaded wheel
    (:func:`test_table_motors_drive_the_twin_at_low_voltage`).
    Eq. 12's own steady state (mass centre at C) differs only in rotation with Table 1's
    motors, by 5 % of the twist: the drift that the centripetal force of the arm's mass
    needs."""
    motors, _ = case
    spec, duration, window, tol = OPEN_LOOP[case]
    rb = robot if motors == "physical" else table_robot
    _got, err, _u = _open_loop(rb, spec, TWISTS[twist], duration, window)
    assert err.max() < tol, err


def test_capsule_axial_friction_slows_table_motors(table_robot):
    """The capsule's friction along the axle (default 0.003: it keeps the capsule from
    oscillating sideways with the physical motors, 7.6 mm/s rms at 0) is a force that Table
    1's weak back-emf damping cannot overcome: measured 29 % slow in straight drive."""
    got, err, _u = _open_loop(table_robot, TwinSpec(wheel_model="capsule"),
                              TWISTS["straight"], 8.0, 3.0)
    assert 0.15 < err.max() and got[0] < 0.85 * TWISTS["straight"][0]


@pytest.mark.parametrize("direction", ["straight", "sideways"])
def test_table_motors_drive_the_twin_at_low_voltage(table_robot, direction):
    """Issue 13: with Table 1's motors and the six-roller wheels a sideways drive at 2 V per
    wheel did not move (the 56 N wheel stayed locked in a hand-over dip). Now the largest
    wheel voltage 2 V gives the twist of Eqs. 5-12 within 2 % (measured 0.42 % straight,
    0.88 % sideways, at 18 and 15 mm/s); the six-roller wheel (``ROLLERS6``) does not move
    (100 % off). Below 1 V the new wheel lags too (17-50 % at 0.25-1 V; docs/twin.md)."""
    p = table_robot.platform
    unit = np.array(TWISTS[direction]) / 0.05
    u = p.beta_eff * (_wheel_matrix(0.0, p.L) @ unit) / p.alpha_eff
    twist = tuple(unit * 2.0 / np.abs(u).max())          # the largest |u| = 2 V
    _got, err, u = _open_loop(table_robot, TwinSpec(), twist, 8.0, 3.0)
    assert np.abs(u).max() == pytest.approx(2.0)
    assert err.max() < 0.02, err
    _got, err6, _u = _open_loop(table_robot, TwinSpec(**ROLLERS6), twist, 8.0, 3.0)
    assert err6.max() > 0.5, err6


def test_rolling_radius_nearly_constant(robot):
    """The default wheel's rolling radius stays within 0.7 um of r, its worst slope 4.8e-6
    m/rad (cogging 0.27 mN m under the 56 N wheel load, 0.08 V of a Table 1 motor); the
    six-roller wheel of issue 4: 0.11 mm and 1.49e-3 m/rad (84 mN m). MuJoCo's compiled
    geometry, turned through a pitch, gives the same profile."""
    r = robot.platform.r
    for spec, ripple, slope in ((TwinSpec(), 0.7e-6, 4.8e-6),
                                (TwinSpec(**ROLLERS6), 111.2e-6, 1.493e-3)):
        prof = rolling_radius_profile(r, spec, 20_000)
        assert prof.min() == pytest.approx(r, abs=1e-8)
        assert np.ptp(prof) == pytest.approx(ripple, rel=0.01)
        assert profile_slope(r, spec) == pytest.approx(slope, rel=0.01)
        assert cogging_torque(r, spec, 56.0) == pytest.approx(56.0 * slope, rel=0.01)
        # The compiled model: the lowest point of wheel 1's rollers below its centre.
        m, d = _model(robot, spec=spec, fixed_base=True)
        q = m.jnt_qposadr[m.joint("wheel1").id]
        geoms = [g for g in range(m.ngeom)
                 if m.body(m.geom_bodyid[g]).name.startswith("roller1_")]
        phis = np.linspace(0.0, 2 * math.pi / spec.rollers, 2001)
        seen = []
        for phi in phis:
            d.qpos[q] = phi
            mujoco.mj_kinematics(m, d)
            low = min(d.geom_xpos[g][2] - np.linalg.norm(
                m.geom_size[g] * d.geom_xmat[g].reshape(3, 3)[2]) for g in geoms)
            seen.append(d.body("wheel1").xpos[2] - low)
        seen = np.array(seen)
        assert seen.min() == pytest.approx(prof.min(), abs=1e-9)
        assert seen.max() == pytest.approx(prof.max(), abs=1e-8)
        assert np.abs(np.diff(seen) / np.diff(phis)).max() == pytest.approx(slope, rel=0.02)


def test_roller_radius_must_fit_inside_the_wheel(robot):
    with pytest.raises(ConfigError, match="twin.roller_radius"):
        build_mjcf(robot, TwinSpec(roller_radius=robot.platform.r))


def test_a_roller_that_does_not_fit_is_refused_with_the_scenario(tmp_path):
    # At load, before any run folder (found by tests/test_fuzz_scenarios.py: the build's
    # refusal came after "running scenario ..." had been printed and the folder made).
    from omms.scenario import load
    f = tmp_path / "big.toml"
    f.write_text('base = "experiment"\n[twin]\nroller_radius = 0.076\n')
    with pytest.raises(ConfigError, match="twin.roller_radius.*robot.platform.r = 0.04"):
        load(str(f))
    p = subprocess.run([sys.executable, "-m", "omms.cli", "run", str(f), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True)
    assert p.returncode == 2 and p.stderr.count("\n") == 1, p.stderr
    assert not (tmp_path / "out").exists()


def test_the_golden_six_roller_wheel_stays_selectable():
    """``ROLLERS6_OVERRIDES`` give the twin of the golden files: six rollers per wheel, the
    same 60 g of rollers, so the same masses and inertias."""
    s = omms.load("experiment", list(ROLLERS6_OVERRIDES))
    assert (s.twin.rollers, s.twin.roller_radius, s.twin.roller_half_length,
            s.twin.roller_mass) == (6, 0.018, 0.028, 0.01)
    m6 = mujoco.MjModel.from_xml_string(build_mjcf(s.robot, s.twin))
    m12 = mujoco.MjModel.from_xml_string(build_mjcf(s.robot, TwinSpec()))
    assert m6.nv == 6 + 3 * 7 + 3 and m12.nv == 6 + 3 * 13 + 3
    assert sum(m6.body_mass) == pytest.approx(sum(m12.body_mass), rel=1e-12)
    assert mass_budget(s.robot, s.twin, THD) == mass_budget(s.robot, TwinSpec(), THD)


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
