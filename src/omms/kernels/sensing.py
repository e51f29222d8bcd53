"""The sensor layer: what the controller is allowed to see of the plant.

``Sensing.hardware = False`` (the paper's simulation) gives exact values. With
hardware sensors the measurement is built as the robot of Section 4 could:

* joint angles: the joint encoders (omms.kernels.adc; 500 lines x4 x 144:1),
  counted from power-up, plus an absolute offset from the potentiometers,
  averaged at power-up (omms.sim.pack);
* joint rates: the rate estimator (omms.kernels.estimation) on those angles;
* platform velocity: the wheel encoders through the rate estimator and Eq. 7,
  rotated into W with the estimated heading;
* platform posture: odometry (dead reckoning from the wheel encoders) from the
  start pose.

With ``Sensing.touch`` the touch sensor of Fig. 6 (omms.kernels.touch), read
from the true robot against the rail, corrects the odometric pose: Eq. 47
(compensated for the rail's curvature) gives the errors relative to the rail
point under the sensor's pivot, whose arc length is estimated from the odometric
pose; the pose of E they imply, with the measured joint angles, replaces the
odometric platform pose in the measurement and in the odometry (its cross-track
and heading drift; the along-track position stays odometric, as the rail cannot
show it; docs/sensors.md).
"""
from __future__ import annotations

import math

from . import kernel
from .adc import encoder_angle, encoder_count
from .arm import fk_local, link_vectors
from .endeffector import q_WE, wrap_angle
from .estimation import odometry_step, rate_estimator_step
from .plant import dq_WC, dtheta, q_WC, theta
from .platform import platform_velocity, wheel_directions
from .records import Readings, SensorState
from .touch import codes, contact, eq47_compensated, guide_nearest, guide_point, lifted_codes, valid, values

__all__ = ["raw_readings", "encoder_angles", "process", "measure", "touch_correction"]


@kernel
def raw_readings(k: int, x, sn, true):
    """What the sensor hardware reads at tick ``k`` from the true State ``x``: a Readings.

    The encoders count from power-up (with their unknown fraction of a count); the touch
    sensor touches the rail with the true robot (the true link lengths of the Robot
    ``true``) and its potentiometers are read through the ADC with this tick's noise
    samples.
    """
    kj, kw = sn.k_joint, sn.k_wheel
    th, thr, phj = theta(x), sn.theta_ref, sn.phase_joint
    w, wr, phw = (x.wheel1, x.wheel2, x.wheel3), sn.wheel_ref, sn.phase_wheel
    joints = (encoder_count(th[0], thr[0], kj, phj[0]), encoder_count(th[1], thr[1], kj, phj[1]),
              encoder_count(th[2], thr[2], kj, phj[2]))
    wheels = (encoder_count(w[0], wr[0], kw, phw[0]), encoder_count(w[1], wr[1], kw, phw[1]),
              encoder_count(w[2], wr[2], kw, phw[2]))
    if not sn.touch:
        return Readings(joints, wheels, False, 0.0, 0.0, 0.0)
    tp = sn.touch_params
    Xt, Yt, tt = link_vectors(th, true.L1, true.L2, true.L3)
    qE = q_WE(q_WC(x), math.cos(x.Phi_C), math.sin(x.Phi_C), fk_local(Xt, Yt, tt))
    g = contact(qE, x.Phi_C + tt, sn.tables, tp)
    n_lin, n_rot = sn.touch_noise[k, 0], sn.touch_noise[k, 1]
    tape = 0.0
    if g.residual < 1e-9:
        # On the rail: the pots read the geometry (saturated beyond their ranges).
        c = codes(g.d_e, g.psi, tp, n_lin, n_rot)
        if sn.tape:
            # The head at the pivot reads the laid rail's arc length there, with the
            # tape's scale and zero errors (omms.sensors.tape).
            scale, zero, lsb = sn.tape_params
            tape = float(round(((1.0 + scale) * g.s_Rs + zero) / lsb))
    else:
        c = lifted_codes(tp, n_lin, n_rot)
    return Readings(joints, wheels, True, c[0], c[1], tape)


@kernel
def encoder_angles(rd, sn):
    """Joint angles (the pots' offset plus the joint encoders) and wheel encoder angles, rad,
    from the Readings ``rd``."""
    kj, kw = sn.k_joint, sn.k_wheel
    c, cw, th0 = rd.joint_counts, rd.wheel_counts, sn.theta0
    joints = (encoder_angle(c[0], th0[0], kj), encoder_angle(c[1], th0[1], kj),
              encoder_angle(c[2], th0[2], kj))
    return joints, (cw[0] / kw, cw[1] / kw, cw[2] / kw)


@kernel(inline=True)
def process(rd, ss, sn, model):
    """The master's side of the sensors: the Readings ``rd`` turned into the measurement.

    Parameters
    ----------
    rd : Readings
    ss : SensorState
    sn : Sensing
    model : Robot
        The controller's model (its wheel geometry and link lengths).

    Returns
    -------
    (q_WC, dq_WC, theta, dtheta), SensorState
        The measured posture (m, m, rad, W), its rate (m/s, m/s, rad/s, W), the
        joint angles (rad) and rates (rad/s); and the sensors' new state.
    """
    L, r = model.L, model.r
    th, w = encoder_angles(rd, sn)
    dth, jest = rate_estimator_step(ss.joints, th, sn.estimator)
    z, west = rate_estimator_step(ss.wheels, w, sn.estimator)
    wp = ss.wheel_prev
    q = odometry_step(ss.q_WC, (w[0] - wp[0], w[1] - wp[1], w[2] - wp[2]), L, r)
    S, C = wheel_directions(q[2])
    dq = platform_velocity(S, C, z, L, r)
    if sn.touch and rd.touch_ok and valid(rd.slider_code, rd.bar_code, sn.touch_params):
        q = touch_correction(q, th, rd, sn, model)
    return (q, dq, th, dth), SensorState(q, w, jest, west)


@kernel(inline=True)
def measure(k: int, x, ss, sn, model, true):
    """What the sensors give the controller at tick ``k``: :func:`process` of
    :func:`raw_readings` (hardware sensors), or the true state (ideal sensors).

    ``x`` is the true State, ``ss`` the SensorState, ``sn`` the Sensing, ``model`` and
    ``true`` the controller's model and the true Robot. Returns as :func:`process`.
    """
    if not sn.hardware:
        return (q_WC(x), dq_WC(x), theta(x), dtheta(x)), ss
    return process(raw_readings(k, x, sn, true), ss, sn, model)


@kernel
def touch_correction(q_hat, theta_hat, rd, sn, model):
    """The odometric platform pose ``q_hat`` (m, m, rad, W) corrected by the touch sensor.

    ``rd`` holds the touch sensor's ADC codes (judged valid: omms.kernels.touch.valid); the
    controller places the sensor with its own estimate ``q_hat, theta_hat`` and link
    lengths (``model``).
    """
    planned = sn.tables[2]            # the rail as planned: the controller's belief
    tp = sn.touch_params
    dp = values(rd.slider_code, rd.bar_code, tp)     # d_e (m), psi (rad)
    # Where the controller believes E and the sensor's pivot are.
    X, Y, t123 = link_vectors(theta_hat, model.L1, model.L2, model.L3)
    fk = fk_local(X, Y, t123)
    qE_hat = q_WE(q_hat, math.cos(q_hat[2]), math.sin(q_hat[2]), fk)
    phi3 = q_hat[2] + t123
    if sn.tape:
        # The tape says where along the rail the pivot is: the along-track position
        # no longer comes from the odometry (omms.sensors.tape).
        s_star = rd.tape_code * sn.tape_params[2]
    else:
        s_star = guide_nearest(planned, qE_hat[0] + dp[0] * math.cos(phi3),
                               qE_hat[1] + dp[0] * math.sin(phi3))
    xg, yg, hg, kg = guide_point(planned, s_star)
    e = eq47_compensated(dp[0], dp[1], tp.roller_radius, tp.roller_offset, kg)
    # The pose of E with these errors relative to the rail point (Eq. 19 inverted) ...
    phi_E = hg - e[2]
    cE, sE = math.cos(phi_E), math.sin(phi_E)
    xE = xg - (cE * e[0] - sE * e[1])
    yE = yg - (sE * e[0] + cE * e[1])
    # ... and the platform pose that puts E there with the measured joint angles
    # (Phi_E = Phi_C + theta123 - pi/2), the heading kept continuous.
    phi_C = q_hat[2] + wrap_angle(phi_E - t123 + 0.5 * math.pi - q_hat[2])
    c, s = math.cos(phi_C), math.sin(phi_C)
    return (xE - (c * fk[0] - s * fk[1]), yE - (s * fk[0] + c * fk[1]), phi_C)
