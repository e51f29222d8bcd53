"""The touch sensor judged by its own readings, and a rail laid with errors (issue 13, item 5).

The master decides whether a touch reading is valid from its two ADC codes alone
(omms.kernels.touch.valid): with the rollers lifted off the rail the springs put the slider
on its end stop, and a slider beyond its stroke reads the end of its range; the true
geometry is never consulted. The rail may be laid off the planned path (an offset, a turn
about its start); the controller reads Eq. 47 against the plan, so what the rail is off by
becomes a true error that no sensor shows.
"""
import math

import numpy as np
import pytest

import omms
from omms import engine, scenario as sc
from omms.sim import pack
from omms.kernels.records import Readings
from omms.sensors import touch as ts

K = engine.get("compiled")
TOUCH = ["sensors.tracking='touch'"]


def _scen(*sets):
    return sc.load("realistic_ideal_calibration", [*TOUCH, *sets])


def test_validity_from_the_codes_alone():
    tp = ts.TouchSensorSpec().params()
    top = tp.slider.levels - 1.0
    assert K.touch.valid(512.0, 512.0, tp)
    assert K.touch.valid(2.0, top - 2.0, tp)             # the margin is 2 codes
    for slider, bar in ((0.0, 512.0), (1.0, 512.0), (top, 512.0), (512.0, top - 1.0)):
        assert not K.touch.valid(slider, bar, tp), (slider, bar)


def test_lifted_rollers_read_the_slider_end_stop_and_are_refused():
    tp = ts.TouchSensorSpec().params()
    c = K.touch.lifted_codes(tp, 0.0, 0.0)
    assert c[0] == tp.slider.levels - 1.0               # on its end stop
    assert not K.touch.valid(c[0], c[1], tp)


def test_off_the_rail_the_hardware_reads_its_end_stop_and_the_master_keeps_odometry():
    s = _scen()
    run, x0, loop = pack.run_records(s, 3)
    sn, true, model = run.sensing, run.plant.robot, run.controller.model
    far = x0._replace(X_C=x0.X_C + 0.5)                  # half a metre off the rail
    rd = K.sensing.raw_readings(1, far, sn, true)
    assert rd.touch_ok and rd.slider_code == run.sensing.touch_params.slider.levels - 1.0
    (q, *_), _ss = K.sensing.process(rd, loop.sensors, sn, model)
    # Refused: the pose is the odometry's, which a reading with no touch gives too.
    (q_odo, *_), _ = K.sensing.process(rd._replace(touch_ok=False), loop.sensors, sn, model)
    assert q == q_odo


def test_on_the_rail_a_reading_is_taken():
    s = _scen()
    run, x0, loop = pack.run_records(s, 3)
    rd = K.sensing.raw_readings(1, x0, run.sensing, run.plant.robot)
    assert K.touch.valid(rd.slider_code, rd.bar_code, run.sensing.touch_params)


def test_the_rail_as_laid_and_as_planned():
    spec = ts.TouchSensorSpec(rail_offset_mm=1.0, rail_rotation_deg=0.2)
    path = sc.load("paper").path_model
    laid, rollers, planned = ts.touch_tables(path, spec)
    assert np.array_equal(planned, ts.guide_table(path))
    # The first segment (a line along X from (0.4, 0.4)): offset 1 mm to the left, then
    # turned by 0.2 deg about the start.
    a = math.radians(0.2)
    assert laid[0, 1:4] == pytest.approx((0.4 - 1e-3 * math.sin(a), 0.4 + 1e-3 * math.cos(a),
                                          a), abs=1e-12)
    assert np.allclose(rollers, ts.offset_table(laid, -spec.roller_radius))


def test_a_rail_laid_off_the_path_is_a_true_error_the_sensor_does_not_show():
    """A 1 mm offset of the rail: the robot follows the rail, so its true cross-track error
    is the offset, while its measured one stays near zero."""
    r0 = omms.simulate(_scen(), duration=30.0)
    r1 = omms.simulate(_scen("sensors.touch.rail_offset_mm=1.0"), duration=30.0)
    late = r1.t > 20.0
    shift = np.mean(r1["e2"][late]) - np.mean(r0["e2"][late])
    assert shift == pytest.approx(-1e-3, abs=5e-5)       # the offset, to 5 %
    assert abs(np.mean(r1["e2_meas"][late]) - np.mean(r0["e2_meas"][late])) < 2e-5


def test_a_wavy_rail_is_held_as_arcs_within_half_a_percent_of_its_wave():
    spec = ts.TouchSensorSpec(rail_waviness_mm=0.5, rail_wavelength_m=0.5,
                              rail_waviness_phase_deg=30.0)
    path = sc.load("paper").path_model
    laid, rollers, planned = ts.touch_tables(path, spec)
    g = ts.guide_table(path)
    assert laid.shape == planned.shape and laid.shape[0] > 4 * g.shape[0]
    assert np.allclose(rollers, ts.offset_table(laid, -spec.roller_radius))
    # The plan cut into pieces is the same curve.
    s = np.linspace(0.0, g[-1, 0], 1500)
    for si in s:
        assert np.allclose(K.touch.guide_point(planned, si)[:3], K.touch.guide_point(g, si)[:3],
                           atol=1e-12)
    # The rail as laid stands off the plan by the wave, A sin(2 pi s / wavelength + phase),
    # measured along the plan's normal (a check independent of how the arcs were made).
    a, lam, ph = 0.5e-3, 0.5, math.radians(30.0)
    err = []
    for si in s[10:-10]:
        x, y, h, _k = K.touch.guide_point(g, si)
        xl, yl, _h, _k = K.touch.guide_point(laid, K.touch.guide_nearest(laid, x, y))
        lateral = -(xl - x) * math.sin(h) + (yl - y) * math.cos(h)
        err.append(lateral - a * math.sin(2 * math.pi * si / lam + ph))
    assert np.max(np.abs(err)) < 0.005 * a
    # G1: each arc ends where the next begins, in the same direction.
    for i in range(laid.shape[0] - 1):
        end = K.touch.guide_point(laid, laid[i + 1, 0] - 1e-12)
        assert end[0:2] == pytest.approx(laid[i + 1, 1:3], abs=1e-9)
        assert end[2] == pytest.approx(laid[i + 1, 3], abs=1e-6)


def test_a_wavy_rail_is_a_true_error_the_sensor_does_not_show():
    """A rail 1 mm wavy at 0.5 m: the robot follows the rail, so its true cross-track error
    carries the wave; the measured one does not (the controller reads against the plan)."""
    r0 = omms.simulate(_scen(), duration=30.0)
    r1 = omms.simulate(_scen("sensors.touch.rail_waviness_mm=1.0"), duration=30.0)
    late = r1.t > 5.0
    d_true = (r1["e2"] - r0["e2"])[late]
    d_meas = (r1["e2_meas"] - r0["e2_meas"])[late]
    assert np.max(np.abs(d_true)) == pytest.approx(1e-3, rel=0.1)     # measured 0.98 mm
    assert np.max(np.abs(d_meas)) < 0.1e-3                            # measured 0.05 mm


@pytest.mark.parametrize("sets,field", [
    ({"rail_waviness_mm": 20.0, "rail_wavelength_m": 0.1}, "rail_waviness_mm"),
    ({"rail_waviness_mm": 0.5, "rail_wavelength_m": 0.05}, "rail_wavelength_m"),
    ({"rail_waviness_mm": -1.0}, "rail_waviness_mm")])
def test_a_rail_the_rollers_cannot_follow_is_refused(sets, field):
    from omms.config import ConfigError
    with pytest.raises(ConfigError, match=field):
        ts.TouchSensorSpec(**sets)
