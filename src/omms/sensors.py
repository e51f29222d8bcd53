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

The touch sensor (omms.touch_sensor) is not in the loop yet; the tracking
error is computed from the odometry pose (docs/sensors.md, docs/realistic.md).
Random draws (encoder phases, potentiometer noise) come from their own
stream, seeded by the scenario's seed, so that switching sensors on does not
change the disturbance draws.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import one_of, param, positive
from .joint_sensors import JointSensorSpec, encoder_count, joint_pots_read
from .platform import wheel_matrix_inverse
from .velocity_estimation import VelocityEstimatorSpec, odometry_step, rate_estimator_step

__all__ = ["MEASUREMENT_NAMES", "SensorSpec", "ideal_measurement", "ideal_measurement_into",
           "hardware_measurement", "sensor_setup", "XS_ROWS"]

MEASUREMENT_NAMES = ("X_C", "Y_C", "Phi_C", "dX_C", "dY_C", "dPhi_C",
                     "theta1", "theta2", "theta3", "dtheta1", "dtheta2", "dtheta3")


@dataclass(frozen=True)
class SensorSpec:
    """What the controller measures (see the module docstring)."""

    mode: str = param("ideal", "", "Section 4", one_of("ideal", "hardware"))
    joint: JointSensorSpec = JointSensorSpec()
    velocity: VelocityEstimatorSpec = VelocityEstimatorSpec()
    pot_startup_samples: int = param(100, "", "averaging at power-up", positive)


# Sensor parameter vector (sp) layout; SP_VE.. holds the rate estimator's pack.
SP_MODE, SP_KJ, SP_KW, SP_VE = 0, 1, 2, 3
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
