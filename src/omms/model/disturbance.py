"""Disturbances of Section 5.1: wheel friction and slip (Eq. 14) and arm torque (Eq. 18).

Friction models (``DisturbanceSpec.friction``), all within the bounds of
Eq. 14, ``|f_Mi| <= fM_max`` and ``|f_Ai| <= fA_max``:

==========  ================================================================
name        f_Mi, f_Ai (N)
==========  ================================================================
none        0
random      uniform in ``[-max, max]``, drawn anew and held each control period
binary      ``+max`` or ``-max`` with equal probability, held each period
coulomb     ``max * tanh(v / v_slip)`` opposing the wheel's slip velocity
            (drive direction: rim speed; axle direction: contact velocity)
constant    ``+max`` on every wheel
slip        ``c max tanh(v / v_slip) + b v + q max n(t)``, clipped to ``+-max``:
            Coulomb plus viscous friction of the slip velocity ``v`` and a
            time-correlated random part ``n`` (an Ornstein-Uhlenbeck process
            of unit variance and correlation time ``correlation_time``,
            held each period); the realistic-loop model
==========  ================================================================

``axial`` switches the axle-direction forces ``f_Ai`` on or off: with them off
the ``binary`` model reproduces the ranges of Figs. 10-12 (docs/paper-notes.md).
The arm disturbance is ``tau_1d = [a1 sin(w t), a2 sin(w t), a3 cos(w t)]``.

Random draws come from a ``numpy.random.Generator`` seeded by the scenario;
:func:`draw_friction_samples` draws the whole run's samples up front so that
the plant stays a pure function of ``(t, x, u, params)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import nonnegative, one_of, param, positive
from ..kernels.records import Friction, enum_names

__all__ = ["FRICTION_MODELS", "DisturbanceSpec", "draw_friction_samples"]

FRICTION_MODELS = enum_names(Friction)


@dataclass(frozen=True)
class DisturbanceSpec:
    """Disturbances acting on the true plant."""

    friction: str = param("binary", "", "Eq. 14, Figs. 10-12", one_of(*FRICTION_MODELS))
    fM_max: float = param(4.0, "N", "Section 5.1 (f_Mi = 4 N)", nonnegative)
    fA_max: float = param(3.0, "N", "Section 5.1 (f_Ai = 3 N)", nonnegative)
    axial: bool = param(False, "", "Eq. 9 F_A; see docs/paper-notes.md")
    slip_velocity: float = param(1e-3, "m/s", "coulomb smoothing", positive)
    coulomb_fraction: float = param(0.6, "", "slip model: c", nonnegative)
    viscous: float = param(20.0, "N s/m", "slip model: b", nonnegative)
    random_fraction: float = param(0.3, "", "slip model: q", nonnegative)
    correlation_time: float = param(0.5, "s", "slip model: random part", positive)
    tau_amplitude: tuple[float, float, float] = param((0.1, 0.1, 0.1), "N m",
                                                      "Section 5.1 tau_1d", nonnegative)
    tau_omega: float = param(2.0, "rad/s", "Section 5.1 tau_1d", nonnegative)

    @property
    def friction_code(self) -> int:
        """The kernels' Friction code of the model."""
        return int(Friction[self.friction.upper()])


def draw_friction_samples(spec: DisturbanceSpec, n_steps: int, rng: np.random.Generator,
                          dt: float = 0.01, *, ou_filter=None) -> np.ndarray:
    """Normalised friction samples ``(n_steps, 6)`` in [-1, 1], one row per control period.

    Columns 0-2 scale ``f_M``, columns 3-5 scale ``f_A``.  Models that are not
    random return zeros and draw nothing, so they do not consume the stream.
    ``dt`` (s) is the control period, the hold time of each sample.  The
    ``slip`` model's samples are an Ornstein-Uhlenbeck process of unit
    variance (not bounded; the plant clips the total force). ``ou_filter`` is the
    recursion :func:`omms.kernels.plant.ou_filter` as an engine has it (the compiled
    one takes 0.2 ms where the numpy loop took 0.2-0.3 s of a 1 s realistic run); by
    default the reference one.
    """
    if spec.friction == "random":
        return rng.uniform(-1.0, 1.0, size=(n_steps, 6))
    if spec.friction == "binary":
        return np.where(rng.random(size=(n_steps, 6)) < 0.5, -1.0, 1.0)
    if spec.friction == "slip":
        a = np.exp(-dt / spec.correlation_time)
        xi = rng.standard_normal(size=(n_steps, 6))
        g = np.sqrt(1.0 - a * a)
        if ou_filter is None:
            from ..kernels.plant import ou_filter
        return ou_filter(xi, float(a), float(g), np.empty((n_steps, 6)))
    return np.zeros((n_steps, 6))
