"""The touch sensor in the loop (sensors.tracking = "touch"): the odometry's correction."""
import math

import numpy as np
import pytest

import omms
from omms import plant, sensors
from omms.config import ConfigError
from omms.endeffector import q_WE, tracking_error
from omms.path import Path
from omms.simulation import initial_plant_state
from omms.touch_sensor import TouchSensorSpec, guide_nearest


def _setup(s_along):
    sc = omms.load("realistic", ["sensors.tracking=touch", "sensors.touch.noise_lsb=0"])
    path = Path(sc.path)
    tt, tn, tsp = sensors.touch_setup(sc.sensors, path, 3, np.random.default_rng(0))
    a = sc.robot.arm
    x = initial_plant_state(sc)
    # Put the true robot at the path point s_along, with a small error.
    X, Y, h, _ = (float(v) for v in path.at_arclength(s_along))
    qE = np.array([X - 0.001 * math.sin(h), Y + 0.001 * math.cos(h), h - math.radians(1.0)])
    th = x[3:6]
    phiC = qE[2] - th.sum() + math.pi / 2
    pE = q_WE(np.array([0.0, 0.0, phiC]), th, a.L1, a.L2, a.L3)
    x[0:3] = [qE[0] - pE[0], qE[1] - pE[1], phiC]
    return sc, path, tt, tsp, x


@pytest.mark.parametrize("s_along", [0.1, 0.45, 1.0], ids=["line", "arc", "later"])
def test_touch_correction_removes_cross_track_and_heading_drift(s_along):
    """An odometric pose off by 4 mm across the rail, 3 mm along it and 1.5 deg in heading:
    the touch sensor brings E's cross-track and heading errors back to the sensor's
    resolution and leaves E's along-track error, which the rail cannot show."""
    sc, path, tt, tsp, x = _setup(s_along)
    a = sc.robot.arm
    qE_true = q_WE(x[0:3], x[3:6], a.L1, a.L2, a.L3)
    s_true = guide_nearest(tt[0], qE_true[0], qE_true[1])
    _, _, h, _ = (float(v) for v in path.at_arclength(s_true))
    t, n = np.array([math.cos(h), math.sin(h)]), np.array([-math.sin(h), math.cos(h)])
    y = sensors.ideal_measurement(x)
    y[0:2] += 0.003 * t + 0.004 * n
    y[2] += math.radians(1.5)
    # What odometry and the arm's kinematics put E at, along the rail (the heading error
    # swings E about C too).
    along = (q_WE(y[0:3], x[3:6], a.L1, a.L2, a.L3)[0:2] - qE_true[0:2]) @ t
    xs = np.zeros((sensors.XS_ROWS, 3))
    sensors.touch_correction(y, x, xs, tt, np.zeros(2), tsp, a.L1, a.L2, a.L3, a.L1, a.L2, a.L3)
    qE_hat = q_WE(y[0:3], x[3:6], a.L1, a.L2, a.L3)
    d = qE_hat[0:2] - qE_true[0:2]
    assert abs(d @ n) < 2e-4                       # cross-track: back within 0.2 mm
    # Heading: within 0.4 deg, plus on an arc the rail's turn over the along-track error
    # (the rail point's heading is taken where odometry says the sensor is).
    kappa = path.at_arclength(s_true)[3]
    assert abs(qE_hat[2] - qE_true[2]) < math.radians(0.4) + abs(kappa * along)
    assert abs(along) > 0.003
    assert d @ t == pytest.approx(along, abs=5e-4)  # along-track: kept
    assert np.allclose(xs[sensors.XS_Q], y[0:3])   # the odometry restarts from the fix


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
