"""Joint potentiometers through a 10-bit ADC (Eq. 48) and incremental encoders (Section 4.3).

Sensors of the arm and the wheels of Section 4: their specs (the models are
kernels, omms.kernels.adc).
Every assumption and number is derived and sourced in docs/sensors.md; in
short (assumptions marked *):

=======================  ======================================  ===========================
sensor                   model                                   resolution
=======================  ======================================  ===========================
joint potentiometer      340 deg electrical travel* on 0..5 V,   340 deg / 1024
(one per joint, Eq. 48)  read by the PIC18F452 10-bit ADC         = 0.332 deg = 5.80 mrad
                         (Section 4.4), centred on the desired
                         posture (45, 90, -45) deg*
joint encoder            500 lines* x 4 (quadrature) on the      2000 * 144 = 288 000 counts/rev
                         motor shaft, 144:1 gear (Section 4.3)   = 21.8 urad per count
wheel encoder            500 lines* x 4 on the motor shaft,      2000 * 71 = 142 000 counts/rev
                         71:1 gear (Section 4.3)                 = 44.2 urad per count
=======================  ======================================  ===========================

The ADC channel and encoder models are described in omms.kernels.adc.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..config import ConfigError, count, finite, nonnegative, param, positive
from ..kernels.records import AdcChannel

__all__ = ["JointSensorSpec", "adc_channel"]

_TWO_PI = 2.0 * math.pi


def _bits(v) -> str | None:
    return None if 1 <= v <= 24 else "must be between 1 and 24"


_bits.range = (1, 24)  # type: ignore[attr-defined]


def adc_channel(x_min: float, x_span: float, vref: float, bits: int, *, noise_lsb: float,
                linearity: float) -> AdcChannel:
    """An :class:`~omms.kernels.records.AdcChannel` (omms.kernels.adc).

    Parameters
    ----------
    x_min, x_span : float
        Position at 0 V and electrical travel (same unit as the position: m or rad).
    vref : float
        ADC reference voltage, V.
    bits : int
        ADC resolution, bit.
    noise_lsb : float
        Standard deviation of the additive noise before quantisation, LSB.
    linearity : float
        Peak independent-linearity error, fraction of full scale.
    """
    return AdcChannel(float(x_min), float(x_span), float(vref), float(2 ** bits),
                      float(noise_lsb), float(linearity))


@dataclass(frozen=True)
class JointSensorSpec:
    """Joint potentiometers and the joint and wheel encoders (docs/sensors.md).

    ================  ========  ===========================================================
    field             unit      source
    ================  ========  ===========================================================
    pot_range_deg     deg       assumption: 340 deg electrical travel of a single-turn
                                conductive-plastic servo potentiometer (datasheet-typical)
    pot_center_deg    deg       assumption: mid-travel at the desired posture (Eq. 48,
                                Section 5.2: 45, 90, -45 deg)
    vref              V         Section 4.4: PIC18F452 on 5 V, V_ref = V_DD
    adc_bits          bit       Section 4.4: PIC18F452 10-bit ADC
    noise_lsb         LSB       assumption: 0.5 LSB rms (wiper noise, PWM pickup from the
                                LMD18200 drivers, ADC transition noise)
    linearity         1         assumption: 0 (calibrated); datasheets give 0.25-2 %
    joint_lines       1/rev     assumption: 500-line encoder on the motor shaft
    wheel_lines       1/rev     assumption: 500-line encoder on the motor shaft
    quadrature        1         x4 decoding of the A/B channels
    joint_gear        1         Section 4.3: 144:1
    wheel_gear        1         Section 4.3: 71:1
    ================  ========  ===========================================================
    """

    pot_range_deg: float = param(340.0, "deg", "assumption (datasheet-typical)", positive)
    pot_center_deg: tuple[float, float, float] = param((45.0, 90.0, -45.0), "deg",
                                                       "assumption: desired posture", finite)
    vref: float = param(5.0, "V", "Section 4.4 (PIC18F452, V_DD = 5 V)", positive)
    adc_bits: int = param(10, "bit", "Section 4.4 (PIC18F452)", _bits)
    noise_lsb: float = param(0.5, "LSB", "assumption", nonnegative)
    linearity: float = param(0.0, "1", "assumption (calibrated)", nonnegative)
    joint_lines: int = param(500, "1/rev", "assumption", count(1, 1_000_000))
    wheel_lines: int = param(500, "1/rev", "assumption", count(1, 1_000_000))
    quadrature: int = param(4, "1", "x4 quadrature decoding", count(1, 4))
    joint_gear: float = param(144.0, "1", "Section 4.3", positive)
    wheel_gear: float = param(71.0, "1", "Section 4.3", positive)

    def __post_init__(self):
        if self.pot_range_deg > 360.0:
            raise ConfigError("pot_range_deg", "a single-turn potentiometer covers <= 360 deg")
        if self.quadrature not in (1, 2, 4):
            raise ConfigError("quadrature", "must be 1, 2 or 4")
        if self.linearity >= 0.1:
            raise ConfigError("linearity", "must be < 0.1 (10 % of full scale)")

    @property
    def joint_counts_per_rad(self) -> float:
        """Joint encoder counts per radian of joint angle (motor-side encoder times gear)."""
        return self.joint_lines * self.quadrature * self.joint_gear / _TWO_PI

    @property
    def wheel_counts_per_rad(self) -> float:
        """Wheel encoder counts per radian of wheel angle."""
        return self.wheel_lines * self.quadrature * self.wheel_gear / _TWO_PI

    @property
    def pot_lsb(self) -> float:
        """Joint potentiometer resolution, rad per ADC code."""
        return math.radians(self.pot_range_deg) / 2 ** self.adc_bits

    def pot_channels(self, offsets=(0.0, 0.0, 0.0)) -> tuple:
        """The three joint potentiometers' :class:`~omms.kernels.records.AdcChannel`.

        ``offsets`` (rad): each pot's mounting offset (omms.sensors.calibration); a pot
        mounted ``d`` off reads the joint angle minus ``d`` through the nominal channel
        (``offsets`` 0), which is the one the controller converts codes with.
        """
        span = math.radians(self.pot_range_deg)
        return tuple(adc_channel(math.radians(c) - 0.5 * span + d, span, self.vref,
                                 self.adc_bits, noise_lsb=self.noise_lsb, linearity=self.linearity)
                     for c, d in zip(self.pot_center_deg, offsets))
