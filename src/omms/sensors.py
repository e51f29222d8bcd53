"""Sensor models in the loop: what the controller is allowed to see of the plant.

The measurement vector ``y`` (12) that every controller takes is

=====  ===============================  ===============
index  signal                           unit
=====  ===============================  ===============
0-2    q_WC = X_C, Y_C, Phi_C           m, m, rad
3-5    dq_WC (in W)                     m/s, m/s, rad/s
6-8    theta1..3                        rad
9-11   dtheta1..3                       rad/s
=====  ===============================  ===============

``sensors.mode = "ideal"`` (the paper's simulation) gives exact values.
``"hardware"`` builds ``y`` the way the robot of Section 4 could:

* joint angles: the joint encoders (omms.joint_sensors; 500 lines x4 x 144:1),
  counted from power-up, plus an absolute offset from the potentiometers
  (10-bit ADC), averaged over ``pot_startup_samples`` readings at rest;
* joint rates: the rate estimator (omms.velocity_estimation) on those angles;
* platform velocity: the wheel encoders (500 x4 x 71:1) through the rate
  estimator and Eq. 7, rotated into W with the estimated heading;
* platform posture: odometry (dead reckoning from the wheel encoders) from
  the known start pose of Table 2.

With ``sensors.tracking = "odometry"`` the tracking error is computed from the
odometry pose and the arm's forward kinematics. ``"touch"`` adds the touch
sensor of Fig. 6 (omms.touch_sensor), read from the true robot against the
rail: Eq. 47 (compensated for the rail's curvature) gives the errors relative
to the rail point under the sensor's pivot, whose arc length is estimated from
the odometric pose; the pose of E they imply, with the measured joint angles,
replaces the odometric platform pose in ``y`` and in the odometry (its
cross-track and heading drift; the along-track position stays odometric, as
the rail cannot show it; docs/sensors.md).
Random draws (encoder phases, potentiometer noise) come from their own
stream, seeded by the scenario's seed, so that switching sensors on does not
change the disturbance draws.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .arm import fk_local_t, link_vectors
from .config import ConfigError, one_of, param, positive
from .endeffector import q_WE_t, wrap_angle
from .joint_sensors import JointSensorSpec, encoder_count, joint_pots_read
from .platform import wheel_matrix_inverse
from .touch_sensor import (TC_DE, TC_OK, TC_PSI, TS_B, TS_RR, TS_SIZE, TouchSensorSpec,
                           draw_touch_noise, eq47_compensated, guide_nearest, guide_point,
                           touch_contact, touch_readings, touch_tables)
from .velocity_estimation import VelocityEstimatorSpec, odometry_step, rate_estimator_step

__all__ = ["MEASUREMENT_NAMES", "SensorSpec", "ideal_measurement", "ideal_measurement_into",
           "hardware_measurement", "sensor_setup", "XS_ROWS", "touch_setup",
           "touch_correction"]

MEASUREMENT_NAMES = ("X_C", "Y_C", "Phi_C", "dX_C", "dY_C", "dPhi_C",
                     "theta1", "theta2", "theta3", "dtheta1", "dtheta2", "dtheta3")


@dataclass(frozen=True)
class SensorSpec:
    """What the controller measures (see the module docstring)."""

    mode: str = param("ideal", "", "Section 4", one_of("ideal", "hardware"))
    joint: JointSensorSpec = JointSensorSpec()
    velocity: VelocityEstimatorSpec = VelocityEstimatorSpec()
    pot_startup_samples: int = param(100, "", "averaging at power-up", positive)
    tracking: str = param("odometry", "", "source of the platform pose behind e_o: odometry, or "
                          "odometry corrected by the touch sensor (Eq. 47)",
                          one_of("odometry", "touch"))
    touch: TouchSensorSpec = TouchSensorSpec()

    def __post_init__(self):
        if self.tracking == "touch" and self.mode != "hardware":
            raise ConfigError("sensors.tracking", "'touch' needs sensors.mode = 'hardware'")


# Sensor parameter vector (sp) layout; SP_VE.. holds the rate estimator's pack.
SP_MODE, SP_KJ, SP_KW, SP_TOUCH, SP_VE = 0, 1, 2, 3, 4
# Rows of the sensor state ``xs`` (11 x 3).
XS_TH0 = 0       # absolute joint angles at power-up, from the potentiometers
XS_THREF = 1     # true joint angles at power-up (the joint encoders count from them)
XS_PHJ = 2       # joint encoder phases
XS_PHW = 3       # wheel encoder phases
XS_WREF = 4      # true wheel angles at power-up
XS_Q = 5         # odometry pose
XS_WPREV = 6     # wheel encoder angles at the last sample
XS_JEST = 7      # joint rate estimator state (rows 7-8)
XS_WEST = 9      # wheel rate estimator state (rows 9-10)
XS_ROWS = 11


def ideal_measurement(x: np.ndarray) -> np.ndarray:
    """Exact measurement ``y`` of plant state ``x`` (see omms.plant for its layout)."""
    y = np.empty(12)
    ideal_measurement_into(x, y)
    return y


def ideal_measurement_into(x: np.ndarray, y: np.ndarray) -> None:
    """:func:`ideal_measurement` written into ``y`` (12,)."""
    for i in range(3):
        y[i] = x[i]
        y[3 + i] = x[6 + i]
        y[6 + i] = x[3 + i]
        y[9 + i] = x[9 + i]


def sensor_setup(spec: SensorSpec, x0: np.ndarray, T: float, rng: np.random.Generator):
    """Parameter vector ``sp`` and initial state ``xs`` of the sensors for plant state ``x0``.

    Draws the encoder phases and the power-up potentiometer noise from ``rng``.
    """
    vp = spec.velocity.pack(T)
    sp = np.zeros(SP_VE + vp.size)
    sp[SP_MODE] = 1.0 if spec.mode == "hardware" else 0.0
    sp[SP_KJ] = spec.joint.joint_counts_per_rad
    sp[SP_KW] = spec.joint.wheel_counts_per_rad
    sp[SP_TOUCH] = 1.0 if spec.tracking == "touch" else 0.0
    sp[SP_VE:] = vp
    xs = np.zeros((XS_ROWS, 3))
    if spec.mode != "hardware":
        return sp, xs
    js = spec.joint.pack()
    n = spec.pot_startup_samples
    noise = rng.standard_normal(size=(n, 3))
    th = x0[3:6]
    xs[XS_TH0] = np.mean([joint_pots_read(th, js, noise[i]) for i in range(n)], axis=0)
    xs[XS_THREF] = th
    xs[XS_PHJ] = rng.random(3)
    xs[XS_PHW] = rng.random(3)
    xs[XS_WREF] = x0[12:15]
    xs[XS_Q] = x0[0:3]       # Table 2's start pose is known
    # At rest at power-up: the estimators start from the first readings and zero rates.
    th_hat, w_hat = _encoder_angles(x0, xs, sp)
    xs[XS_WPREV] = w_hat
    xs[XS_JEST] = th_hat
    xs[XS_WEST] = w_hat
    return sp, xs


def _encoder_angles(x, xs, sp):
    """Joint angles (pots offset + joint encoders) and wheel encoder angles, rad."""
    th = np.empty(3)
    w = np.empty(3)
    for i in range(3):
        c = encoder_count(x[3 + i], xs[XS_THREF, i], sp[SP_KJ], xs[XS_PHJ, i])
        th[i] = xs[XS_TH0, i] + c / sp[SP_KJ]
        cw = encoder_count(x[12 + i], xs[XS_WREF, i], sp[SP_KW], xs[XS_PHW, i])
        w[i] = cw / sp[SP_KW]
    return th, w


def hardware_measurement(x: np.ndarray, xs: np.ndarray, sp: np.ndarray, L: float,
                         r: float) -> np.ndarray:
    """Measurement ``y`` from encoders, potentiometers and odometry; updates ``xs`` in place.

    Parameters
    ----------
    x : plant state (omms.plant); xs, sp : from :func:`sensor_setup`
    L, r : float
        The controller's wheel distance and radius, m (Table 1).
    """
    th, w = _encoder_angles(x, xs, sp)
    vp = sp[SP_VE:]
    dth = rate_estimator_step(xs[XS_JEST:XS_JEST + 2], th, vp)
    z = rate_estimator_step(xs[XS_WEST:XS_WEST + 2], w, vp)
    q = odometry_step(xs[XS_Q], w - xs[XS_WPREV], L, r)
    for i in range(3):
        xs[XS_Q, i] = q[i]
        xs[XS_WPREV, i] = w[i]
    H = wheel_matrix_inverse(q[2], L)
    y = np.empty(12)
    y[0:3] = q
    for i in range(3):
        y[3 + i] = r * (H[i, 0] * z[0] + H[i, 1] * z[1] + H[i, 2] * z[2])
    y[6:9] = th
    y[9:12] = dth
    return y


def touch_setup(spec: SensorSpec, path, n: int, rng: np.random.Generator):
    """``(tables, noise, tsp)`` of the touch sensor for ``n`` samples along ``path``.

    ``tables`` from omms.touch_sensor.touch_tables, ``noise`` (n, 2) standard normal
    samples for its two ADC channels (drawn from ``rng``), ``tsp`` its packed
    parameters. Placeholders of the same types when ``tracking`` is not ``"touch"``.
    """
    if spec.tracking != "touch":
        return np.zeros((2, 2, 5)), np.zeros((1, 2)), np.zeros(TS_SIZE)
    return touch_tables(path, spec.touch), draw_touch_noise(n, rng), spec.touch.pack()


def touch_correction(y: np.ndarray, x: np.ndarray, xs: np.ndarray, tables: np.ndarray,
                     noise: np.ndarray, tsp: np.ndarray, Lt1: float, Lt2: float, Lt3: float,
                     L1: float, L2: float, L3: float) -> None:
    """Correct the odometric platform pose in ``y`` and ``xs`` with the touch sensor.

    Parameters
    ----------
    y : (12,) array
        The hardware measurement, updated in place (``y[0:3]``, m, m, rad, W).
    x : plant state
        The true robot, which the sensor touches the rail with.
    xs : array
        Sensor state; its odometry pose is set to the corrected one.
    tables, noise, tsp : arrays
        From :func:`touch_setup` (``noise`` this sample's two values).
    Lt1, Lt2, Lt3 : float
        The true link lengths (the sensor's geometry), m.
    L1, L2, L3 : float
        The controller's link lengths, m.

    Off the rail (the slider beyond its stroke) ``y`` keeps the odometric pose.
    """
    Xt, Yt, tt = link_vectors((x[3], x[4], x[5]), Lt1, Lt2, Lt3)
    qE = q_WE_t((x[0], x[1], x[2]), math.cos(x[2]), math.sin(x[2]), fk_local_t(Xt, Yt, tt))
    g = touch_contact(qE, x[2] + tt, tables, tsp)
    if g[TC_OK] < 0.5:
        return
    rd = touch_readings(g[TC_DE], g[TC_PSI], tsp, noise)
    # Where the controller believes E and the sensor's pivot are.
    X, Y, t123 = link_vectors((y[6], y[7], y[8]), L1, L2, L3)
    fk = fk_local_t(X, Y, t123)
    qE_hat = q_WE_t((y[0], y[1], y[2]), math.cos(y[2]), math.sin(y[2]), fk)
    phi3 = y[2] + t123
    s_star = guide_nearest(tables[0], qE_hat[0] + rd[0] * math.cos(phi3),
                           qE_hat[1] + rd[0] * math.sin(phi3))
    xg, yg, hg, kg = guide_point(tables[0], s_star)
    e = eq47_compensated(rd[0], rd[1], tsp[TS_RR], tsp[TS_B], kg)
    # The pose of E with these errors relative to the rail point (Eq. 19 inverted) ...
    phi_E = hg - e[2]
    cE, sE = math.cos(phi_E), math.sin(phi_E)
    xE = xg - (cE * e[0] - sE * e[1])
    yE = yg - (sE * e[0] + cE * e[1])
    # ... and the platform pose that puts E there with the measured joint angles
    # (Phi_E = Phi_C + theta123 - pi/2), the heading kept continuous.
    phi_C = y[2] + wrap_angle(phi_E - t123 + 0.5 * math.pi - y[2])
    c, s = math.cos(phi_C), math.sin(phi_C)
    y[0] = xE - (c * fk[0] - s * fk[1])
    y[1] = yE - (s * fk[0] + c * fk[1])
    y[2] = phi_C
    for i in range(3):
        xs[XS_Q, i] = y[i]
