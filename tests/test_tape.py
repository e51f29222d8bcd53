"""The absolute scale along the rail (omms.sensors.tape; issue 14, item 2).

The tape's head reads the laid rail's arc length under the touch sensor's pivot with the
tape's scale and zero errors; the master takes it as the planned arc length there, so the
along-track position no longer comes from the odometry. Checked: the reading against a
brute-force foot of the pivot on a densely sampled rail (not the kernels' closed-form
nearest point); the draw of the zero by seed on a stream of its own; the tape off changes
nothing; in the loop the along-track error the controller cannot see (true e1 minus
measured) shrinks to the tape's own errors; bad set-ups are one line.
"""
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import omms
from omms import engine, scenario as sc
from omms.sim import pack
from omms.config import ConfigError
from omms.kernels.arm import fk_local, link_vectors
from omms.kernels.endeffector import q_WE
from omms.sensors import tape as tp_mod

K = engine.get("compiled")
EXAMPLE = os.path.join(os.path.dirname(__file__), "..", "examples", "realistic_tape.toml")


def _scen(*sets):
    return sc.load(EXAMPLE, list(sets))


def _pivot_arc_length_brute(x, run, robot):
    """Arc length of the laid rail's point nearest the bar's pivot, by sampling the rail
    every 20 um (the pivot from the true pose, link lengths and the slider's reading)."""
    sn = run.sensing
    th = (x.theta1, x.theta2, x.theta3)
    X, Y, t123 = link_vectors(th, robot.L1, robot.L2, robot.L3)
    qE = q_WE((x.X_C, x.Y_C, x.Phi_C), math.cos(x.Phi_C), math.sin(x.Phi_C), fk_local(X, Y, t123))
    phi3 = x.Phi_C + t123
    g = K.touch.contact(qE, phi3, sn.tables, sn.touch_params)
    ox, oy = qE[0] + g.d_e * math.cos(phi3), qE[1] + g.d_e * math.sin(phi3)
    laid = sn.tables[0]
    s = np.arange(laid[0, 0], laid[-1, 0], 2e-5)
    pts = np.array([K.touch.guide_point(laid, si)[:2] for si in s])
    return float(s[np.argmin(np.hypot(pts[:, 0] - ox, pts[:, 1] - oy))])


def test_the_reading_is_the_pivots_arc_length_with_the_tapes_errors():
    s = _scen("sensors.tape.scale_error_ppm=2000", "sensors.tape.zero_sd_mm=1.0",
              "sensors.tape.resolution=1e-5")
    run, x0, _loop = pack.run_records(s, 3)
    robot = run.plant.robot
    scale, zero, lsb = run.sensing.tape_params
    assert (scale, lsb) == (2e-3, 1e-5) and zero != 0.0
    # Further along the rail than the start: the robot moved 0.3 m along the first line.
    x = x0._replace(X_C=x0.X_C + 0.3)
    rd = K.sensing.raw_readings(1, x, run.sensing, robot)
    s_true = _pivot_arc_length_brute(x, run, robot)
    assert 0.25 < s_true < 0.35
    want = ((1 + scale) * s_true + zero) / lsb
    assert abs(rd.tape_code - want) <= 0.5 + 2e-5 / lsb       # quantised; the sampling's step
    assert rd.tape_code == round(rd.tape_code)


def test_the_zero_is_drawn_from_its_own_stream_and_off_changes_nothing():
    a = tp_mod.tape_params(_scen("seed=4"))
    assert a == tp_mod.tape_params(_scen("seed=4"))
    assert a[1] != tp_mod.tape_params(_scen("seed=5"))[1]
    assert a[1] == pytest.approx(0.2e-3 * np.random.default_rng([4, 5]).standard_normal())
    off = _scen("sensors.tape.on=false")
    assert tp_mod.tape_params(off) == (0.0, 0.0, 1.0)
    # The rest of the run's draws do not move when the tape is on.
    r_on, x_on, _ = pack.run_records(_scen("seed=4"), 3)
    r_off, x_off, _ = pack.run_records(_scen("seed=4", "sensors.tape.on=false"), 3)
    assert x_on == x_off
    assert np.array_equal(r_on.sensing.touch_noise, r_off.sensing.touch_noise)
    assert r_on.sensing.theta0 == r_off.sensing.theta0


def test_in_the_loop_the_along_track_error_shrinks_to_the_tapes():
    """Without the tape the true e1 carries the hand placement and the odometry's drift,
    which the measured e1 does not show; with it, what is left is the tape's zero and
    scale (0.2 mm sd, 50 ppm of 2.3 m) and the errors in placing E from the pivot."""
    r0 = omms.simulate(_scen("sensors.tape.on=false", "seed=1"), duration=40.0)
    r1 = omms.simulate(_scen("seed=1"), duration=40.0)
    late = r1.t > 10.0
    hidden0 = np.max(np.abs(r0["e1"] - r0["e1_meas"])[late])
    hidden1 = np.max(np.abs(r1["e1"] - r1["e1_meas"])[late])
    zero = abs(tp_mod.tape_params(_scen("seed=1"))[1])
    assert hidden0 > 3e-3                                   # measured 4.14 mm, unseen
    # What is left (0.30 mm here, the zero drawn 0.05 mm): the tape's zero and scale, and
    # the joints' and the slider's errors in placing E from the pivot.
    assert hidden1 < 0.1 * hidden0, (hidden1, hidden0, zero)
    assert np.max(np.abs(r1["e1"])[late]) < 0.7e-3           # Section 5.2's bound on e1


def test_bad_set_ups_are_one_line(tmp_path):
    with pytest.raises(ConfigError, match="sensors.tape.on.*tracking"):
        sc.load("realistic", ["sensors.tape.on=true"])
    with pytest.raises(ConfigError, match="resolution"):
        _scen("sensors.tape.resolution=0.01")
    with pytest.raises(ConfigError, match="scale_error_ppm"):
        _scen("sensors.tape.scale_error_ppm=20000")
    p = subprocess.run([sys.executable, "-m", "omms.cli", "realtime", EXAMPLE, "--duration",
                        "1", "--out", str(tmp_path / "rt")], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2 and p.stderr.startswith("omms: error: sensors.tape.on: ")
    assert p.stderr.count("\n") == 1, p.stderr
