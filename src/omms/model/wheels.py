"""How the true wheels roll: wheel slip on the analytic plant (``[robot.wheels]``, issue 13).

Eq. 6 makes each wheel turn at exactly its rim's ground speed over ``r``, so the wheel
encoders, and the odometry built on them, see the true motion (on the analytic plant the
odometry is the true pose to a few micrometres). A real omni wheel does not: its rolling
radius is not the nominal ``r``, it varies as the contact passes from roller to roller, the
rim creeps under the drive force, and the wheel turns a little when the platform moves
along its axle. :class:`WheelSpec` states these effects; with slip on, the true wheel
angles (the encoders' truth, ``State.wheel1..3``) obey

    dpsi_i/dt = (v_i + |v_i| c F_i / N_i + kappa_i a_i)
                / (r (1 + epsilon_i) (1 + rho cos(n psi_i + phi_i)))

============  =====  =======================================================================
symbol        unit   meaning
============  =====  =======================================================================
v_i           m/s    wheel i's ground speed along its drive direction, ``H^-1 dq_WC`` (Eq. 6)
a_i           m/s    its contact point's speed along the axle, radially outward
F_i           N      the drive-direction force the contact passes to the platform in Eq. 12:
                     ``alpha u_i - beta v_i - f_Mi`` (Eqs. 11, 14)
N_i           N      the wheel's normal load, ``m g / 3`` (Table 1's m, the whole robot,
                     with its centre of mass over C as Eq. 12 assumes)
c             1      ``creep``: slip ratio per unit traction ratio ``F/N``
epsilon_i     1      the wheel's rolling-radius error: ``radius_error`` plus a draw of
                     ``radius_error_sd``
rho, n        1      ``ripple`` amplitude and ``rollers`` (the ripple's period is one roller
                     pitch, ``2 pi / n`` of wheel angle)
phi_i         rad    the ripple's phase at power-up, drawn uniform in ``[0, 2 pi)``
kappa_i       1      axial creep, a draw of ``axial_creep_sd``
============  =====  =======================================================================

Only the wheel angles change: the platform's and the arm's motion (Eqs. 12, 18) are those
of the paper, whatever the wheels do (a kinematic slip model; the back-emf of the slip
speed, ``beta |v| c F / N``, at most about 0.1 N on ``realistic``, is left out of Eq. 11).
The controller's odometry (omms.kernels.estimation.odometry_step) still assumes Eq. 7 with
its model's ``r`` and ``L``, so it drifts as a real robot's does.

With every magnitude 0 (the default, and every built-in scenario) the plant record's
``on`` flag is false and the plant integrates Eq. 6 itself: runs are bit for bit those
without the model. Draws come from ``default_rng([seed, 13, 3])``, a stream of their own
(no other draw of the run changes), always the same nine numbers in the same order, so
that one magnitude's size does not change another's sample.

==================  ====  =================================================================
field               unit  source
==================  ====  =================================================================
radius_error        1     0 (Eq. 6). The twin's six-roller profile rolls on 40.06 mm on
                          average against r = 40 mm: +0.0015
                          (omms.twin.model.rolling_radius_profile; ``realistic_slip``)
radius_error_sd     1     assumption: 0.001 per wheel, rollers' diameters and their rubber's
                          deflection under 31 N to 0.04 mm (1 sd) on a 40 mm wheel; of the
                          order of the wheel-diameter mismatch UMBmark calibrates out of a
                          differential drive (Borenstein and Feng, IEEE Trans. Robot. Autom.
                          12(6), 1996), and the per-wheel effective radii that odometry
                          calibrations of three-wheeled omni platforms fit (Palacin et al.,
                          Appl. Sci. 12(5) 2606, 2022)
ripple              1     the twin's profile: 0.28 % of r peak to peak, amplitude 0.0014
rollers             --    Fig. 7(b): six rollers per wheel
creep               1     assumption: 1/15, a normalised longitudinal slip stiffness
                          ``C_x = dF/(N ds)`` of 15, within the 10-20 of rubber tyres on a
                          hard floor (Pacejka, *Tire and Vehicle Dynamics*); the rollers'
                          small contact patch may be stiffer or softer
axial_creep_sd      1     assumption: 0.002, a wheel axle's mounting yaw error of 0.1 deg
                          (``kappa = sin(delta)``; a machined motor bracket, 0.04 mm over a
                          20 mm flange) and the rollers' bearing friction dragging the rim
                          along when the wheel slides along its axle
==================  ====  =================================================================

``examples/realistic_slip.toml`` is ``realistic`` with these magnitudes; no built-in turns
the model on (docs/model.md, "Wheel slip").
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import count, param

__all__ = ["WheelSpec", "WheelDraw", "draw", "record"]


def _within(lo: float, hi: float):
    """A check ``lo <= v <= hi`` (a relative error or coefficient of a plausible wheel)."""
    def check(v) -> str | None:
        return None if lo <= v <= hi else f"must be in [{lo:g}, {hi:g}]"
    check.range = (lo, hi)  # type: ignore[attr-defined]
    return check


@dataclass(frozen=True)
class WheelSpec:
    """The true wheels' rolling-radius errors, ripple, creep and axial creep (module
    docstring); all 0 is Eq. 6 exactly. Analytic plant only: the twin's wheels roll and slip
    through their contacts."""

    radius_error: float = param(0.0, "", "relative error of the mean rolling radius, common "
                                "to the wheels (the twin's profile: +0.0015)",
                                _within(-0.05, 0.05))
    radius_error_sd: float = param(0.0, "", "sd of each wheel's own relative radius error, "
                                   "drawn from the seed (assumption: 0.001)", _within(0.0, 0.05))
    ripple: float = param(0.0, "", "relative amplitude of the roller-pitch ripple of the "
                          "rolling radius (the twin's profile: 0.0014)", _within(0.0, 0.05))
    rollers: int = param(6, "", "Fig. 7(b): rollers per wheel, the ripple's period",
                         count(1, 100))
    creep: float = param(0.0, "", "slip ratio per unit traction ratio F/N, 1 / C_x "
                         "(assumption: 1/15)", _within(0.0, 1.0))
    axial_creep_sd: float = param(0.0, "", "sd of each wheel's turn per unit of travel along "
                                  "its axle, drawn from the seed (assumption: 0.002)",
                                  _within(0.0, 0.1))

    @property
    def on(self) -> bool:
        """Whether the wheels slip at all (else Eq. 6 exactly)."""
        return (self.radius_error != 0.0 or self.radius_error_sd != 0.0 or self.ripple != 0.0
                or self.creep != 0.0 or self.axial_creep_sd != 0.0)


@dataclass(frozen=True)
class WheelDraw:
    """One run's wheels, SI: what :func:`draw` takes from the seed.

    Attributes
    ----------
    radius : (float, float, float)
        Each wheel's mean rolling radius ``r (1 + epsilon_i)``, m.
    phase : (float, float, float)
        The ripple's phase ``phi_i`` at wheel angle 0, rad.
    axial : (float, float, float)
        Axial creep ``kappa_i``: rim travel per unit of axial travel, 1.
    """

    radius: tuple
    phase: tuple
    axial: tuple


def draw(spec: WheelSpec, r: float, seed: int) -> WheelDraw:
    """The wheels of a run of seed ``seed`` with nominal radius ``r`` (m), from
    ``default_rng([seed, 13, 3])``: nine numbers, always, in the same order."""
    rng = np.random.default_rng([seed, 13, 3])
    z_r = rng.standard_normal(3)
    phase = rng.uniform(0.0, 2.0 * math.pi, 3)
    z_a = rng.standard_normal(3)
    radius = tuple(float(r * (1.0 + spec.radius_error + spec.radius_error_sd * z)) for z in z_r)
    return WheelDraw(radius, tuple(float(p) for p in phase),
                     tuple(float(spec.axial_creep_sd * z) for z in z_a))


def record(scenario):
    """The kernels' :class:`~omms.kernels.records.WheelSlip` of ``scenario``'s true wheels
    (:data:`~omms.kernels.records.NO_SLIP` with the model off: nothing drawn)."""
    from ..kernels.records import NO_SLIP, WheelSlip
    spec = scenario.robot.wheels
    if not spec.on:
        return NO_SLIP
    pl = scenario.robot.platform
    d = draw(spec, float(pl.r), int(scenario.seed))
    # Eq. 12's robot stands evenly on its three wheels (its centre of mass over C).
    load = float(pl.m) * float(scenario.robot.arm.g) / 3.0
    k = float(spec.creep) / load
    return WheelSlip(True, d.radius, float(spec.ripple), float(spec.rollers), d.phase,
                     (k, k, k), d.axial)
