"""The realistic loop: actuator limits, motor constants, slip friction, the
disturbance observer, and the `realistic` scenario against the experiment's bounds."""
import math

import numpy as np
import pytest

import omms
from omms.model import actuators
from omms import scenario as sc

# Section 5.2's experimental bounds: e1, e2 (m), e3 (rad), e4, e5 (m), e6 (rad).
BOUNDS = {"e1": 0.7e-3, "e2": 0.8e-3, "e3": math.radians(2.3), "e4": 1.3e-3, "e5": 0.6e-3,
          "e6": math.radians(1.4)}


def test_saturation_is_respected_at_every_step():
    s = sc.load("paper", ["actuators.wheel_voltage_limit=5", "actuators.joint_torque_limit=[0.05, 0.05, 0.05]"])
    r = omms.simulate(s, duration=3.0)
    for i in (1, 2, 3):
        assert np.abs(r[f"u{i}"]).max() <= 5.0
        assert np.abs(r[f"tau{i}"]).max() <= 0.05
    assert r["nsat"].max() > 0


def test_new_features_off_leave_the_paper_run_bit_for_bit():
    a = omms.simulate(sc.load("paper"), duration=3.0)
    b = omms.simulate(sc.load("paper", ["actuators.wheel_voltage_limit=1e6",
                                        "actuators.joint_torque_limit=[1e6, 1e6, 1e6]",
                                        "actuators.delay_steps=0"]), duration=3.0)
    assert np.array_equal(a.data, b.data)
    assert np.all(b["nsat"] == 0)


def test_delay_shifts_the_command_by_one_sample():
    a = omms.simulate(sc.load("paper", ["disturbance.friction=none"]), duration=0.05)
    b = omms.simulate(sc.load("paper", ["disturbance.friction=none", "actuators.delay_steps=1"]),
                      duration=0.05)
    # The first applied command is zero, the second is the first computed one.
    assert np.all(b["u1"][0:1] == 0.0)
    assert b["u1"][1] == pytest.approx(a["u1"][0], rel=1e-12)


def test_motor_constants_physical_against_table():
    p = sc.load("paper", ["robot.platform.motor_constants=physical"]).robot.platform
    assert p.alpha_eff == pytest.approx(71 * 0.072 / (0.04 * 20.5))
    assert p.beta_eff == pytest.approx(71 ** 2 * 0.072 ** 2 / (0.04 ** 2 * 20.5))
    table = sc.load("paper").robot.platform
    # Voltage needed to hold 4 N of friction per wheel at rest: 46 V against 0.64 V.
    assert 4.0 / table.alpha_eff == pytest.approx(45.98, abs=0.01)
    assert 4.0 / p.alpha_eff < 1.0
    assert actuators.joint_torque_limit() == pytest.approx(15.36, abs=0.01)


def test_slip_friction_within_eq14_bounds_and_correlated():
    s = sc.load("paper", ["disturbance.friction=slip", "disturbance.axial=true"])
    r = omms.simulate(s, duration=20.0)
    L = s.robot.platform.L
    assert np.abs(r["fd3"]).max() <= 3 * L * s.disturbance.fM_max + 1e-12
    f = r["fd3"] - r["fd3"].mean()
    lag = int(0.1 / s.sim.dt_control)
    rho = np.corrcoef(f[:-lag], f[lag:])[0, 1]
    assert rho > 0.5  # time-correlated, unlike the paper's white binary friction


@pytest.mark.parametrize("omega", [0.0, 2.0])
def test_observer_converges_on_known_arm_disturbances(omega):
    s = sc.load("paper", ["controller.disturbance=observer", "disturbance.friction=none",
                          "disturbance.tau_amplitude=[0.05, 0.1, 0.1]", f"disturbance.tau_omega={omega}"])
    r = omms.simulate(s, duration=6.0)
    late = r.t > 2.0
    bw = s.controller.gains.observer_bandwidth[0]
    T = s.sim.dt_control
    for i, amp in zip((1, 2, 3), s.disturbance.tau_amplitude):
        err = np.abs(r[f"taud_hat{i}"][late] - r[f"taud{i}"][late]).max()
        # Constant: converged.  Sinusoid: the estimate lags by the filter's 1/bandwidth
        # plus half a period (it sees the mean over the last period), so its error
        # amplitude is about amp * omega * (1/bw + T/2).
        bound = 1e-4 if omega == 0 else 1.1 * amp * omega * (1.0 / bw + T / 2)
        assert err < bound, (i, err, bound)


def test_observer_converges_on_constant_friction():
    s = sc.load("paper", ["controller.disturbance=observer", "disturbance.friction=constant",
                          "disturbance.tau_amplitude=[0, 0, 0]"])
    r = omms.simulate(s, duration=8.0)
    late = r.t > 3.0
    for i in (1, 2, 3):
        err = np.abs(r[f"fd_hat{i}"][late] - r[f"fd{i}"][late]).max()
        assert err < 0.02 * 2.16, (i, err)


def test_unknown_disturbance_breaks_the_paper_controller():
    r = omms.simulate(sc.load("paper_unknown"), duration=15.0)
    assert np.abs(r["e1"][r.t > 10]).max() > 10e-3


def test_short_realistic_ideal_sensors_run_holds_the_experimental_bounds():
    r = omms.simulate(sc.load("realistic_ideal_sensors"), duration=20.0)
    assert r.completed
    late = r.t >= 10.0
    for name, bound in BOUNDS.items():
        assert np.abs(r[name][late]).max() <= bound, name
    assert np.abs(r["u1"]).max() <= 24.0
    assert np.abs(r["detJ"]).min() > 0.5 * 0.18 * 0.18


def test_hierarchy_off_is_the_single_rate_loop():
    """Slave settings do nothing while the hierarchy is off."""
    a = omms.simulate(sc.load("paper"), duration=2.0)
    b = omms.simulate(sc.load("paper", ["hierarchy.enabled=false", "hierarchy.slave_steps=5",
                                        "hierarchy.joint_kp=[1, 2, 3]", "hierarchy.setpoint=hold"]),
                      duration=2.0)
    assert np.array_equal(a.data, b.data)


def test_slave_loops_reject_the_arm_disturbance():
    """Fast local rate loops remove most of the sampling residual of the paper's loop
    (with the ramp set-point between master ticks)."""
    a = omms.simulate(sc.load("paper"), duration=20.0)
    b = omms.simulate(sc.load("paper", ["hierarchy.enabled=true"]), duration=20.0)
    c = omms.simulate(sc.load("paper", ["hierarchy.enabled=true", "hierarchy.setpoint=hold"]),
                      duration=20.0)
    late = a.t >= 10.0
    ea = np.abs(a["e1"][late]).max()
    assert np.abs(b["e1"][late]).max() < 0.5 * ea
    # Holding the rate set-point over the period fights the acceleration the master
    # commands (its feed-forward torque): much worse than the ramp.
    assert c.completed and np.abs(c["e1"][late]).max() > 5 * np.abs(b["e1"][late]).max()


def test_short_realistic_run_with_ideal_calibration_holds_the_experimental_bounds():
    # The assumptions before issue 13: the robot starts exactly where it believes.
    r = omms.simulate(sc.load("realistic_ideal_calibration"), duration=25.0)
    assert r.completed
    late = r.t >= 10.0
    for name, bound in BOUNDS.items():
        assert np.abs(r[name][late]).max() <= bound, name
    # The controller saw only its sensors: its errors differ from the true ones.
    assert not np.array_equal(r["e1"], r["e1_meas"])


def test_placed_by_hand_realistic_breaks_the_bounds_its_sensors_report_held():
    """Issue 13: placed on the rail by hand (2 mm, 0.3 deg) the odometry starts off by the
    placement, which no sensor of `realistic` can see: the true e1 leaves 0.7 mm while the
    controller's e1_meas stays well inside it (docs/realistic.md)."""
    r = omms.simulate(sc.load("realistic", ["seed=1"]), duration=25.0)
    assert r.completed
    late = r.t >= 10.0
    assert np.abs(r["e1"][late]).max() > BOUNDS["e1"]
    for name, bound in BOUNDS.items():
        assert np.abs(r[f"{name}_meas"][late]).max() <= bound, name


def test_pid_baseline_needs_the_slave_loops_and_is_worse():
    with pytest.raises(Exception, match="hierarchy.enabled"):
        sc.load("paper", ["controller.kind=pid"])
    a = omms.simulate(sc.load("baseline_pid"), duration=20.0)
    b = omms.simulate(sc.load("realistic"), duration=20.0)
    assert a.completed
    late = a.t >= 10.0
    assert np.all(np.isfinite(a.data))
    assert np.abs(a["e1"][late]).max() > 3 * np.abs(b["e1"][late]).max()


def test_anti_windup_freezes_the_integral_of_a_clipped_joint():
    from omms.sim import pack
    from omms.kernels.endeffector import kinematics
    from omms.kernels.laws.paper import paper_law
    from omms.kernels.records import Command, Measurement, Reference
    out = {}
    nan3 = (math.nan,) * 3
    for aw in (False, True):
        s = sc.load("paper", [f"controller.anti_windup={str(aw).lower()}"])
        ctl = pack.controller_record(s)
        x = pack.initial_state(s)
        r = s.path_model.reference(np.array([0.0]))[0]
        ref = Reference(tuple(r[0:3]), tuple(r[3:6]), tuple(r[6:9]))
        m = ctl.model

        def measure(cmd, clipped):
            y = Measurement((x.X_C, x.Y_C, x.Phi_C), (0.0, 0.0, 0.0),
                            (x.theta1, x.theta2, x.theta3), (0.0, 0.0, 0.0), cmd.u, cmd.tau,
                            clipped, nan3, nan3)
            return y, kinematics(y.q_WC, y.dq_WC, y.theta, y.dtheta, ref.q_R, m.L1, m.L2, m.L3,
                                 ctl.p_P)
        zero = Command((0.0,) * 3, (0.0,) * 3)
        y, kin = measure(zero, (False,) * 6)
        st0 = pack.initial_law_state()
        cmd, _, st1, _ = paper_law(y, ref, kin, st0, ctl)
        # joint 1 was clipped over the last period, joints 2 and 3 were not
        y, kin = measure(cmd, (False, False, False, True, False, False))
        _, _, st2, _ = paper_law(y, ref, kin, st1, ctl)
        out[aw] = (st1.Iv, st2.Iv)
    (a0, a1), (b0, b1) = out[False], out[True]
    assert a1[0] != a0[0]                    # without anti-windup joint 1 integrates on
    assert b1[0] == b0[0]                    # with it, its integral is frozen
    assert b1[1] != b0[1] and b1[1] == a1[1]  # the unclipped joints integrate as before


def test_anti_windup_integrates_on_when_nothing_is_clipped():
    """With a delay or the slave loops, the integral must keep moving while nsat = 0."""
    for sets in (["actuators.delay_steps=1"], ["hierarchy.enabled=true"]):
        a = omms.simulate(sc.load("paper", sets), duration=3.0)
        b = omms.simulate(sc.load("paper", sets + ["controller.anti_windup=true"]), duration=3.0)
        assert np.all(b["nsat"] == 0)
        assert np.array_equal(a.data, b.data), sets


def test_results_do_not_depend_on_the_progress_chunks():
    s = sc.load("realistic")
    a = omms.simulate(s, duration=8.0)
    b = omms.simulate(s, duration=8.0, progress=lambda f: None)
    assert np.array_equal(a.data, b.data)


def test_delay_with_the_hierarchy_is_refused():
    with pytest.raises(Exception, match="delay"):
        sc.load("realistic", ["actuators.delay_steps=1"])
