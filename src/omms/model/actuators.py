"""Actuator limits between the controller and the plant (realistic loop).

The paper's simulation applies whatever the laws ask for. A real OMMS runs its
motors from 24 V (Section 4.3), and its joints can give only so much torque. A
controller also needs time to compute, so its command may reach the motors one
sample late.

=====================  ======  ===========================================
field                  unit    meaning
=====================  ======  ===========================================
wheel_voltage_limit    V       clip each wheel voltage to +-limit; 0 = none
joint_torque_limit     N m     clip each joint torque; 0 = none
delay_steps            1       0, or 1: the command of t_k acts from t_k+1
=====================  ======  ===========================================

:func:`joint_torque_limit` derives a torque limit from the arm motors' data. The
limits themselves are applied by the kernels (omms.kernels.actuators).
"""
from __future__ import annotations

from dataclasses import dataclass


from ..config import ConfigError, count, nonnegative, param

__all__ = ["ActuatorSpec", "joint_torque_limit"]


def joint_torque_limit(power_w: float = 50.8, voltage_v: float = 24.0, gear: float = 144.0,
                       k_t: float = 7.2e-2, *, efficiency: float = 0.7) -> float:
    """Continuous joint torque (N m) of a geared DC motor at its rated current.

    Rated current ``P/V``, output torque ``gear * k_t * I * efficiency``.  The
    defaults are Section 4.3's arm motors (50.8 W, 24 V, 144:1); ``k_t`` is
    assumed equal to Table 1's wheel motor constant, and the gear efficiency
    0.7 is an assumption: together about 15.4 N m.
    """
    return gear * k_t * (power_w / voltage_v) * efficiency


@dataclass(frozen=True)
class ActuatorSpec:
    """Actuator limits and delay (all off in the paper scenario)."""

    wheel_voltage_limit: float = param(0.0, "V", "Section 4.3: 24 V motors", nonnegative)
    joint_torque_limit: tuple[float, float, float] = param((0.0, 0.0, 0.0), "N m",
                                                           "omms.model.actuators.joint_torque_limit",
                                                           nonnegative)
    delay_steps: int = param(0, "", "one-sample computation delay", count(0, 1000))

    def __post_init__(self):
        if self.delay_steps > 1:
            raise ConfigError("delay_steps", "must be 0 or 1")
