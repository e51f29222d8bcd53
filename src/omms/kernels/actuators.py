"""Actuator limits between the controller and the plant (the realistic loop).

The paper's simulation applies whatever the laws ask for. A real OMMS runs its
motors from 24 V (Section 4.3), and its joints can give only so much torque
(omms.model.actuators.ActuatorSpec).
"""
from __future__ import annotations

from . import kernel
from .records import Command

__all__ = ["clip", "saturate"]


@kernel
def clip(v: float, lim: float):
    """``(v clipped to +-lim, whether it was clipped)``; ``lim = 0`` means no limit."""
    if lim > 0.0:
        if v > lim:
            return lim, True
        if v < -lim:
            return -lim, True
    return v, False


@kernel
def saturate(cmd, limits):
    """Clip a Command to the Limits: ``(command, flags, n)``.

    ``flags`` is a 6-tuple of booleans (u1..3, tau1..3), true for each channel clipped,
    ``n`` the number of channels clipped.
    """
    u0, f0 = clip(cmd.u[0], limits.u_max)
    u1, f1 = clip(cmd.u[1], limits.u_max)
    u2, f2 = clip(cmd.u[2], limits.u_max)
    t0, f3 = clip(cmd.tau[0], limits.tau_max[0])
    t1, f4 = clip(cmd.tau[1], limits.tau_max[1])
    t2, f5 = clip(cmd.tau[2], limits.tau_max[2])
    return (Command((u0, u1, u2), (t0, t1, t2)), (f0, f1, f2, f3, f4, f5),
            int(f0) + int(f1) + int(f2) + int(f3) + int(f4) + int(f5))
