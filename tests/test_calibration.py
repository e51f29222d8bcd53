"""Where the robot starts, as it knows it (issue 13, items 2 and 4): the start placement drawn
from the seed, the potentiometers' mounting offsets and linearity, and the fixture homing
that replaces them (omms.sensors.calibration)."""
import math

import numpy as np
import pytest

import omms
from omms.sim import pack
from omms import scenario as sc
from omms.sensors import calibration

HAND = ["sensors.calibration.start_sd_mm=2.0", "sensors.calibration.start_heading_sd_deg=0.3"]
POTS = ["sensors.joint.linearity=0.0025", "sensors.calibration.pot_offset_sd_deg=1.0",
        "sensors.calibration.joints='pots'"]
FIXTURE = POTS[:2] + ["sensors.calibration.joints='fixture'",
                      "sensors.calibration.fixture_sd_deg=0.05"]
#: Today's assumptions (before issue 13): the robot starts exactly where it believes.
IDEAL = ["sensors.calibration.start_sd_mm=0.0", "sensors.calibration.start_heading_sd_deg=0.0",
         "sensors.calibration.pot_offset_sd_deg=0.0", "sensors.calibration.joints='pots'",
         "sensors.joint.linearity=0.0"]


def _hw(*sets, seed=0):
    return sc.load("realistic_ideal_calibration", [*sets, f"seed={seed}"])


def test_no_error_draws_nothing_and_starts_where_planned():
    s = _hw()
    assert s.sensors.calibration.ideal
    p = calibration.draw(s)
    assert p.pose == p.joints == p.pot_offsets == (0.0, 0.0, 0.0) and not p.fixture
    planned = pack.initial_state(s)
    assert pack.placed_state(s, planned) is planned


def test_the_placement_is_drawn_from_the_seed_with_the_stated_spread():
    draws = np.array([calibration.draw(_hw(*HAND, seed=k)).pose for k in range(400)])
    assert np.array_equal(draws[7], calibration.draw(_hw(*HAND, seed=7)).pose)   # by seed
    assert not np.array_equal(draws[0], draws[1])
    sd = draws.std(axis=0)
    # 400 draws: the sample sd is within about 7 % (2 sigma) of the true one.
    assert sd[0] == pytest.approx(2e-3, rel=0.1) and sd[1] == pytest.approx(2e-3, rel=0.1)
    assert sd[2] == pytest.approx(math.radians(0.3), rel=0.1)
    assert abs(draws[:, 0].mean()) < 3 * 2e-3 / 20


def test_one_errors_size_does_not_change_anothers_draw():
    a = calibration.draw(_hw(*HAND, seed=3))
    b = calibration.draw(_hw(*HAND, "sensors.calibration.pot_offset_sd_deg=2.0", seed=3))
    assert a.pose == b.pose


def test_the_true_start_moves_and_the_odometry_starts_from_the_plan():
    s = _hw(*HAND, seed=5)
    p = calibration.draw(s)
    r = omms.simulate(s, duration=0.05)
    planned = pack.initial_state(s)
    assert r["X_C"][0] == planned.X_C + p.pose[0] and r["Y_C"][0] == planned.Y_C + p.pose[1]
    assert r["Phi_C"][0] == planned.Phi_C + p.pose[2]
    # The controller believes the plan: at t = 0 it measures what it measures when placed
    # exactly (Table 2 starts with errors of its own: Phi_E = 5 deg), the true errors differ.
    exact = omms.simulate(_hw(seed=5), duration=0.05)
    for e in ("e1", "e2", "e3"):
        assert r[f"{e}_meas"][0] == exact[f"{e}_meas"][0], e
    assert r["X_E"][0] != exact["X_E"][0] and r["Y_E"][0] != exact["Y_E"][0]
    assert abs(r["e3"][0] - exact["e3"][0]) == pytest.approx(abs(p.pose[2]), rel=1e-9)


def _belief_error(sets, seed):
    """Joint angles the controller takes as absolute at t = 0 minus the true ones, rad."""
    s = _hw(*sets, seed=seed)
    run, x0, _ = pack.run_records(s, 2)
    return np.array(run.sensing.theta0) - np.array([x0.theta1, x0.theta2, x0.theta3]), s


def test_pots_read_their_mounting_offset_and_linearity_error():
    err, s = _belief_error(POTS, seed=2)
    off = np.array(calibration.draw(s).pot_offsets)
    # At mid-travel the cosine linearity error is -linearity x the travel (omms.kernels.adc).
    lin = -0.0025 * math.radians(340.0)
    lsb = math.radians(340.0) / 1024
    assert err == pytest.approx(-off + lin, abs=0.5 * lsb)


def test_fixture_homing_leaves_only_its_play():
    errs = np.array([_belief_error(FIXTURE, seed=k)[0] for k in range(200)])
    # The pots' 1 deg offsets and 0.85 deg linearity error are gone; the play remains.
    assert np.abs(errs).max() < math.radians(0.05) * 4.5
    assert errs.std() == pytest.approx(math.radians(0.05), rel=0.12)
    pots = np.array([_belief_error(POTS, seed=k)[0] for k in range(50)])
    assert np.sqrt(np.mean(pots ** 2)) > 10 * np.sqrt(np.mean(errs ** 2))


def test_with_ideal_sensors_nothing_of_the_joints_is_drawn():
    s = sc.load("paper", [*FIXTURE, *HAND, "seed=1"])
    p = calibration.draw(s)
    assert p.joints == p.pot_offsets == (0.0, 0.0, 0.0) and not p.fixture
    assert p.pose != (0.0, 0.0, 0.0)     # where it is put still moves the true start


def test_realistic_defaults_and_the_ideal_calibration_scenario():
    real, ideal = sc.load("realistic"), sc.load("realistic_ideal_calibration")
    c = real.sensors.calibration
    assert (c.start_sd_mm, c.start_heading_sd_deg, c.joints) == (2.0, 0.3, "fixture")
    assert real.sensors.joint.linearity == 0.0025
    assert ideal.sensors.calibration.ideal and ideal.sensors.joint.linearity == 0.0
    assert sc.load("experiment_hardware").sensors.calibration == c
    # The ideal-calibration scenario is today's realistic, everything else equal.
    import dataclasses
    today = sc.load("realistic", IDEAL)
    assert dataclasses.replace(today, name=ideal.name, description=ideal.description) == ideal
