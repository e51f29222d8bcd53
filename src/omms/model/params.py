"""Physical parameters of the OMMS (Table 1 of the paper), in SI units.

Each field cites its source. The records are frozen and validated; omms.sim.pack
turns them into the kernels' Robot record (omms.kernels.records).
"""
from __future__ import annotations

import math
from dataclasses import dataclass


from ..config import ConfigError, one_of, param, plausible
from .wheels import WheelSpec

__all__ = ["PlatformParams", "ArmParams", "RobotParams", "ARM_DYNAMICS"]

#: Arm dynamics variants: ``derived`` is our Lagrangian derivation (point
#: masses at link centres, vertical joint axes so no gravity torque);
#: ``printed`` is the paper's appendix exactly as printed (including its
#: gravity vector).  See docs/paper-notes.md, "Appendix".
ARM_DYNAMICS = ("derived", "printed")


@dataclass(frozen=True)
class PlatformParams:
    """Omnidirectional platform and its wheel motors.

    ============  =========  ==========================================
    field         unit       source
    ============  =========  ==========================================
    m             kg         Table 1 ``m`` (whole OMMS mass, assumption 3)
    I             kg m^2     Table 1 ``I`` (yaw inertia about C)
    L             m          Table 1 ``L`` (wheel centre to C)
    r             m          Table 1 ``r`` (wheel radius)
    alpha         N/V        Table 1 ``alpha``, Eq. 11
    beta          kg/s       Table 1 ``beta``, Eq. 11
    ============  =========  ==========================================

    ``motor_constants = "physical"`` replaces Table 1's alpha and beta by those
    of a geared DC motor built from ``R_a, k_t, k_e, gear`` (the table's values
    leave the gear out of alpha and put it into beta once instead of squared;
    docs/paper-notes.md, Eq. 11).
    """

    m: float = param(9.5, "kg", "Table 1", plausible(0.01, 1000, "kg", zero=True))
    I: float = param(0.19, "kg m^2", "Table 1", plausible(1e-6, 100, "kg m^2", zero=True))
    L: float = param(0.18, "m", "Table 1", plausible(1e-3, 2, "m", zero=True))
    r: float = param(0.04, "m", "Table 1", plausible(1e-3, 0.5, "m", zero=True))
    alpha: float = param(0.087, "N/V", "Table 1, Eq. 11",
                         plausible(1e-6, 100, "N/V", zero=True))
    beta: float = param(11.4, "kg/s", "Table 1, Eq. 11", plausible(0, 1e5, "kg/s", zero=True))
    motor_constants: str = param("table", "", "Eq. 11; docs/paper-notes.md",
                                 one_of("table", "physical"))
    R_a: float = param(20.5, "ohm", "Table 1", plausible(1e-3, 1e4, "ohm", zero=True))
    k_t: float = param(7.2e-2, "N m/A", "Table 1", plausible(1e-6, 10, "N m/A", zero=True))
    k_e: float = param(7.2e-2, "V s/rad", "Table 1", plausible(1e-6, 10, "V s/rad", zero=True))
    gear: float = param(71.0, "", "Table 1 n, Section 4.3 (71:1)",
                        plausible(1e-3, 1e4, zero=True))

    @property
    def alpha_eff(self) -> float:
        """Force per volt at the rim, N/V: Table 1's ``alpha``, or ``n k_t / (r R_a)``."""
        if self.motor_constants == "table":
            return self.alpha
        return self.gear * self.k_t / (self.r * self.R_a)

    @property
    def beta_eff(self) -> float:
        """Back-emf damping at the rim, kg/s: Table 1's ``beta``, or ``n^2 k_t k_e / (r^2 R_a)``."""
        if self.motor_constants == "table":
            return self.beta
        return self.gear ** 2 * self.k_t * self.k_e / (self.r ** 2 * self.R_a)


@dataclass(frozen=True)
class ArmParams:
    """Three-link SCARA-type arm (Fig. 2b), point masses at link centres (assumption 2).

    ``g`` only enters the ``printed`` dynamics variant: with vertical joint axes
    gravity does no work on the arm's planar motion (docs/paper-notes.md).
    """

    L1: float = param(0.18, "m", "Table 1 (L1 = L2 = L3 = Lo)",
                      plausible(1e-3, 2, "m", zero=True))
    L2: float = param(0.18, "m", "Table 1", plausible(1e-3, 2, "m", zero=True))
    L3: float = param(0.18, "m", "Table 1", plausible(1e-3, 2, "m", zero=True))
    m1: float = param(0.95, "kg", "Table 1 (m1 = m2 = m3)",
                      plausible(1e-3, 100, "kg", zero=True))
    m2: float = param(0.95, "kg", "Table 1", plausible(1e-3, 100, "kg", zero=True))
    m3: float = param(0.95, "kg", "Table 1", plausible(1e-3, 100, "kg", zero=True))
    g: float = param(9.8, "m/s^2", "Table 1", plausible(0, 100, "m/s^2", zero=True))
    dynamics: str = param("derived", "", "Eq. 18 / appendix", one_of(*ARM_DYNAMICS))

    def __post_init__(self):
        if self.dynamics == "printed" and not (self.L1 == self.L2 == self.L3):
            raise ConfigError("dynamics", "'printed' appendix assumes L1 = L2 = L3")


@dataclass(frozen=True)
class RobotParams:
    """The whole robot: platform plus arm, and how its wheels roll (``wheels``, the true
    plant's only: the controller's model has no such table)."""

    platform: PlatformParams = PlatformParams()
    arm: ArmParams = ArmParams()
    coupled: bool = param(False, "", "the analytic plant with the arm-platform coupling "
                          "(omms.kernels.coupling); the paper's Eqs. 12 and 18 leave it out")
    wheels: WheelSpec = WheelSpec()

    def __post_init__(self):
        if self.wheels.creep != 0.0 and self.arm.g == 0.0:
            raise ConfigError("wheels.creep", "the creep is relative to the wheels' normal "
                              "load m g / 3: it needs arm.g > 0")

    @property
    def posture_offset_D(self) -> float:
        """Distance D of the target point P ahead of C (Eq. 33) for the paper's posture, m."""
        a = self.arm
        return a.L1 * math.sin(math.pi / 4) + a.L2 * math.sin(3 * math.pi / 4) + a.L3
