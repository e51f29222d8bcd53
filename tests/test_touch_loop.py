"""The touch sensor in the loop (sensors.tracking = "touch"): the odometry's correction."""
import math

import numpy as np
import pytest

import omms
from omms.sim import pack
from omms.config import ConfigError
from omms.kernels.arm import fk_local, link_vectors
from omms.kernels.endeffector import q_WE
from omms.kernels.records import Estimator, SensorState
from omms.kernels.sensing import encoder_angles, measure, raw_readings, touch_correction
from omms.kernels.touch import guide_nearest

ZERO3 = (0.0, 0.0, 0.0)


def _theta(x):
    return (x.theta1, x.theta2, x.theta3)


def _q_E(q_WC, theta, a):
    """E in W (m, m, rad) for the platform at q_WC and joint angles theta (Eqs. 15-16)."""
    return np.array(q_WE(tuple(q_WC), math.cos(q_WC[2]), math.sin(q_WC[2]),
                         fk_local(*link_vectors(tuple(theta), a.L1, a.L2, a.L3))))


def _setup(s_along):
    sc = omms.load("realistic", ["sensors.tracking=touch", "sensors.touch.noise_lsb=0"])
    path = sc.path_model
    x0 = pack.initial_state(sc)
    sn, _ = pack.sensing_records(sc, x0, 3, np.random.default_rng(0))
    sn = sn._replace(touch_noise=np.zeros((3, 2)))      # the readings' noise samples
    true = pack.robot_record(sc.robot)
    a = sc.robot.arm
    # Put the true robot at the path point s_along, with a small error.
    X, Y, h, _ = (float(v) for v in path.at_arclength(s_along))
    qE = np.array([X - 0.001 * math.sin(h), Y + 0.001 * math.cos(h), h - math.radians(1.0)])
    th = np.array(_theta(x0))
    phiC = qE[2] - th.sum() + math.pi / 2
    pE = _q_E((0.0, 0.0, phiC), th, a)
    x = x0._replace(X_C=float(qE[0] - pE[0]), Y_C=float(qE[1] - pE[1]), Phi_C=float(phiC))
    return sc, path, sn, true, x


@pytest.mark.parametrize("s_along", [0.1, 0.45, 1.0], ids=["line", "arc", "later"])
def test_touch_correction_removes_cross_track_and_heading_drift(s_along):
    """An odometric pose off by 4 mm across the rail, 3 mm along it and 1.5 deg in heading:
    the touch sensor brings E's cross-track and heading errors back to the sensor's
    resolution and leaves E's along-track error, which the rail cannot show."""
    sc, path, sn, true, x = _setup(s_along)
    a = sc.robot.arm
    th = _theta(x)
    qE_true = _q_E((x.X_C, x.Y_C, x.Phi_C), th, a)
    s_true = guide_nearest(sn.tables[0], qE_true[0], qE_true[1])
    _, _, h, _ = (float(v) for v in path.at_arclength(s_true))
    t, n = np.array([math.cos(h), math.sin(h)]), np.array([-math.sin(h), math.cos(h)])
    y = np.array([x.X_C, x.Y_C, x.Phi_C])               # the platform pose, measured exactly
    y[0:2] += 0.003 * t + 0.004 * n
    y[2] += math.radians(1.5)
    # What odometry and the arm's kinematics put E at, along the rail (the heading error
    # swings E about C too).
    along = (_q_E(y, th, a)[0:2] - qE_true[0:2]) @ t
    rd = raw_readings(0, x, sn, true)                 # the true robot on the rail
    assert rd.touch_ok
    q_fix = np.array(touch_correction(tuple(y), th, rd, sn, true))
    qE_hat = _q_E(q_fix, th, a)
    d = qE_hat[0:2] - qE_true[0:2]
    assert abs(d @ n) < 2e-4                       # cross-track: back within 0.2 mm
    # Heading: within 0.4 deg, plus on an arc the rail's turn over the along-track error
    # (the rail point's heading is taken where odometry says the sensor is).
    kappa = path.at_arclength(s_true)[3]
    assert abs(qE_hat[2] - qE_true[2]) < math.radians(0.4) + abs(kappa * along)
    assert abs(along) > 0.003
    assert d @ t == pytest.approx(along, abs=5e-4)  # along-track: kept
    # The odometry restarts from the fix: the sensor layer, with the odometric pose y, exact
    # joint encoders and no wheel motion since the last tick, measures the corrected pose
    # and keeps it as its odometry pose.
    wheels = (x.wheel1, x.wheel2, x.wheel3)
    sn_exact = sn._replace(theta0=th, theta_ref=th, wheel_ref=wheels)
    th_enc, w_enc = encoder_angles(raw_readings(0, x, sn_exact, true), sn_exact)
    assert th_enc == th
    ss = SensorState(tuple(y), w_enc, Estimator(th, ZERO3), Estimator(w_enc, ZERO3))
    (q_meas, _dq, _th, _dth), ss_new = measure(0, x, ss, sn_exact, true, true)
    np.testing.assert_array_equal(q_meas, q_fix)
    assert np.allclose(ss_new.q_WC, q_meas)


def test_touch_needs_hardware_sensors():
    with pytest.raises(ConfigError, match="sensors.tracking"):
        omms.load("paper", ["sensors.tracking=touch"])


def test_touch_in_the_loop_on_the_twin_beats_odometry_alone():
    """On the twin the odometry drifts (rolling-radius ripple, slip); over 60 s the touch
    sensor keeps the true cross-track error e2 small where odometry alone lets it grow."""
    pytest.importorskip("mujoco")
    odo = omms.simulate(omms.load("experiment_hardware", ["sensors.tracking=odometry"]),
                        duration=60.0)
    tch = omms.simulate(omms.load("experiment_hardware"), duration=60.0)
    assert odo.completed and tch.completed
    late = odo.t > 40
    assert np.abs(tch["e2"][late]).max() < 0.5e-3 < np.abs(odo["e2"][late]).max()
    # The controller's own view stays small in both; only the true error differs.
    assert np.abs(odo["e2_meas"][late]).max() < 0.2e-3
