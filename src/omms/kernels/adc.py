"""Potentiometers through an ADC (Eq. 48's sensors, Section 4.4) and incremental encoders.

Every assumption and number is derived and sourced in docs/sensors.md.

ADC channel
-----------
A potentiometer maps a position ``x`` (m or rad) linearly onto ``0 .. V_ref``
over its electrical travel ``[x_min, x_min + x_span]``; an independent-linearity
error ``lin * cos(2 pi u)`` (fraction of full scale, ``u`` the travel fraction)
and Gaussian noise of ``noise_lsb`` LSB are added before an ideal
round-to-nearest quantiser with ``2^bits`` codes, clipped to ``0 .. 2^bits - 1``.
The value is reconstructed as ``x_min + code * x_span / 2^bits``, so without noise
and linearity error the error is at most half an LSB. A channel is an
:class:`~omms.kernels.records.AdcChannel`.

Encoder
-------
An incremental quadrature encoder on the motor shaft counts
``k = lines * 4 * gear / (2 pi)`` counts per radian of the output (joint or
wheel) angle; its count since power-up is ``floor((angle - angle0) k + phase)``
with ``phase`` in [0, 1) the unknown fraction of a count at power-up. Counts are
integer-valued floats. A motor-side encoder does not see gear backlash.

Noise is never drawn here: the functions take pre-drawn standard normal samples.
"""
from __future__ import annotations

import math

import numpy as np

from . import kernel

__all__ = ["adc_code", "pot_voltage", "pot_code", "pot_value", "pot_read", "encoder_count",
           "encoder_angle"]

_TWO_PI = 2.0 * math.pi


@kernel
def adc_code(v: float, vref: float, levels: float) -> float:
    """Ideal round-to-nearest ADC: code of voltage ``v`` (V), clipped to ``0 .. levels - 1``.

    ``levels = 2^bits``; one LSB is ``vref / levels`` (4.88 mV for 10 bits at 5 V).
    Returns the code as an integer-valued float.
    """
    c = np.floor(v / vref * levels + 0.5)
    return min(max(c, 0.0), levels - 1.0)


@kernel
def pot_voltage(x: float, ch) -> float:
    """Wiper voltage (V) of a potentiometer at position ``x`` (m or rad) on channel ``ch``.

    Linear over the electrical travel plus the independent-linearity error
    ``lin * cos(2 pi u)`` of full scale, ``u = (x - x_min) / x_span``; outside the
    travel the wiper sits at the end (0 V or V_ref).
    """
    u = (x - ch.x_min) / ch.x_span
    u = min(max(u, 0.0), 1.0)
    return ch.vref * (u + ch.linearity * math.cos(_TWO_PI * u))


@kernel
def pot_code(x: float, ch, n: float) -> float:
    """ADC code of a potentiometer at ``x`` (m or rad); ``n`` a standard normal sample.

    The noise added before quantisation is ``noise_lsb * n`` LSB.
    """
    levels = ch.levels
    v = pot_voltage(x, ch) + ch.noise_lsb * n * ch.vref / levels
    return adc_code(v, ch.vref, levels)


@kernel
def pot_value(code: float, ch) -> float:
    """Position (m or rad) the controller reconstructs from an ADC code: ``x_min + code LSB``."""
    return ch.x_min + code * ch.x_span / ch.levels


@kernel
def pot_read(x: float, ch, n: float) -> float:
    """Measured position (m or rad): :func:`pot_code` then :func:`pot_value`."""
    return pot_value(pot_code(x, ch, n), ch)


@kernel
def encoder_count(angle: float, angle0: float, k: float, phase: float) -> float:
    """Count of an incremental encoder: ``floor((angle - angle0) k + phase)``.

    ``angle, angle0``: output-shaft angle now and at power-up (when the count was 0),
    rad; ``k`` counts per rad of output angle; ``phase`` the fraction of a count at
    power-up, in [0, 1).
    """
    return np.floor((angle - angle0) * k + phase)


@kernel
def encoder_angle(count: float, angle0: float, k: float) -> float:
    """Angle (rad) reconstructed from a count: ``angle0 + count / k`` (within one count below)."""
    return angle0 + count / k
